"""Ground-truth matching of observation boxes (IoU >= 0.5 with a visible box), by hand."""

from __future__ import annotations

import numpy as np
import pytest

from hil.metrics.matching import assign_ground_truth, iou, match_box, visible_by_frame


def test_iou_by_hand() -> None:
    boxes = np.array([[5, 0, 15, 10], [0, 0, 10, 20], [20, 20, 30, 30], [0, 0, 10, 10],
                      [3, 3, 3, 8]])
    assert iou((0, 0, 10, 10), boxes) == pytest.approx([50 / 150, 100 / 200, 0.0, 1.0, 0.0])


@pytest.mark.parametrize("visible, expected", [
    ([], None),
    ([(4, (0, 0, 10, 20))], 4),  # IoU exactly 0.5 passes
    ([(4, (0, 0, 10, 20.5))], None),  # 100 / 205 < 0.5
    ([(3, (0, 0, 10, 20)), (1, (0, 0, 10, 20))], 1),  # tie: lower id
    ([(3, (0, 0, 10, 20)), (7, (1, 0, 10, 10))], 7),  # 0.9 beats 0.5
])
def test_match_box(visible: list, expected: int | None) -> None:
    assert match_box((0, 0, 10, 10), visible) == expected


def test_matches_only_what_the_origin_robot_saw_in_that_frame() -> None:
    visible = {("r0", 5): [(2, (0, 0, 10, 10))], ("r1", 5): [(9, (100, 0, 110, 10))]}
    observations = [("r0", 5, (0, 0, 10, 10)), ("r1", 5, (0, 0, 10, 10)), ("r0", 6, (0, 0, 10, 10)),
                    ("r1", 5, (101, 0, 110, 10))]
    assert assign_ground_truth(observations, visible) == [2, None, None, 9]


def test_index_from_gt_rows() -> None:
    rows = [{"frame": 3, "t": 0.3, "robot": 1, "pose": [0, 0, 0], "people": [
        {"id": 4, "box": [0, 0, 10, 30], "visible_box": [0, 0, 10, 20], "visible_fraction": 0.7,
         "distance_m": 3.0},
        {"id": 5, "box": [50, 0, 60, 30], "visible_box": None, "visible_fraction": 0.0,
         "distance_m": 5.0}]}]
    index = visible_by_frame(rows, robot_key=lambda r: f"robot-{r}")
    assert index == {("robot-1", 3): [(4, (0.0, 0.0, 10.0, 20.0))]}
    assert assign_ground_truth([("robot-1", 3, (0, 0, 10, 10))], index) == [4]
