"""A BoT-SORT-style multi-object tracker.

No I/O: numpy, the standard library, and its ``[tracker]`` section (a pydantic model).

Per frame (:meth:`Tracker.update`): predict every live track with the Kalman filter
(:mod:`.kalman`), optionally move the predictions by the camera's motion (a 2x3 affine from the
CMC adapter, :mod:`robot_runtime.perception.cmc`), then associate in BoT-SORT's stages:

1. confirmed and lost tracks with high-score detections (``score >= track_high``) on
   ``1 - IoU * score`` (+ the gated appearance cost when enabled), accepted up to ``match``;
2. the remaining confirmed tracks with low-score detections (``track_low < score < track_high``)
   on ``1 - IoU``, accepted up to 0.5; confirmed tracks still unmatched become lost;
3. tentative tracks with the remaining high-score detections, accepted up to 0.7; a tentative
   track that misses a frame is removed;
4. remaining detections with ``score >= new_track`` start tentative tracks.

Life cycle: tentative -> confirmed (second consecutive hit) -> lost (missed) -> confirmed again
(re-associated) or removed after the lost buffer (``buffer_frames`` at 30 fps, scaled by the
camera fps). Removed tracks are forgotten (only counted), and the lost list has a hard cap
(``max_lost_tracks``), so memory stays flat however long the robot runs.

Time: the tracker advances ``round((t - t_previous) * fps)`` frames per update (at least one, at
most the lost buffer), so a frame the camera dropped still moves the predictions and ages the
lost tracks.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterator, Sequence

import numpy as np

from robot_runtime.config.tracker import TrackerConfig
from robot_runtime.perception.tracking import kalman
from robot_runtime.perception.tracking.continuation import Continuations
from robot_runtime.perception.tracking.matching import (
    embedding_cost,
    fuse_score,
    gate_appearance,
    linear_assignment,
)
from robot_runtime.perception.tracking.tracks import (
    CONFIRMED,
    LOST,
    TENTATIVE,
    LiveTrack,
    TrackerStats,
)
from tdsp_core.errors import InputError
from tdsp_core.geometry import iou_matrix
from tdsp_core.types import Detection, TrackedBox

#: Association thresholds of BoT-SORT's second (low-score) and third (tentative) stages.
LOW_MATCH = 0.5
TENTATIVE_MATCH = 0.7
#: A lost and a confirmed track overlapping more than this are duplicates (``1 - IoU < 0.15``).
DUPLICATE_IOU = 0.85
#: Detections considered per frame (the best-scored ones): bounds the live tracks too.
MAX_DETECTIONS_PER_FRAME = 1000

class Tracker:
    """BoT-SORT-style tracker for one camera.

    Args:
        config: the ``[tracker]`` section.
        fps: camera frame rate [frames/s]; scales the lost buffer and converts ``t`` to frames.
        ids: source of track ids (default ``1, 2, 3, ...``). Ids are never reused by one tracker;
            inject a counter that continues a persisted value to keep them unique across runs.
    """

    def __init__(
        self, config: TrackerConfig, fps: float, ids: Iterator[int] | None = None
    ) -> None:
        if not math.isfinite(fps) or fps <= 0:
            raise InputError(f"tracker fps must be a positive number, got {fps!r}")
        self.config = config
        self.fps = fps
        #: Frames a lost track survives: BoT-SORT's ``int(fps / 30 * track_buffer)``.
        self.max_lost_frames = max(1, int(fps / 30.0 * config.buffer_frames))
        self.stats = TrackerStats()
        self._ids = ids if ids is not None else itertools.count(1)
        self._frame = 0
        self._t: float | None = None
        # Bounded: live tracks are matched to distinct detections of the latest frame (at most
        # MAX_DETECTIONS_PER_FRAME); lost tracks are capped at config.max_lost_tracks.
        self._active: list[LiveTrack] = []  # tentative and confirmed
        self._lost: list[LiveTrack] = []
        self.continuations = Continuations(round(config.continue_s * fps),
                                           config.continue_distance)

    @property
    def frame(self) -> int:
        """The tracker's frame counter (advanced by :meth:`update`)."""
        return self._frame

    def live_track_count(self) -> int:
        """Tentative, confirmed and lost tracks held in memory."""
        return len(self._active) + len(self._lost)

    def update(
        self,
        detections: Sequence[Detection],
        t: float,
        warp: np.ndarray | None = None,
        features: np.ndarray | None = None,
    ) -> list[TrackedBox]:
        """Advance to the frame captured at ``t`` and associate its detections.

        Args:
            detections: this frame's person detections (any score; below ``track_low`` ignored).
            t: capture time [s] on the injected clock; must not go back.
            warp: optional ``(2, 3)`` affine from the previous frame's pixels to this frame's
                (camera-motion compensation); ``None`` means a still camera.
            features: optional ``(len(detections), D)`` L2-normalized appearance embeddings,
                used when ``config.appearance`` is on.

        Returns:
            The confirmed tracks matched in this frame, Kalman-smoothed boxes, in id order.
        """
        boxes, scores, keep = self._validate(detections, features)
        if features is not None and self.config.appearance:
            features = np.asarray(features, dtype=np.float32)[keep]
        else:
            features = None
        self._advance(t, warp)
        if not self._active and not self._lost and len(boxes) == 0:
            self.stats.frames += 1  # nothing to track and nothing seen
            return []
        matches, new = self._associate(boxes, scores, features)
        self._apply(matches, boxes, scores, features)
        self._start(new, boxes, scores, features)
        self._expire()
        self.stats.frames += 1
        out = [self._output(track) for track in self._active
               if track.state == CONFIRMED and track.last_frame == self._frame]
        return sorted(out, key=lambda box: box.track_id)

    def snapshot(self) -> list[TrackedBox]:
        """Every live track (tentative, confirmed, lost) with its latest (predicted) box."""
        tracks = self._active + self._lost
        return sorted((self._output(track) for track in tracks), key=lambda box: box.track_id)

    # -- steps of update ---------------------------------------------------------------------

    def _validate(
        self, detections: Sequence[Detection], features: np.ndarray | None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(boxes (M, 4), scores (M,), kept indices)`` of usable detections."""
        if features is not None and len(features) != len(detections):
            raise InputError(
                f"tracker features: expected one row per detection ({len(detections)}), "
                f"got {len(features)}"
            )
        if not detections:
            return np.zeros((0, 4)), np.zeros(0), np.zeros(0, dtype=np.int64)
        boxes = np.array([d.box for d in detections], dtype=np.float64).reshape(-1, 4)
        scores = np.array([d.score for d in detections], dtype=np.float64)
        usable = (
            np.isfinite(boxes).all(axis=1)
            & np.isfinite(scores)
            & (boxes[:, 2] > boxes[:, 0])
            & (boxes[:, 3] > boxes[:, 1])
        )
        self.stats.dropped_detections += int((~usable).sum())
        usable &= scores > self.config.track_low
        keep = np.flatnonzero(usable)
        if len(keep) > MAX_DETECTIONS_PER_FRAME:
            self.stats.dropped_detections += len(keep) - MAX_DETECTIONS_PER_FRAME
            best = np.argsort(-scores[keep], kind="stable")[:MAX_DETECTIONS_PER_FRAME]
            keep = np.sort(keep[best])
        return boxes[keep], scores[keep], keep

    def _advance(self, t: float, warp: np.ndarray | None) -> None:
        """Move the frame counter by the elapsed frames and predict every track that far."""
        if not math.isfinite(t):
            raise InputError(f"tracker time must be a finite number of seconds, got {t!r}")
        if self._t is not None and t < self._t:
            raise InputError(f"tracker time went back: from {self._t} s to {t} s")
        steps = 1
        if self._t is not None:
            steps = int(min(max(1, round((t - self._t) * self.fps)), self.max_lost_frames + 1))
        self._t = t
        self._frame += steps
        affine = None if warp is None else np.asarray(warp, dtype=np.float64)
        if affine is not None and (affine.shape != (2, 3) or not np.isfinite(affine).all()):
            raise InputError(f"tracker warp: expected a finite (2, 3) affine, got {affine!r}")
        self.continuations.advance(self._frame, steps, affine)
        tracks = self._active + self._lost
        if not tracks:
            return
        means = np.stack([track.mean for track in tracks])
        covariances = np.stack([track.covariance for track in tracks])
        not_tracked = np.array([track.state == LOST for track in tracks])
        means[not_tracked, 6:8] = 0.0  # a lost box keeps its size (BoT-SORT)
        for _ in range(steps):
            means, covariances = kalman.predict(means, covariances)
        if affine is not None:
            means, covariances = kalman.warp(means, covariances, affine)
        boxes = kalman.xywh_to_xyxy(means[:, :4]).tolist()
        for i, track in enumerate(tracks):
            track.set_state(means[i], covariances[i], boxes[i])

    def _associate(
        self, boxes: np.ndarray, scores: np.ndarray, features: np.ndarray | None
    ) -> tuple[list[tuple[LiveTrack, int]], list[int]]:
        """BoT-SORT's association stages.

        Returns:
            ``(track, detection index)`` matches, and the indices of detections that start new
            tracks.
        """
        config = self.config
        high = np.flatnonzero(scores >= config.track_high)
        low = np.flatnonzero(scores < config.track_high)
        pool = [t for t in self._active if t.state == CONFIRMED] + self._lost
        tentative = [t for t in self._active if t.state == TENTATIVE]
        matches: list[tuple[LiveTrack, int]] = []

        # Stage 1: confirmed + lost tracks vs high-score detections.
        cost = self._cost(pool, boxes[high], scores[high], features, high, fuse=True)
        pairs, rest_tracks, rest_high = linear_assignment(cost, config.match)
        matches += [(pool[r], int(high[c])) for r, c in pairs]
        remaining_high = high[rest_high]

        # Stage 2: still-unmatched confirmed tracks vs low-score detections, IoU only.
        confirmed = [pool[r] for r in rest_tracks if pool[r].state == CONFIRMED]
        cost = self._cost(confirmed, boxes[low], scores[low], None, low, fuse=False)
        pairs, unmatched, _ = linear_assignment(cost, LOW_MATCH)
        matches += [(confirmed[r], int(low[c])) for r, c in pairs]
        for r in unmatched:
            confirmed[r].state = LOST

        # Stage 3: tentative tracks vs the remaining high-score detections.
        cost = self._cost(
            tentative, boxes[remaining_high], scores[remaining_high], features, remaining_high,
            fuse=True,
        )
        pairs, unmatched, rest_new = linear_assignment(cost, TENTATIVE_MATCH)
        matches += [(tentative[r], int(remaining_high[c])) for r, c in pairs]
        unmatched_tentative = {id(tentative[r]) for r in unmatched}
        if unmatched_tentative:
            self.stats.removed += len(unmatched_tentative)
            self._active = [t for t in self._active if id(t) not in unmatched_tentative]

        # Stage 4: new tentative tracks from confident leftovers.
        new = [int(i) for i in remaining_high[rest_new] if scores[i] >= config.new_track]
        return matches, new

    def _cost(
        self,
        tracks: list[LiveTrack],
        boxes: np.ndarray,
        scores: np.ndarray,
        features: np.ndarray | None,
        columns: np.ndarray,
        fuse: bool,
    ) -> np.ndarray:
        """``(len(tracks), len(boxes))`` association cost for one stage."""
        if not tracks or len(boxes) == 0:
            return np.ones((len(tracks), len(boxes)))
        track_boxes = np.array([track.xyxy for track in tracks])
        iou_cost = 1.0 - iou_matrix(track_boxes, boxes)
        cost = fuse_score(iou_cost, scores) if fuse else iou_cost
        if features is not None:
            track_features = [track.feature for track in tracks if track.feature is not None]
            if len(track_features) == len(tracks):
                appearance = embedding_cost(np.stack(track_features), features[columns])
                cost = gate_appearance(
                    iou_cost, cost, appearance, self.config.proximity, self.config.appearance_match
                )
        return cost

    def _apply(
        self,
        matches: list[tuple[LiveTrack, int]],
        boxes: np.ndarray,
        scores: np.ndarray,
        features: np.ndarray | None,
    ) -> None:
        """Kalman-update matched tracks in one batch, revive lost ones, retire missed ones."""
        if matches:
            tracks = [track for track, _ in matches]
            index = np.array([i for _, i in matches])
            means, covariances = kalman.update(
                np.stack([t.mean for t in tracks]),
                np.stack([t.covariance for t in tracks]),
                kalman.xyxy_to_xywh(boxes[index]),
            )
            revived = []
            updated_boxes = kalman.xywh_to_xyxy(means[:, :4]).tolist()
            for k, (track, i) in enumerate(matches):
                track.set_state(means[k], covariances[k], updated_boxes[k])
                track.score = float(scores[i])
                track.last_frame = self._frame
                track.hits += 1
                if track.state == LOST:
                    revived.append(track)
                if track.state != CONFIRMED:
                    if track.state == TENTATIVE:
                        self.stats.confirmed += 1
                        if self.continuations.confirmed(track, self._lost) is not None:
                            self.stats.continued += 1
                    track.state = CONFIRMED
                if features is not None:
                    track.feature = self._smooth(track.feature, features[i])
            if revived:
                revived_ids = {id(t) for t in revived}
                self._lost = [t for t in self._lost if id(t) not in revived_ids]
                self._active.extend(revived)
        newly_lost = [t for t in self._active if t.state == LOST]
        if newly_lost:
            self._active = [t for t in self._active if t.state != LOST]
            self._lost.extend(newly_lost)

    def _start(
        self, indices: list[int], boxes: np.ndarray, scores: np.ndarray,
        features: np.ndarray | None,
    ) -> None:
        if not indices:
            return
        means, covariances = kalman.initiate(kalman.xyxy_to_xywh(boxes[indices]))
        start_boxes = boxes[indices].tolist()
        first_frame = self.stats.frames == 0  # BoT-SORT confirms tracks of the first frame
        for k, i in enumerate(indices):
            track = LiveTrack(
                track_id=next(self._ids), mean=means[k], covariance=covariances[k],
                score=float(scores[i]), start_frame=self._frame, last_frame=self._frame,
                state=CONFIRMED if first_frame else TENTATIVE,
                feature=None if features is None else self._smooth(None, features[i]),
                xyxy=tuple(start_boxes[k]),
            )
            self._active.append(track)
            self.stats.started += 1
            self.stats.confirmed += int(first_frame)

    def _expire(self) -> None:
        """Remove lost tracks past the buffer, duplicates, and the oldest beyond the cap."""
        alive = [t for t in self._lost if self._frame - t.last_frame <= self.max_lost_frames]
        self.stats.removed += len(self._lost) - len(alive)
        if len(alive) < len(self._lost):
            kept = {id(t) for t in alive}
            self.continuations.ended([t for t in self._lost if id(t) not in kept])
        self._lost = alive
        self._remove_duplicates()
        overflow = len(self._lost) - self.config.max_lost_tracks
        if overflow > 0:
            self._lost.sort(key=lambda t: t.last_frame)
            self.continuations.ended(self._lost[:overflow])
            self._lost = self._lost[overflow:]
            self.stats.lost_evicted += overflow
            self.stats.removed += overflow

    def _remove_duplicates(self) -> None:
        """BoT-SORT's duplicate removal: of a confirmed and a lost track on the same person,
        the one tracked for fewer frames goes."""
        confirmed = [t for t in self._active if t.state == CONFIRMED]
        if not confirmed or not self._lost:
            return
        overlap = iou_matrix(
            np.array([t.xyxy for t in confirmed]), np.array([t.xyxy for t in self._lost])
        )
        drop: set[int] = set()
        for p, q in zip(*np.nonzero(overlap > DUPLICATE_IOU), strict=True):
            a, b = confirmed[p], self._lost[q]
            drop.add(id(b) if a.start_frame < b.start_frame else id(a))  # the older one stays
        self.stats.removed += len(drop)
        self._active = [t for t in self._active if id(t) not in drop]
        self._lost = [t for t in self._lost if id(t) not in drop]

    def predecessor(self, track_id: int) -> int | None:
        """The ended or lost track that track ``track_id`` probably continues (a hint for the
        clustering, :mod:`.continuation`), or None."""
        return self.continuations.predecessor(track_id)

    def _smooth(self, previous: np.ndarray | None, feature: np.ndarray) -> np.ndarray:
        """EMA of appearance embeddings, re-normalized (BoT-SORT's ``update_features``)."""
        feature = feature / max(float(np.linalg.norm(feature)), 1e-12)
        if previous is not None:
            alpha = self.config.appearance_momentum
            feature = alpha * previous + (1.0 - alpha) * feature
            feature = feature / max(float(np.linalg.norm(feature)), 1e-12)
        return feature.astype(np.float32)

    def _output(self, track: LiveTrack) -> TrackedBox:
        return TrackedBox(
            track_id=track.track_id, box=track.xyxy, score=track.score, state=track.state,
            hits=track.hits, age_frames=self._frame - track.start_frame,
            predecessor=self.continuations.predecessor(track.track_id),
        )
