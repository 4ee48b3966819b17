"""Model files made from other model files (a re-shaped detector, a MiniLM whose embedding table
stays int8), built once and kept next to the prepared models.

Why files: onnxruntime given a model's bytes keeps more resident than given its path (measured on
the int8 MiniLM: 22 MiB more), and building one needs ``onnx``, whose import alone holds 17 MiB
(with protobuf and ml_dtypes) for the life of the process. A daemon that finds its derived files
never imports ``onnx``. Files are named by the source's SHA-256, so a changed source gets a new
file; they are written to a temporary name and renamed, so daemons sharing a models directory
(the HIL) never read half a file. They are built in a forked child process, so the daemon's own
RSS never holds ``onnx`` or the build's temporaries. The directory keeps the :data:`MAX_FILES`
last used.
"""

from __future__ import annotations

import logging
import multiprocessing
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

from robot_runtime.perception.models import sha256_of, user_models_dir

if TYPE_CHECKING:
    import onnx

logger = logging.getLogger(__name__)

DERIVED_DIR = "derived"  # under the models directory
#: The source hash's first characters in a derived file's name (48 bits: no collisions in a cache)
HASH_CHARS = 12
#: Derived files kept; the least recently used beyond this are deleted (a robot needs two: its
#: detector at the camera's shape and the MiniLM; a detector file is 12-45 MB).
MAX_FILES = 8


def derived_path(source: Path, tag: str, directory: Path | None = None) -> Path:
    """Where the file derived from ``source`` under ``tag`` (e.g. ``"384x480"``) lives."""
    directory = (user_models_dir() / DERIVED_DIR) if directory is None else directory
    return directory / f"{source.stem}-{tag}-{sha256_of(source)[:HASH_CHARS]}.onnx"


def derived_model(source: Path, tag: str,
                  build: Callable[[Path], onnx.ModelProto],
                  directory: Path | None = None) -> Path | onnx.ModelProto:
    """The path of ``build(source)``'s model, building and saving it if it is not there yet.

    Where the models directory cannot be written, the built model itself is returned (loaded
    from memory, built again at each start).

    Raises:
        ModelError: ``build`` failed.
    """
    path = derived_path(source, tag, directory)
    if path.is_file():
        try:
            os.utime(path)  # recently used: kept by the bound
        except OSError:
            pass
        return path
    if _built_in_child(build, source, path):
        return path
    model = build(source)  # here: no fork, or the child failed (the error is raised here)
    try:
        return _save(model, path)
    except OSError as error:
        logger.warning("cannot save %s (%s): loading it from memory", path, error)
        return model


def _built_in_child(build: Callable[[Path], onnx.ModelProto], source: Path, path: Path) -> bool:
    """Build and save in a forked child, so that this process never imports ``onnx`` nor holds
    the build's temporaries (the peak of a daemon's first start); False if that failed."""
    if "fork" not in multiprocessing.get_all_start_methods():
        return False
    child = multiprocessing.get_context("fork").Process(
        target=_build_and_save, args=(build, source, path), name="tdsp-derive-model")
    child.start()
    child.join()
    return child.exitcode == 0 and path.is_file()


def _build_and_save(build: Callable[[Path], onnx.ModelProto], source: Path, path: Path) -> None:
    try:
        _save(build(source), path)
    except Exception:  # noqa: BLE001 - the parent retries in process and raises the real error
        os._exit(1)


def _save(model: onnx.ModelProto, path: Path) -> Path:
    import onnx

    path.parent.mkdir(parents=True, exist_ok=True)
    handle, temporary = tempfile.mkstemp(prefix=f".{path.stem}-", suffix=".tmp",
                                         dir=path.parent)
    os.close(handle)
    try:
        onnx.save(model, temporary)
        os.replace(temporary, path)
    finally:
        if os.path.exists(temporary):
            os.unlink(temporary)
    os.chmod(path, 0o644)
    logger.info("built %s", path)
    _drop_least_recently_used(path.parent, MAX_FILES)
    return path


def _drop_least_recently_used(directory: Path, keep: int) -> None:
    files = sorted(directory.glob("*.onnx"), key=lambda p: p.stat().st_mtime, reverse=True)
    for stale in files[keep:]:
        try:
            stale.unlink()
        except OSError:  # another process dropped it first
            continue
        logger.info("dropped the least recently used derived model %s", stale.name)
