"""Is the synthetic camera realistic enough? Person-detector recall and precision on its frames.

The gate (issue 2): on people at least ``min_height_px`` tall and at least ``min_visible``
visible, a COCO-style person detector should find >= 85 % (recall), and >= 90 % of its
detections should be people (precision).

Matching, per frame: detections and ground-truth people are paired greedily by IoU (highest
first) against the person's *visible* box, IoU >= ``iou_threshold``. Recall counts only the
eligible people (tall and visible enough). Precision counts every detection: one paired with any
person (eligible or not; a detection of a half-hidden person is still a person) is true; an
unpaired detection is false unless it lies mostly (>= 50 % of its area) inside some person's
full box (a second box on a partly hidden person, not a hallucination), which is neither counted
true nor false. ``recall_any_box`` is the recall when a detection may also match the person's
full (amodal) box: detectors often box the whole of a partly hidden person.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import cv2
import numpy as np

from hil.render.groundtruth import GroundTruthPerson
from hil.render.renderer import RenderedFrame
from robot_runtime.perception import yolo
from tdsp_core.geometry import iou_matrix
from tdsp_core.types import Detection

if TYPE_CHECKING:
    from robot_runtime.perception.detector import OnnxDetector


@dataclass(slots=True)
class DetectionQuality:
    """Counts over the frames seen so far, with recall and precision."""

    min_height_px: int = 80
    min_visible: float = 0.7
    iou_threshold: float = 0.5
    frames: int = 0
    eligible: int = 0
    found: int = 0
    detections: int = 0
    true_detections: int = 0
    ignored_detections: int = 0
    eligible_cut: int = 0  # eligible people touching the image border
    found_cut: int = 0
    found_any_box: int = 0  # eligible people matched on their visible or their full box
    missed: list[tuple[int, int]] = field(default_factory=list)  # (frame, person id), bounded
    false: list[tuple[int, tuple[int, int, int, int]]] = field(default_factory=list)  # bounded

    @property
    def recall(self) -> float:
        return self.found / self.eligible if self.eligible else float("nan")

    @property
    def recall_any_box(self) -> float:
        return self.found_any_box / self.eligible if self.eligible else float("nan")

    @property
    def precision(self) -> float:
        counted = self.detections - self.ignored_detections
        return self.true_detections / counted if counted else float("nan")

    def summary(self) -> str:
        return (f"frames {self.frames}: recall {self.recall:.3f} ({self.found}/{self.eligible} "
                f"people >= {self.min_height_px} px and >= {self.min_visible:.0%} visible), "
                f"precision {self.precision:.3f} ({self.true_detections}/"
                f"{self.detections - self.ignored_detections} detections); people cut by the "
                f"image border: {self.found_cut}/{self.eligible_cut} found, whole: "
                f"{self.found - self.found_cut}/{self.eligible - self.eligible_cut}; "
                f"recall matching visible or full box {self.recall_any_box:.3f}")

    def add(self, people: Sequence[GroundTruthPerson], detections: Sequence[Detection],
            image_size: tuple[int, int] = (640, 480)) -> None:
        """Score one frame of ``image_size`` (width, height) [px]."""
        index = self.frames
        self.frames += 1
        self.detections += len(detections)
        pairs = _greedy_pairs([p.visible_box for p in people], [d.box for d in detections],
                              self.iou_threshold)
        matched_people = {i for i, _ in pairs}
        either = _greedy_pairs([p.visible_box for p in people], [d.box for d in detections],
                               self.iou_threshold, [p.box for p in people])
        matched_either = {i for i, _ in either}
        matched_detections = {j for _, j in pairs}
        self.true_detections += len(pairs)
        for i, person in enumerate(people):
            height = person.box[3] - person.box[1]
            if height >= self.min_height_px and person.visible_fraction >= self.min_visible:
                x1, y1, x2, y2 = person.box
                cut = x1 <= 0 or y1 <= 0 or x2 >= image_size[0] or y2 >= image_size[1]
                self.eligible += 1
                self.eligible_cut += cut
                self.found_any_box += i in matched_either
                if i in matched_people:
                    self.found += 1
                    self.found_cut += cut
                elif len(self.missed) < 1000:
                    self.missed.append((index, person.id))
        for j, detection in enumerate(detections):
            if j in matched_detections:
                continue
            box = tuple(int(round(v)) for v in detection.box)
            if any(_inside_fraction(detection.box, p.box) >= 0.5 for p in people):
                self.ignored_detections += 1
            elif len(self.false) < 1000:
                self.false.append((index, box))  # type: ignore[arg-type]


def _inside_fraction(box: Sequence[float], container: Sequence[float]) -> float:
    ix = max(0.0, min(box[2], container[2]) - max(box[0], container[0]))
    iy = max(0.0, min(box[3], container[3]) - max(box[1], container[1]))
    area = (box[2] - box[0]) * (box[3] - box[1])
    return ix * iy / area if area > 0 else 0.0


def _greedy_pairs(truth: Sequence[Sequence[float]], found: Sequence[Sequence[float]],
                  threshold: float, alternative: Sequence[Sequence[float]] | None = None
                  ) -> list[tuple[int, int]]:
    """Pairs ``(truth index, found index)`` by descending IoU >= ``threshold``, one-to-one.

    With ``alternative`` (one box per truth), a pair scores the better of its two IoUs.
    """
    scores = iou_matrix(np.asarray(truth), np.asarray(found))
    if alternative is not None:
        scores = np.maximum(scores, iou_matrix(np.asarray(alternative), np.asarray(found)))
    candidates = sorted(
        ((float(scores[i, j]), i, j) for i in range(len(truth)) for j in range(len(found))),
        reverse=True,
    )
    used_t: set[int] = set()
    used_f: set[int] = set()
    pairs = []
    for iou, i, j in candidates:
        if iou < threshold:
            break
        if i in used_t or j in used_f:
            continue
        used_t.add(i)
        used_f.add(j)
        pairs.append((i, j))
    return pairs


def evaluate(frames: Iterable[RenderedFrame], detect: Callable[[np.ndarray], Sequence[Detection]],
             min_height_px: int = 80, min_visible: float = 0.7, through_jpeg: bool = True
             ) -> DetectionQuality:
    """Run ``detect`` on each frame (as served: JPEG-decoded by default) and score it."""
    quality = DetectionQuality(min_height_px=min_height_px, min_visible=min_visible)
    for frame in frames:
        image = _decoded(frame) if through_jpeg else frame.image
        quality.add(frame.people, detect(image), (image.shape[1], image.shape[0]))
    return quality


def evaluate_sweep(frames: Iterable[RenderedFrame], detector: OnnxDetector,
                   score_thresholds: Sequence[float], nms_ious: Sequence[float],
                   min_height_px: int = 80, min_visible: float = 0.7
                   ) -> dict[tuple[float, float], DetectionQuality]:
    """:func:`evaluate` for every (score threshold, NMS IoU) pair, one model run per frame.

    The model runs once per (JPEG-decoded) frame; each pair re-runs only the decode and NMS on
    that output, so every cell is exactly what ``detector`` configured with that pair returns.
    """
    cells = {(t, u): DetectionQuality(min_height_px=min_height_px, min_visible=min_visible)
             for t in score_thresholds for u in nms_ious}
    for frame in frames:
        image = _decoded(frame)
        output, geometry = detector.raw_output(image)
        for (threshold, nms_iou), quality in cells.items():
            found = yolo.postprocess(output, geometry, detector.person_class_ids, threshold,
                                     nms_iou, detector.max_detections,
                                     detector.max_box_fraction)
            quality.add(frame.people, found, (image.shape[1], image.shape[0]))
    return cells


def _decoded(frame: RenderedFrame) -> np.ndarray:
    image = cv2.imdecode(np.frombuffer(frame.jpeg(), np.uint8), cv2.IMREAD_COLOR)
    if image is None:
        raise ValueError("a rendered frame's JPEG did not decode")
    return image


def project_onnx_detector(model: str | None = None, input_size: int | None = None,
                          score_threshold: float | None = None) -> OnnxDetector:
    """The daemon's detector as ``[detector]`` configures it (default: its defaults), one thread.

    Args:
        model: ``"int8"`` (prepared), ``"fp32"`` or a path; ``None`` is the daemon's default.
        input_size: long side of the input [px]; ``None`` is the daemon's default.
        score_threshold: ``None`` is the daemon's default.
    """
    from robot_runtime.config.base import parse_model
    from robot_runtime.config.detector import DetectorConfig
    from robot_runtime.perception.detector import OnnxDetector

    chosen = {"model": model, "input_size": input_size, "score_threshold": score_threshold}
    config = parse_model(DetectorConfig, {k: v for k, v in chosen.items() if v is not None},
                         source="detector")
    return OnnxDetector.from_config(config)


def project_detector(model: str | None = None, input_size: int | None = None,
                     score_threshold: float | None = None
                     ) -> Callable[[np.ndarray], Sequence[Detection]]:
    """:func:`project_onnx_detector`'s ``detect``."""
    return project_onnx_detector(model, input_size, score_threshold).detect
