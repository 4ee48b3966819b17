"""Tracking on rendered HIL frames: the project's detector, CMC and tracker against ground truth.

The regression table tracks the recorded inputs of ``tests/fixtures/tracking_hil.npz`` (made by
``python -m tests.fixtures.make_tracking_hil``: a robot in the ``fifty-people`` scenario driving
and turning, fp32 detector at 480 px, sparse-flow CMC, colour embeddings, visible-box ground
truth with "don't care" people). A slow live test renders a fresh sequence with the current
renderer and checks the claims that must hold whatever it draws: CMC measures the turns and helps.

The packaged YOLOv8s person model scores these figures low (median 0.36 at score >= 0.1): with
BoT-SORT's default ``new_track = 0.7`` few tracks start, so the table holds both the defaults and
thresholds lowered to 0.3 for this model (the best of a sweep over 0.2-0.5 on three sequences).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from robot_runtime.config.tracker import TrackerConfig
from robot_runtime.perception.tracking import Tracker
from tests.fixtures.make_tracking_hil import (
    FPS,
    RecordedFrame,
    load,
    record_sequence,
    save,
    turn_rate,
)
from tests.test_tracking_quality import _iou_distances, mot_scores


@pytest.fixture(scope="module")
def recordings() -> dict[str, list[RecordedFrame]]:
    return load()


def evaluate(frames: list[RecordedFrame], config: TrackerConfig, cmc: bool) -> dict[str, float]:
    """Track recorded frames; IDF1/MOTA/switches with don't-care people removed."""
    tracker = Tracker(config, FPS)
    truth, hypotheses = [], []
    for frame in frames:
        boxes = tracker.update(frame.detections, frame.t, warp=frame.warp if cmc else None,
                               features=frame.features if config.appearance else None)
        found = [(box.track_id, box.box) for box in boxes]
        if frame.ignore and found:  # hypotheses on don't-care people count for nothing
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

#: (sequence, config, cmc) -> (IDF1 floor, MOTA floor), measured values in the comments,
#: rounded down to 0.01. Re-record the fixture when the renderer or detector changes and
#: re-measure. The detector alone bounds MOTA (visible GT, IoU >= 0.5): recall at score >= 0.1 /
#: 0.25 / 0.4 / 0.7 is 0.56 / 0.46 / 0.32 / 0.03 on s3r1 (8.4 people a frame) and 0.72 / 0.68 /
#: 0.59 / 0.05 on s7r0 (4.9 people a frame).
REGRESSION = {
    ("s3r1", "defaults", "off"): (0.09, 0.04),  # IDF1 0.0908, MOTA 0.0479, 3 switches
    ("s3r1", "defaults", "sparse"): (0.20, 0.11),  # IDF1 0.2016, MOTA 0.1108, 0 switches
    ("s3r1", "lowered", "off"): (0.35, 0.17),  # IDF1 0.3570, MOTA 0.1766, 32 switches
    ("s3r1", "lowered", "sparse"): (0.46, 0.25),  # IDF1 0.4614, MOTA 0.2560, 8 switches
    ("s3r1", "lowered+appearance", "sparse"): (0.49, 0.27),  # IDF1 0.4955, MOTA 0.2725, 7
    ("s7r0", "lowered", "off"): (0.41, 0.26),  # IDF1 0.4143, MOTA 0.2641, 44 switches
    ("s7r0", "lowered", "sparse"): (0.59, 0.44),  # IDF1 0.5997, MOTA 0.4462, 13 switches
    ("s7r0", "lowered+appearance", "sparse"): (0.62, 0.46),  # IDF1 0.6261, MOTA 0.4692, 11
}


@pytest.mark.parametrize(("sequence", "config", "cmc"), sorted(REGRESSION))
def test_hil_tracking_quality_does_not_regress(
    recordings: dict[str, list[RecordedFrame]], sequence: str, config: str, cmc: str
) -> None:
    scores = evaluate(recordings[sequence], CONFIGS[config], cmc == "sparse")
    print(f"{sequence}/{config}/{cmc}: IDF1 {scores['idf1']:.4f} MOTA {scores['mota']:.4f} "
          f"switches {scores['num_switches']:.0f}")
    idf1_floor, mota_floor = REGRESSION[(sequence, config, cmc)]
    assert scores["idf1"] >= idf1_floor and scores["mota"] >= mota_floor


@pytest.mark.parametrize("sequence", ["s3r1", "s7r0"])
def test_cmc_helps_on_the_recorded_turns(
    recordings: dict[str, list[RecordedFrame]], sequence: str
) -> None:
    off = evaluate(recordings[sequence], CONFIGS["lowered"], cmc=False)
    on = evaluate(recordings[sequence], CONFIGS["lowered"], cmc=True)
    assert on["idf1"] > off["idf1"] + 0.05
    assert on["num_switches"] < off["num_switches"]


def _turning(frames: int) -> np.ndarray:
    turning = np.array([turn_rate(k) > 0 for k in range(frames)])
    starts = [k for k in range(1, frames) if turning[k] and not turning[k - 1]]
    turning[starts] = False  # the first frame of a turn still sees the motor spin up
    return turning


@pytest.mark.slow
def test_live_render_cmc_measures_turns_and_helps(tmp_path: Path) -> None:
    """Fresh frames from the current renderer (not the fixture): the claims still hold."""
    frames = record_sequence(seed=3, robot=1, frames=60)
    shifts = np.abs([frame.warp[0, 2] for frame in frames])
    turning = _turning(len(frames))
    assert np.median(shifts[turning]) > 15.0
    assert np.median(shifts[~turning]) < 5.0
    off = evaluate(frames, CONFIGS["lowered"], cmc=False)
    on = evaluate(frames, CONFIGS["lowered"], cmc=True)
    assert on["idf1"] > off["idf1"]
    save(tmp_path / "round_trip.npz", {"live": frames})  # the fixture format keeps everything
    again = load(tmp_path / "round_trip.npz")["live"]
    assert evaluate(again, CONFIGS["lowered"], cmc=True) == pytest.approx(on, abs=0.01)
