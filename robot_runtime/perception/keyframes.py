"""Key-frame selection: which tracked people get described, from which frame.

Describing every frame is what made the paper's pipeline heavy. :class:`KeyframeSelector` scores
each confirmed track's view (:func:`view_quality`) and queues a crop for the describer at most
once per ``interval_s`` per track, sooner when the view is ``better_view`` times better than the
last described one. A track waiting in the queue keeps only its best view so far. The queue holds
``queue_size`` crops; when the describer falls behind and the queue is full, the least useful crop
(lowest quality, queued or new) is dropped and counted. OpenCV computes the sharpness.

The selector is the hand-off between the camera thread (:meth:`KeyframeSelector.offer`) and the
identity thread (:meth:`KeyframeSelector.take`, which waits on a condition for a crop). One lock
guards the queue, the described-track memory and the counters; ``offer`` holds it for the whole
frame, so the identity thread sees a frame's views all at once or not at all.
"""

from __future__ import annotations

import logging
import threading
from collections import OrderedDict
from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import cv2
import numpy as np

from robot_runtime.config.keyframes import KeyframesConfig
from tdsp_core.geometry import box_areas, intersection_areas, overlaps
from tdsp_core.types import Box, Frame, TrackedBox

logger = logging.getLogger(__name__)

#: Tracks whose last description is remembered (least recently seen forgotten first).
MAX_REMEMBERED_TRACKS = 4096
#: Crops are scaled to this height before measuring sharpness, so the measure is size-free [px].
SHARPNESS_HEIGHT_PX = 64


def describe_region(box: Box, frame_shape: tuple[int, ...], bottom_margin: float
                    ) -> tuple[int, int, int, int]:
    """The pixels cut for the describer, ``(x1, y1, x2, y2)`` (x2, y2 exclusive): the box, grown
    below by ``bottom_margin`` of its height, clipped to the frame.

    A person detector's box often ends at the shins (on rendered people a tenth of the boxes end
    more than 8 % of the person's height above the feet): the describer, which finds the person's
    extent in the pixels it gets, then reads the thighs as the hips and the shins as the shoes.
    The margin gives it the feet back; a box that does reach the feet gains a strip of floor,
    which the describer's foreground mask leaves out.
    """
    x1, y1, x2, y2 = (int(round(v)) for v in box)
    rows, cols = frame_shape[:2]
    grown = y2 + int(round(bottom_margin * max(0, y2 - y1)))
    return max(0, x1), max(0, y1), min(cols, x2), min(rows, grown)


@dataclass(frozen=True, slots=True)
class Crop:
    """A view of one tracked person chosen for description, with what the camera side knew of
    it when it was cut (so the identity thread, however far behind, needs nothing else)."""

    track_id: int
    frame: int
    t: float
    box: Box
    #: (h, w, 3) uint8 BGR, a copy of the frame region :func:`describe_region` gives
    image: np.ndarray = field(repr=False)
    quality: float  # in (0, 1], see view_quality
    co_visible: frozenset[int] = frozenset()  # other tracks of the frame: other people
    predecessor: int | None = None  # the track this one probably continues (tracker hint)


@dataclass(slots=True)
class KeyframeStats:
    """Counters since the selector started."""

    offered: int = 0  # confirmed track views looked at
    too_small: int = 0
    cut_by_edge: int = 0
    occluded: int = 0
    queued: int = 0
    replaced: int = 0  # a waiting crop replaced by a better view of the same track
    dropped: int = 0  # crops discarded because the queue was full
    taken: int = 0


def overlap_fractions(boxes: np.ndarray) -> np.ndarray:
    """For each box, the largest fraction of its area covered by any one other box.

    Args:
        boxes: ``(N, 4)`` boxes ``(x1, y1, x2, y2)`` [px].

    Returns:
        ``(N,)`` in ``[0, 1]`` (0 for a lone box).
    """
    boxes = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
    if len(boxes) < 2:
        return np.zeros(len(boxes))
    inter = intersection_areas(boxes, boxes)
    np.fill_diagonal(inter, 0.0)
    area = np.clip(boxes[:, 2] - boxes[:, 0], 1e-9, None) * np.clip(boxes[:, 3] - boxes[:, 1],
                                                                    1e-9, None)
    return np.clip(inter.max(axis=1) / area, 0.0, 1.0)


