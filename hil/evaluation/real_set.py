"""The real-image evaluation set: crops of real people, each slot labelled by eye.

The labels live in ``tests/fixtures/real_people/labels.csv`` (format in the README beside it);
the pixels are not committed: each crop is cut on load from the package file it names
(``vtest.avi`` and a few photographs of Debian's ``opencv-doc``, extracted into the test-data
directory by ``make install``; ``grace_hopper.jpg`` from matplotlib's own sample data).

A label cell holds a value of the slot's vocabulary, several values that are all right joined by
``|`` (a red-and-navy jacket is "navy|red"), ``-`` for "not visible in the crop" (an upper-body
crop has no trousers) or ``?`` for "unsure" (not scored at all).
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path
from typing import Final

import cv2
import numpy as np

from robot_runtime.config.keyframes import KeyframesConfig
from robot_runtime.perception.keyframes import describe_region
from tdsp_core.attributes import VOCABULARY
from tdsp_core.errors import InputError

REPO: Final[Path] = Path(__file__).resolve().parents[2]
LABELS: Final[Path] = REPO / "tests" / "fixtures" / "real_people" / "labels.csv"
NOT_VISIBLE: Final[str] = "-"
UNSURE: Final[str] = "?"
#: The slots the file labels (skin tone and accessories are not labelled: unscored).
LABELLED_SLOTS: Final[tuple[str, ...]] = (
    "presentation", "hair_color", "hair_length", "upper_type", "upper_color", "upper_pattern",
    "sleeves", "lower_type", "lower_color", "shoes_color",
)
MAX_VIDEO_FRAMES: Final[int] = 100_000  # frames a source video may be read into


@dataclass(frozen=True, slots=True)
class SlotLabel:
    """One labelled cell: the accepted values, or not visible, or unsure."""

    accepted: frozenset[str] = frozenset()
    visible: bool = True

    @property
    def scored(self) -> bool:
        """True when the cell names values (not visible and unsure cells score no precision)."""
        return bool(self.accepted)

    @property
    def primary(self) -> str:
        """The first accepted value as written (for the confusion matrix)."""
        return sorted(self.accepted)[0] if self.accepted else ""


@dataclass(frozen=True, slots=True)
class RealSample:
    """One labelled crop: its id, the person's id, the BGR pixels and the slot labels."""

    crop_id: str
    person: str
    crop: np.ndarray
    labels: dict[str, SlotLabel]


def parse_cell(slot: str, cell: str) -> SlotLabel:
    """A label cell -> :class:`SlotLabel`.

    Raises:
        InputError: a value outside the slot's vocabulary.
    """
    cell = cell.strip()
    if cell == NOT_VISIBLE:
        return SlotLabel(visible=False)
    if cell in (UNSURE, ""):
        return SlotLabel()
    values = frozenset(v.strip() for v in cell.split("|"))
    unknown = values - set(VOCABULARY[slot])
    if unknown:
        raise InputError(f"{slot}: {', '.join(sorted(unknown))} not in {VOCABULARY[slot]}")
    return SlotLabel(accepted=values)


def read_labels(path: Path = LABELS) -> list[dict[str, str]]:
    """The rows of a labels file, checked for the expected columns.

    Raises:
        InputError: a missing column.
    """
    with path.open(newline="") as handle:
        rows = list(csv.DictReader(line for line in handle if not line.startswith("#")))
    needed = {"crop", "person", "source", "frame", "x1", "y1", "x2", "y2", *LABELLED_SLOTS}
    for row in rows:
        missing = needed - set(row)
        if missing:
            raise InputError(f"{path}: row {row.get('crop')}: missing {sorted(missing)}")
    return rows


def source_path(name: str, testdata: Path) -> Path:
    """Where a source file of the labels lives: the test-data directory or matplotlib's data."""
    if name == "grace_hopper.jpg":
        import matplotlib

        return Path(matplotlib.get_data_path()) / "sample_data" / name
    if name == "vtest.avi":
        return testdata / name
    return testdata / "real" / name


def _video_frames(path: Path, wanted: set[int]) -> dict[int, np.ndarray]:
    """The frames of a video with the given indices (decoded in order from the start)."""
    capture = cv2.VideoCapture(str(path))
    frames: dict[int, np.ndarray] = {}
    last = max(wanted)
    for index in range(min(last + 1, MAX_VIDEO_FRAMES)):
        ok, frame = capture.read()
        if not ok:
            break
        if index in wanted:
            frames[index] = frame
    capture.release()
    return frames


def load_real_set(testdata: Path, labels: Path = LABELS,
                  bottom_margin: float | None = None) -> list[RealSample]:
    """Every labelled crop, cut from its source as the daemon cuts a box for the describer
    (:func:`~robot_runtime.perception.keyframes.describe_region`).

    Args:
        testdata: the directory ``make install`` fills (``vtest.avi``, ``real/``).
        labels: the labels file.
        bottom_margin: share of the box height also cut below it (None: ``[keyframes]``'s
            default; 0: the labelled box alone).

    Raises:
        InputError: a source file is missing or unreadable, or a label is malformed.
    """
    margin = KeyframesConfig().bottom_margin if bottom_margin is None else bottom_margin
    rows = read_labels(labels)
    images: dict[tuple[str, int | None], np.ndarray] = {}
    by_video: dict[str, set[int]] = {}
    for row in rows:
        if row["frame"]:
            by_video.setdefault(row["source"], set()).add(int(row["frame"]))
    for name, wanted in by_video.items():
        path = source_path(name, testdata)
        if not path.exists():
            raise InputError(f"{path} is missing: run `make install`")
        for index, decoded in _video_frames(path, wanted).items():
            images[(name, index)] = decoded
    samples = []
    for row in rows:
        frame = int(row["frame"]) if row["frame"] else None
        key = (row["source"], frame)
        if key not in images:
            path = source_path(row["source"], testdata)
            image = cv2.imread(str(path)) if frame is None else None
            if image is None:
                raise InputError(f"{path} (frame {frame}) is missing: run `make install`")
            images[key] = image
        box = (float(row["x1"]), float(row["y1"]), float(row["x2"]), float(row["y2"]))
        x1, y1, x2, y2 = describe_region(box, images[key].shape, margin)
        crop = np.ascontiguousarray(images[key][y1:y2, x1:x2])
        labels_of = {slot: parse_cell(slot, row[slot]) for slot in LABELLED_SLOTS}
        samples.append(RealSample(row["crop"], row["person"], crop, labels_of))
    return samples
