"""Keeping the daemon's resident memory low: glibc arena cap and trimming after model loading.

Loading the models leaves freed-but-kept heap behind (the detector's re-shaped ONNX protobuf and
its serialized copy, onnxruntime's constant-folding temporaries of the weight-only int8 MiniLM):
measured in one process with the fp32 detector at 320 px and MiniLM int8, 402 MiB after loading,
339 MiB after ``malloc_trim``. glibc keeps such memory mapped until ``malloc_trim`` returns it,
and every thread that allocates may get its own malloc arena (up to 8 per core), each holding
free memory of its own. So the daemon caps the arenas before it starts threads, trims once the
models are loaded and warmed up, and again every ``TRIM_PERIOD_S``. Elsewhere than glibc both
calls do nothing.

What stays resident is the models themselves (onnxruntime folds the fp16 detector's and the
int8 MiniLM's weights to float32 at load), the shared libraries (about 80 MiB, file-backed) and
the interpreter with its imports.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import gc
import logging

logger = logging.getLogger(__name__)

M_TRIM_THRESHOLD, M_MMAP_THRESHOLD, M_ARENA_MAX = -1, -3, -8  # mallopt() parameters (malloc.h)
MALLOC_ARENAS = 2  # arenas: the main one and one shared by all other threads
#: Blocks this large or larger are mapped on their own and unmapped when freed [bytes]: frames,
#: crops, model inputs and outputs. Setting it also stops glibc raising it (up to 32 MiB) after
#: each such free, which let those blocks pile up in the heap between trims.
MMAP_THRESHOLD = 256 * 1024
#: Free memory at the top of a heap beyond this is returned at once [bytes].
TRIM_THRESHOLD = 1024 * 1024
TRIM_PERIOD_S = 60.0  # the running daemon returns freed heap to the system this often [s]


def _libc() -> ctypes.CDLL | None:
    name = ctypes.util.find_library("c")
    if name is None:
        return None
    try:
        libc = ctypes.CDLL(name)
    except OSError:
        return None
    return libc if hasattr(libc, "malloc_trim") and hasattr(libc, "mallopt") else None


_LIBC = _libc()


def configure_malloc(arenas: int = MALLOC_ARENAS, mmap_threshold: int = MMAP_THRESHOLD,
                     trim_threshold: int = TRIM_THRESHOLD) -> bool:
    """Cap glibc's malloc arenas and fix its mmap and trim thresholds (call before starting
    threads; the service and the HIL also set ``MALLOC_ARENA_MAX`` etc. in the environment, which
    counts from the process's first allocation); False if not glibc."""
    if _LIBC is None:
        return False
    return all(bool(_LIBC.mallopt(ctypes.c_int(parameter), ctypes.c_int(value)))
               for parameter, value in ((M_ARENA_MAX, arenas), (M_MMAP_THRESHOLD, mmap_threshold),
                                        (M_TRIM_THRESHOLD, trim_threshold)))


def malloc_environment() -> dict[str, str]:
    """The same settings as environment variables (glibc reads them at process start)."""
    return {"MALLOC_ARENA_MAX": str(MALLOC_ARENAS), "MALLOC_MMAP_THRESHOLD_": str(MMAP_THRESHOLD),
            "MALLOC_TRIM_THRESHOLD_": str(TRIM_THRESHOLD)}


def release_free_memory() -> bool:
    """Collect garbage and return free heap pages to the system; False if not glibc."""
    gc.collect()
    if _LIBC is None:
        return False
    return bool(_LIBC.malloc_trim(ctypes.c_size_t(0)))