def _covered_by(boxes: np.ndarray, others: np.ndarray, same_iou: float = 0.7) -> np.ndarray:
    """``(N,)`` largest fraction of each box covered by one of ``others`` (``(M, 4)``), skipping
    the ones that are the box itself (IoU >= ``same_iou``)."""
    inter, iou = overlaps(boxes, others)
    area = np.maximum(box_areas(boxes), 1e-9)
    covered = np.where(iou >= same_iou, 0.0, inter / area[:, None])
    return np.clip(covered.max(axis=1), 0.0, 1.0)


def sharpness(crop: np.ndarray) -> float:
    """Variance of the Laplacian of the grey crop scaled to 64 px tall (higher is sharper)."""
    grey = cv2.cvtColor(crop, cv2.COLOR_BGR2GRAY) if crop.ndim == 3 else crop
    height, width = grey.shape
    scale = SHARPNESS_HEIGHT_PX / height
    grey = cv2.resize(grey, (max(1, round(width * scale)), SHARPNESS_HEIGHT_PX),
                      interpolation=cv2.INTER_AREA)
    return float(cv2.Laplacian(grey, cv2.CV_64F).var())


def view_quality(
    crop: np.ndarray, height_px: float, score: float, overlap: float, config: KeyframesConfig
) -> float:
    """How useful a view is for description, in ``[0, 1]``.

    The product of the detector score, a size term (``height / (2 * min_height_px)``, capped at
    1: twice the smallest useful height is as good as it gets), a sharpness term
    (``s / (s + sharpness_ref)``) and the unoccluded fraction ``1 - overlap``.
    """
    size = min(1.0, height_px / (2.0 * config.min_height_px))
    sharp = sharpness(crop)
    return float(score * size * (sharp / (sharp + config.sharpness_ref)) * (1.0 - overlap))


