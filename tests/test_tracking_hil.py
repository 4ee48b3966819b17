"""Tracking on rendered HIL frames: the project's detector, tracker and CMC against ground truth.

One robot of the ``fifty-people`` scenario drives slowly and alternates 2 s straight with 2 s
turning at 0.6 rad/s (~35 px of image motion a frame at 10 fps). Frames go through JPEG like the
served camera, then the fp32 detector at 480 px, sparse-flow CMC and the colour embedding; the
recorded detections are then tracked with each configuration. Ground truth is each person's
visible box; people less than half visible or under 40 px tall are "don't care" (neither a miss
when not found nor a false positive when found), as in MOT benchmarks.

The packaged YOLOv8s person model scores these figures low (median 0.36 at score >= 0.1): with
BoT-SORT's default ``new_track = 0.7`` hardly any track starts, so the table holds both the
defaults and thresholds lowered to 0.3 for this model (the best of a sweep over 0.2-0.5).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
import pytest

from robot_runtime.config.detector import DetectorConfig
from robot_runtime.config.tracker import TrackerConfig
from robot_runtime.perception.cmc import SparseFlowCMC
from robot_runtime.perception.tracking import Tracker, color_embeddings
from robot_runtime.types import Detection
from tests.test_tracking_quality import _iou_distances, mot_scores

pytestmark = pytest.mark.slow

FRAMES = 80
FPS = 10.0
MIN_VISIBLE, MIN_HEIGHT_PX = 0.5, 40.0


@dataclass
class RecordedFrame:
    t: float
    detections: list[Detection]
    warp: np.ndarray
    features: np.ndarray
    truth: list[tuple[int, tuple[float, float, float, float]]]
    ignore: list[tuple[float, float, float, float]]


@pytest.fixture(scope="module")
def recording() -> list[RecordedFrame]:
    from hil.render.renderer import Renderer
    from hil.world.scenario import load_scenario
    from hil.world.simulation import World
    from robot_runtime.perception.detector import OnnxDetector

    scenario = load_scenario("fifty-people")
    world = World(scenario, seed=3)
    renderer = Renderer(scenario.camera, world.venue, world.obstacles, seed=3)
    detector = OnnxDetector.from_config(
        DetectorConfig(model="fp32", input_size=480, score_threshold=0.1)
    )
    cmc = SparseFlowCMC()
    steps = round(1.0 / FPS / world.dt)
    frames = []
    for k in range(FRAMES):
        turn = 0.6 if (k // 20) % 2 else 0.0
        for _ in range(steps):
            world.step({1: (0.2, turn)})
        rendered = renderer.render(world.snapshot(), 1)
        image = cv2.imdecode(np.frombuffer(rendered.jpeg(), np.uint8), cv2.IMREAD_COLOR)
        detections = detector.detect(image)
        boxes = np.array([d.box for d in detections]).reshape(-1, 4)
        truth, ignore = [], []
        for person in rendered.people:
            box = tuple(float(v) for v in person.visible_box)
            if person.visible_fraction >= MIN_VISIBLE and box[3] - box[1] >= MIN_HEIGHT_PX:
                truth.append((person.id, box))
            else:
                ignore.append(box)
        frames.append(RecordedFrame(
            rendered.t, detections, cmc.estimate(image, [d.box for d in detections]),
            color_embeddings(image, boxes), truth, ignore,
        ))
    return frames


def evaluate(frames: list[RecordedFrame], config: TrackerConfig, cmc: bool) -> dict[str, float]:
    tracker = Tracker(config, FPS)
    truth, hypotheses = [], []
    for frame in frames:
        boxes = tracker.update(frame.detections, frame.t, warp=frame.warp if cmc else None,
                               features=frame.features if config.appearance else None)
        found = [(box.track_id, box.box) for box in boxes]
        if frame.ignore and found:  # drop hypotheses on don't-care people
            distances = _iou_distances(frame.ignore, [box for _, box in found])
            found = [h for j, h in enumerate(found) if np.isnan(distances[:, j]).all()]
        truth.append(frame.truth)
        hypotheses.append(found)
    return mot_scores(truth, hypotheses)


LOWERED = {"track_high": 0.3, "new_track": 0.3}
CONFIGS = {
    "defaults": TrackerConfig(),
    "lowered": TrackerConfig(**LOWERED),
    "lowered+appearance": TrackerConfig(**LOWERED, appearance=True),
}

#: (config, cmc) -> (IDF1 floor, MOTA floor), measured values in the comments, rounded down to
#: 0.01. They hold for this renderer and detector: when either changes (more realistic figures,
#: a better model), re-measure and raise them. Detector alone on these frames (visible GT,
#: IoU >= 0.5): recall 0.57 / 0.47 / 0.34 at score >= 0.1 / 0.25 / 0.4, which bounds MOTA.
REGRESSION = {
    ("defaults", "off"): (0.01, 0.0),  # IDF1 0.0124, MOTA 0.0063, 0 switches
    ("defaults", "sparse"): (0.11, 0.06),  # IDF1 0.1113, MOTA 0.0657, 0 switches
    ("lowered", "off"): (0.40, 0.22),  # IDF1 0.4083, MOTA 0.2269, 31 switches
    ("lowered", "sparse"): (0.49, 0.30),  # IDF1 0.4969, MOTA 0.3083, 14 switches
    ("lowered+appearance", "sparse"): (0.47, 0.29),  # IDF1 0.4786, MOTA 0.2989, 18 switches
}


@pytest.mark.parametrize(("config", "cmc"), sorted(REGRESSION))
def test_hil_tracking_quality_does_not_regress(
    recording: list[RecordedFrame], config: str, cmc: str
) -> None:
    scores = evaluate(recording, CONFIGS[config], cmc == "sparse")
    print(f"{config}/{cmc}: IDF1 {scores['idf1']:.4f} MOTA {scores['mota']:.4f} "
          f"switches {scores['num_switches']:.0f}")
    idf1_floor, mota_floor = REGRESSION[(config, cmc)]
    assert scores["idf1"] >= idf1_floor and scores["mota"] >= mota_floor


def test_sparse_flow_cmc_helps_while_turning(recording: list[RecordedFrame]) -> None:
    off = evaluate(recording, CONFIGS["lowered"], cmc=False)
    on = evaluate(recording, CONFIGS["lowered"], cmc=True)
    assert on["idf1"] > off["idf1"]
    assert on["num_switches"] <= off["num_switches"]


def test_cmc_measures_the_turn(recording: list[RecordedFrame]) -> None:
    """While turning the estimated shift is large and sideways; driving straight it is small."""
    shifts = np.array([frame.warp[0, 2] for frame in recording])
    turning = np.array([(k // 20) % 2 == 1 for k in range(FRAMES)])
    turning[[20, 40, 60]] = False  # the first frame of a turn still sees the motor spin up
    assert np.median(np.abs(shifts[turning])) > 15.0
    assert np.median(np.abs(shifts[~turning])) < 5.0
