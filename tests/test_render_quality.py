"""The synthetic camera fools a real person detector (a few frames, loose bounds; see docs)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hil.render.camera_spec import CameraSpec
from hil.render.groundtruth import GroundTruthPerson
from hil.render.quality import (
    DetectionQuality,
    evaluate,
    evaluate_sweep,
    project_detector,
    project_onnx_detector,
)
from hil.render.renderer import Renderer
from hil.render.samples import hall_venue, random_appearance
from hil.world.state import PersonState, RobotState, WorldSnapshot
from tdsp_core.types import Detection


def scene(seed: int) -> WorldSnapshot:
    rng = np.random.default_rng(seed)
    robot = RobotState(0, 3.0, 12.5, 0.0, 0.3, 0.0)
    people = tuple(
        PersonState(k, 6.5 + 1.6 * k + float(rng.uniform(-0.3, 0.3)),
                    12.5 + (k - 2) * 0.9 + float(rng.uniform(-0.2, 0.2)),
                    float(rng.uniform(-math.pi, math.pi)), float(rng.uniform(0.0, 1.3)),
                    float(rng.uniform(0, 2 * math.pi)), random_appearance(rng, hat=False))
        for k in range(5))
    return WorldSnapshot(0.0, seed, hall_venue(), (), people, (robot,))


def test_scoring_counts_by_hand() -> None:
    quality = DetectionQuality()
    people = [GroundTruthPerson(1, (0, 0, 50, 100), (0, 0, 50, 100), 1.0, 5.0),
              GroundTruthPerson(2, (100, 0, 140, 90), (100, 0, 140, 90), 1.0, 5.0),
              GroundTruthPerson(3, (200, 0, 220, 40), (200, 0, 220, 40), 1.0, 20.0)]
    detections = [Detection((1.0, 2.0, 50.0, 100.0), 0.9),
                  Detection((202.0, 0.0, 220.0, 40.0), 0.5),
                  Detection((400.0, 300.0, 450.0, 400.0), 0.4)]
    quality.add(people, detections)
    assert (quality.eligible, quality.found) == (2, 1)  # person 3 is under 80 px
    assert (quality.detections, quality.true_detections) == (3, 2)
    assert quality.recall == pytest.approx(0.5)
    assert quality.precision == pytest.approx(2 / 3)


def test_detector_finds_rendered_people() -> None:
    renderer = Renderer(CameraSpec(), hall_venue(), (), 11)
    frames = [renderer.render(scene(seed), 0) for seed in range(6)]
    quality = evaluate(frames, project_detector())
    assert quality.eligible >= 12
    assert quality.recall >= 0.7, quality.summary()
    assert quality.precision >= 0.8, quality.summary()


def test_sweep_cells_equal_the_detector_configured_so() -> None:
    renderer = Renderer(CameraSpec(), hall_venue(), (), 11)
    frames = [renderer.render(scene(seed), 0) for seed in range(3)]
    detector = project_onnx_detector()
    cells = evaluate_sweep(frames, detector, [0.1, detector.score_threshold, 0.6],
                           [detector.nms_iou])
    alone = evaluate(frames, detector.detect)
    same = cells[(detector.score_threshold, detector.nms_iou)]
    assert (same.found, same.detections, same.true_detections) == (
        alone.found, alone.detections, alone.true_detections)
    counts = [cells[(t, detector.nms_iou)].detections for t in (0.1, detector.score_threshold, 0.6)]
    assert counts == sorted(counts, reverse=True) and counts[0] > counts[2]


def test_amodal_detection_counts_only_in_recall_any_box() -> None:
    quality = DetectionQuality()
    # Legs hidden (visible box 90 of 200 rows, but the torso carries most of the pixels);
    # the detector boxes the whole person: IoU 0.45 with the visible box, 1.0 with the full one.
    hidden_legs = GroundTruthPerson(1, (0, 0, 50, 200), (0, 0, 50, 90), 0.75, 4.0)
    quality.add([hidden_legs], [Detection((0.0, 0.0, 50.0, 200.0), 0.8)])
    assert quality.found == 0 and quality.found_any_box == 1
    assert quality.ignored_detections == 1  # inside the person's box: not a false positive
    assert math.isnan(quality.precision)