class KeyframeSelector:
    """Picks the crops worth describing from a stream of tracked frames.

    Safe to share between one offering thread and one taking thread (see the module docstring).

    Args:
        config: the ``[keyframes]`` section.
    """

    def __init__(self, config: KeyframesConfig) -> None:
        self.config = config
        self.stats = KeyframeStats()  # written under _ready's lock; read it with snapshot()
        # Waiting crops by track id, in queue order; bound: config.queue_size.
        self._queue: OrderedDict[int, Crop] = OrderedDict()
        # track id -> (t, quality) of its last crop handed out; bound: MAX_REMEMBERED_TRACKS.
        self._described: OrderedDict[int, tuple[float, float]] = OrderedDict()
        self._ready = threading.Condition()  # notified when a crop is queued or on wake()
        self._waiters = 0
        self._woken = 0

    def __len__(self) -> int:
        """Crops waiting in the queue."""
        with self._ready:
            return len(self._queue)

    def snapshot(self) -> KeyframeStats:
        """A consistent copy of the counters."""
        with self._ready:
            return replace(self.stats)

    def waiting(self) -> bool:
        """A thread is blocked in :meth:`take`."""
        with self._ready:
            return self._waiters > 0

    def wake(self) -> None:
        """Release every thread waiting in :meth:`take` (it returns ``None``): used at stop."""
        with self._ready:
            self._woken += 1
            self._ready.notify_all()

    def offer(
        self, frame: Frame, tracks: Sequence[TrackedBox], occluders: Sequence[Box] = ()
    ) -> None:
        """Consider this frame's confirmed tracks for description.

        Args:
            frame: the camera frame the track boxes refer to.
            tracks: the tracker's output for that frame; every box counts as a possible occluder,
                only ``"confirmed"`` ones are candidates.
            occluders: more people boxes of the frame that may cover a track (e.g. all the
                detections, tracked or not); a box overlapping a track with IoU >= 0.7 is taken
                to be that track itself and ignored for it.
        """
        if not tracks:
            return
        with self._ready:
            self._offer(frame, tracks, occluders)

    def _offer(self, frame: Frame, tracks: Sequence[TrackedBox], occluders: Sequence[Box]) -> None:
        height, width = frame.image.shape[:2]
        boxes = np.array([track.box for track in tracks], dtype=np.float64)
        overlaps = overlap_fractions(boxes)
        if len(occluders):
            overlaps = np.maximum(overlaps, _covered_by(boxes, np.asarray(occluders, np.float64)))
        margin = self.config.edge_margin_px
        in_frame = frozenset(track.track_id for track in tracks)
        for track, overlap in zip(tracks, overlaps, strict=True):
            if track.state != "confirmed":
                continue
            self.stats.offered += 1
            x1, y1, x2, y2 = track.box
            if y2 - y1 < self.config.min_height_px:
                self.stats.too_small += 1
            elif x1 < margin or y1 < margin or x2 > width - margin or y2 > height - margin:
                self.stats.cut_by_edge += 1
            elif overlap > self.config.max_overlap:
                self.stats.occluded += 1
            else:
                self._consider(frame, track, float(overlap), in_frame)

    def take(self, timeout: float = 0.0) -> Crop | None:
        """The oldest waiting crop (and it counts as described), or ``None``.

        Args:
            timeout: how long to wait for a crop when none is queued [s]; 0 returns at once.
                :meth:`wake` ends the wait early.
        """
        with self._ready:
            if not self._queue and timeout > 0:
                woken = self._woken
                self._waiters += 1
                try:
                    self._ready.wait_for(lambda: self._queue or self._woken != woken, timeout)
                finally:
                    self._waiters -= 1
            if not self._queue:
                return None
            _, crop = self._queue.popitem(last=False)
            self._remember(crop.track_id, crop.t, crop.quality)
            self.stats.taken += 1
            return crop

    def _consider(self, frame: Frame, track: TrackedBox, overlap: float,
                  in_frame: frozenset[int]) -> None:
        """Queue, replace or skip one admissible view (``in_frame``: the frame's track ids)."""
        waiting = self._queue.get(track.track_id)
        last = self._described.get(track.track_id)
        if track.track_id in self._described:
            self._described.move_to_end(track.track_id)
        due = last is None or frame.t - last[0] >= self.config.interval_s
        ceiling = track.score * (1.0 - overlap)  # quality can be at most this: skip the pixels
        if waiting is not None and ceiling <= waiting.quality:
            return
        if waiting is None and not due and last is not None:
            if ceiling < self.config.better_view * last[1]:
                return
        crop = self._cut(frame, track, overlap, in_frame)
        if waiting is not None:
            if crop.quality > waiting.quality:
                self._queue[track.track_id] = crop  # keeps its place in the queue
                self.stats.replaced += 1
            return
        if not due and last is not None and crop.quality < self.config.better_view * last[1]:
            return
        self._enqueue(crop)

    def _enqueue(self, crop: Crop) -> None:
        if len(self._queue) >= self.config.queue_size:
            worst = min(self._queue.values(), key=lambda queued: queued.quality)
            self.stats.dropped += 1
            if crop.quality <= worst.quality:
                return
            del self._queue[worst.track_id]
        self._queue[crop.track_id] = crop
        self.stats.queued += 1
        self._ready.notify()

    def _cut(self, frame: Frame, track: TrackedBox, overlap: float,
             in_frame: frozenset[int]) -> Crop:
        x1, y1, x2, y2 = describe_region(track.box, frame.image.shape, self.config.bottom_margin)
        image = np.ascontiguousarray(frame.image[y1:y2, x1:x2])
        height = int(round(track.box[3])) - int(round(track.box[1]))
        box_rows = image[: max(1, int(round(track.box[3])) - y1)]  # the quality is the box's
        quality = view_quality(box_rows, height, track.score, overlap, self.config)
        return Crop(track.track_id, frame.index, frame.t, track.box, image, quality,
                    in_frame - {track.track_id}, track.predecessor)

    def _remember(self, track_id: int, t: float, quality: float) -> None:
        self._described[track_id] = (t, quality)
        self._described.move_to_end(track_id)
        while len(self._described) > MAX_REMEMBERED_TRACKS:
            self._described.popitem(last=False)
