"""Shared fixtures; `make test` fetches the test data (vtest.avi) into .cache/testdata and
prepares the default int8 detector into .cache/models, where a bare `pytest` finds them too."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
TESTDATA = Path(os.environ.get("TDSP_TESTDATA", REPO / ".cache" / "testdata"))
# The daemon's default detector (int8) is what the end-to-end tests run: the clone's models.
os.environ.setdefault("TDSP_MODELS_DIR", str(REPO / ".cache" / "models"))


@pytest.fixture(scope="session")
def vtest_path() -> Path:
    """OpenCV's vtest.avi (real pedestrians, 768x576)."""
    path = TESTDATA / "vtest.avi"
    if not path.exists():
        pytest.fail(f"{path} is missing: run `make install` (it fetches Debian's opencv-doc)")
    return path
