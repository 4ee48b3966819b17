"""What the tracker keeps of each live track, its life-cycle states, and its counters."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Final

import numpy as np

from tdsp_core.types import TrackState

TENTATIVE: Final[TrackState] = "tentative"
CONFIRMED: Final[TrackState] = "confirmed"
LOST: Final[TrackState] = "lost"


@dataclass(slots=True, eq=False)
class LiveTrack:
    """One live track: its Kalman state and bookkeeping (owned by one tracker)."""

    track_id: int
    mean: np.ndarray  # (8,) x, y, w, h, vx, vy, vw, vh
    covariance: np.ndarray  # (8, 8)
    score: float
    start_frame: int
    last_frame: int
    state: TrackState = TENTATIVE
    hits: int = 1
    feature: np.ndarray | None = field(default=None, repr=False)  # (D,) smoothed, L2-normalized
    xyxy: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)  # the mean's box, cached

    def set_state(self, mean: np.ndarray, covariance: np.ndarray, xyxy: list[float]) -> None:
        self.mean, self.covariance = mean, covariance
        self.xyxy = (xyxy[0], xyxy[1], xyxy[2], xyxy[3])


@dataclass(slots=True)
class TrackerStats:
    """Counters since the tracker started."""

    frames: int = 0
    started: int = 0
    confirmed: int = 0
    removed: int = 0
    lost_evicted: int = 0  # lost tracks dropped by the ``max_lost_tracks`` cap
    dropped_detections: int = 0  # non-finite or zero-area boxes, and beyond the per-frame cap
    continued: int = 0  # new tracks given a predecessor hint (tracking.continuation)
