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

M_ARENA_MAX = -8  # mallopt() parameter number (glibc malloc.h)
MALLOC_ARENAS = 2  # arenas: the main one and one shared by all other threads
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


def limit_malloc_arenas(arenas: int = MALLOC_ARENAS) -> bool:
    """Cap glibc's malloc arenas (call before starting threads); False if not glibc."""
    if _LIBC is None:
        return False
    return bool(_LIBC.mallopt(ctypes.c_int(M_ARENA_MAX), ctypes.c_int(arenas)))


def release_free_memory() -> bool:
    """Collect garbage and return free heap pages to the system; False if not glibc."""
    gc.collect()
    if _LIBC is None:
        return False
    return bool(_LIBC.malloc_trim(ctypes.c_size_t(0)))
