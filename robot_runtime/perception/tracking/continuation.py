"""Which earlier track a new track probably continues: a hint for the identity stage.

At a low frame rate a person missed for a few frames (an occluder, a turn of the robot, a missed
detection) outlives the tracker's lost buffer and comes back as a new track; BoT-SORT's IoU
association cannot bridge the gap. :class:`Continuations` keeps the tracks that ended in the last
``continue_s`` seconds and goes on predicting where they are (the tracker's constant-velocity
Kalman step and its camera-motion warp, velocity of the box size zeroed as for lost tracks).
When a track is confirmed, the ended or lost track whose predicted box is nearest to it (centre
distance over box height at most ``continue_distance``, heights within ``HEIGHT_RATIO``) and
clearly nearer than any other candidate (``AMBIGUITY`` times) becomes its predecessor. A candidate
seen in the same frame as the new track is never one (two tracks of one frame are two people).

The tracker only states the hint; the clustering decides whether the descriptions allow the
join (:meth:`robot_runtime.clustering.engine.ClusterEngine.assign`). Bounded: at most
``MAX_ENDED`` ended tracks and ``MAX_LINKS`` remembered hints. Pure numpy.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Sequence

import numpy as np

from robot_runtime.perception.tracking import kalman
from robot_runtime.perception.tracking.tracks import LiveTrack

HEIGHT_RATIO = 1.5  # a predecessor's box is at most this much taller or shorter
AMBIGUITY = 1.5  # the nearest candidate must be this many times nearer than the next
MAX_ENDED = 256  # ended tracks kept as candidates (the oldest go first)
MAX_LINKS = 4096  # new track -> predecessor hints remembered


class Continuations:
    """Ended tracks, predicted on, and the predecessor hints of new tracks.

    Args:
        window_frames: how long an ended track stays a candidate [frames]; 0 disables hints.
        max_distance: largest centre distance, in box heights, of a predecessor.
    """

    def __init__(self, window_frames: int, max_distance: float) -> None:
        self.window_frames = window_frames
        self.max_distance = max_distance
        self._ended: list[LiveTrack] = []
        self._links: OrderedDict[int, int] = OrderedDict()

    def __len__(self) -> int:
        return len(self._ended)

    def hint_count(self) -> int:
        """How many new tracks' hints are remembered (at most :data:`MAX_LINKS`)."""
        return len(self._links)

    def ended(self, tracks: Sequence[LiveTrack]) -> None:
        """Tracks the tracker just removed (their lost buffer ran out) become candidates."""
        if self.window_frames <= 0:
            return
        for track in tracks:
            track.mean = track.mean.copy()
            track.mean[6:8] = 0.0
            self._ended.append(track)
        if len(self._ended) > MAX_ENDED:
            self._ended = self._ended[-MAX_ENDED:]

    def advance(self, frame: int, steps: int, warp: np.ndarray | None) -> None:
        """Predict the candidates ``steps`` frames on (and by the camera's motion); forget those
        ended more than the window before ``frame``."""
        self._ended = [t for t in self._ended if frame - t.last_frame <= self.window_frames]
        if not self._ended:
            return
        means = np.stack([t.mean for t in self._ended])
        covariances = np.stack([t.covariance for t in self._ended])
        for _ in range(steps):
            means, covariances = kalman.predict(means, covariances)
        if warp is not None:
            means, covariances = kalman.warp(means, covariances, np.asarray(warp, np.float64))
        boxes = kalman.xywh_to_xyxy(means[:, :4]).tolist()
        for i, track in enumerate(self._ended):
            track.set_state(means[i], covariances[i], boxes[i])

    def confirmed(self, track: LiveTrack, lost: Sequence[LiveTrack]) -> int | None:
        """Find (and remember) the predecessor of a newly confirmed ``track``, if one is clear;
        ``lost`` are the tracker's lost tracks (candidates too)."""
        if self.window_frames <= 0:
            return None
        candidates = [t for t in (*lost, *self._ended)
                      if t.last_frame < track.start_frame and t.track_id != track.track_id]
        if not candidates:
            return None
        x1, y1, x2, y2 = track.xyxy
        height = max(y2 - y1, 1.0)
        boxes = np.array([t.xyxy for t in candidates], dtype=np.float64)
        heights = np.maximum(boxes[:, 3] - boxes[:, 1], 1.0)
        centres = (boxes[:, :2] + boxes[:, 2:]) / 2.0
        distance = np.hypot(centres[:, 0] - (x1 + x2) / 2.0, centres[:, 1] - (y1 + y2) / 2.0)
        distance /= np.maximum(heights, height)
        ratio = heights / height
        distance[(ratio > HEIGHT_RATIO) | (ratio < 1.0 / HEIGHT_RATIO)] = np.inf
        order = np.argsort(distance, kind="stable")
        best = float(distance[order[0]])
        if best > self.max_distance:
            return None
        if len(order) > 1 and float(distance[order[1]]) < AMBIGUITY * max(best, 1e-6):
            return None
        predecessor = candidates[int(order[0])].track_id
        self._links[track.track_id] = predecessor
        while len(self._links) > MAX_LINKS:
            self._links.popitem(last=False)
        return predecessor

    def predecessor(self, track_id: int) -> int | None:
        """The track ``track_id`` probably continues (None when no clear one)."""
        return self._links.get(track_id)
