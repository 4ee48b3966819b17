"""``tdsp eval pose``: the share of rendered people the describer's pose model finds."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from hil.evaluation.describer import CropView, _best_match, simulated_samples, simulated_views
from hil.evaluation.pose_found import height_bin, measure, view_name
from robot_runtime.cli import main
from robot_runtime.perception.body_parts import KEYPOINT_COUNT, Pose
from tdsp_core.types import Detection


@pytest.mark.parametrize(("degrees", "name"), [
    (0, "front"), (-30, "3/4 front"), (90, "side"), (-100, "side"), (140, "3/4 back"),
    (180, "back"), (-175, "back"),
])
def test_view_names(degrees: float, name: str) -> None:
    assert view_name(math.radians(degrees)) == name


@pytest.mark.parametrize(("height", "name"), [
    (100, "100-140 px"), (139, "100-140 px"), (250, "200-300 px"), (480, ">= 300 px"),
])
def test_height_bins(height: int, name: str) -> None:
    assert height_bin(height) == name


class _ScoreByWidth:
    """A pose model whose score is the crop's width / 100: wide crops are 'people'."""

    def estimate(self, crop: np.ndarray) -> Pose:
        return Pose(keypoints=np.zeros((KEYPOINT_COUNT, 2), np.float32),
                    visibility=np.ones(KEYPOINT_COUNT, np.float32),
                    presence=np.ones(KEYPOINT_COUNT, np.float32),
                    mask=np.ones(crop.shape[:2], np.float32), score=crop.shape[1] / 100)


def test_measure_counts_by_the_describer_floor_and_saves_misses(tmp_path: Path) -> None:
    def view(person: int, rad: float) -> CropView:
        return CropView(person, 0, 10, 120, 1.0, False, rad, 1.0)

    views = [(np.zeros((120, 80, 3), np.uint8), None, view(1, 0.0)),
             (np.zeros((120, 30, 3), np.uint8), None, view(2, math.pi))]
    result = measure(_ScoreByWidth(), views, min_score=0.5, save_missed=tmp_path)
    assert (result.found, result.total) == (1, 2)
    assert [v.person_id for v, _ in result.missed] == [2]
    assert [p.name for p in tmp_path.iterdir()] == ["miss_00010_0_2_0.30.png"]
    table = result.table()
    assert "pose found on 1 / 2 crops (50.0 %)" in table
    assert "back 0/1, front 1/1" in table


def test_views_are_the_describer_evaluations_crops() -> None:
    args = {"scenario": "six-people", "frames": 3, "seed": 1001, "min_height_px": 60}
    views = list(simulated_views(**args))
    samples = list(simulated_samples(**args))
    assert views and len(views) == len(samples)
    for (crop, truth, view), (same_crop, same_truth) in zip(views, samples, strict=True):
        assert np.array_equal(crop, same_crop) and truth == same_truth
        assert view.height_px >= 60 and -math.pi <= view.view_rad <= math.pi


def test_eval_pose_command(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["eval", "pose", "--scenario", "six-people", "--seed", "1001",
                 "--frames", "2", "--min-height", "60", "--per-miss"]) == 0
    out = capsys.readouterr().out
    assert "six-people seed 1001" in out and "pose found on" in out


def test_eval_pose_rejects_a_bad_visible_fraction(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["eval", "pose", "--min-visible", "1.5"]) == 1
    assert "--min-visible must be in [0, 1], got 1.5" in capsys.readouterr().err


def test_eval_describer_hil_with_the_pose_path(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["eval", "describer", "--set", "hil", "--pose", "blazepose", "--scenario",
                 "six-people", "--seed", "1001", "--frames", "2", "--min-height", "60"]) == 0
    assert "hil set: six-people seed 1001" in capsys.readouterr().out


def test_a_person_is_matched_to_the_detection_overlapping_them_best() -> None:
    person = (100.0, 100.0, 140.0, 200.0)
    near, nearer = (104.0, 104.0, 144.0, 204.0), (101.0, 101.0, 141.0, 200.0)
    assert _best_match(person, [near, nearer, (300.0, 100.0, 340.0, 200.0)]) == nearer
    assert _best_match(person, [(120.0, 150.0, 160.0, 250.0)]) is None  # IoU 0.14 < 0.5
    assert _best_match(person, []) is None


def test_with_a_detector_each_person_is_cut_from_their_detection_grown_below() -> None:
    """The robot describes the detector's box, cut as the daemon cuts it. A detector whose boxes
    end 10 % of the person's height above the feet: every person is cut from their own box,
    grown below by the bottom margin; with no detections nobody is scored."""
    args = {"scenario": "six-people", "frames": 3, "seed": 1001, "min_height_px": 60}
    truth = list(simulated_views(**args))
    assert truth
    short = [(x1, y1, x2, y2 - round(0.1 * (y2 - y1))) for _, _, v in truth
             for x1, y1, x2, y2 in [v.box]]

    def detect(image: np.ndarray) -> list[Detection]:
        return [Detection(tuple(map(float, box)), 0.9) for box in short]

    cut = list(simulated_views(**args, detect=detect, bottom_margin=0.2))
    assert [v.person_id for _, _, v in cut] == [v.person_id for _, _, v in truth]
    for (crop, _, view), box in zip(cut, short, strict=True):
        grown = box[3] + round(0.2 * (box[3] - box[1]))
        assert crop.shape[0] == min(grown, 480) - box[1] > view.height_px * 0.95
    assert list(simulated_views(**args, detect=lambda image: [])) == []


@pytest.mark.parametrize(("boxes", "said"), [
    ("detector", "the default detector's boxes, cut as the daemon cuts them"),
    ("truth", "true boxes"),
])
def test_eval_describer_on_rendered_crops_says_whose_boxes(
        boxes: str, said: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["eval", "describer", "--set", "hil", "--scenario", "six-people", "--seed",
                 "1001", "--frames", "2", "--min-height", "60", "--boxes", boxes]) == 0
    out = capsys.readouterr().out
    assert "six-people seed 1001" in out and said in out and "4 target slots" in out
