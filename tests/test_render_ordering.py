"""Painter's order: occluders are drawn after what they hide, whatever their centre distances."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hil.render.ordering import Footprint, in_front, paint_order, ray_entry


def square(depth: float, lateral: float, half: float) -> Footprint:
    return Footprint(np.array([(depth - half, lateral - half), (depth + half, lateral - half),
                               (depth + half, lateral + half), (depth - half, lateral + half)]))


def rectangle(d0: float, d1: float, l0: float, l1: float) -> Footprint:
    return Footprint(np.array([(d0, l0), (d1, l0), (d1, l1), (d0, l1)]))


def test_ray_entry_hits_the_near_face() -> None:
    assert ray_entry(square(5.0, 0.0, 1.0).polygon, 0.0) == pytest.approx(4.0)
    assert math.isinf(ray_entry(square(5.0, 3.0, 1.0).polygon, 0.0))


def test_long_box_is_behind_a_person_near_its_far_end() -> None:
    # A 10 m long booth running away from the camera on the left; a person just right of its
    # far part (farther than the booth's centre, yet in front of the booth along the rays they
    # share), and one hidden behind its near end.
    booth = rectangle(2.0, 12.0, 1.0, 2.0)
    beside = square(9.0, 0.7, 0.25)
    hidden = square(6.0, 3.0, 0.25)
    assert in_front(beside, booth) is True
    assert in_front(booth, hidden) is True
    order = paint_order([booth, beside, hidden], [True, False, False])
    assert order.index(booth_index := 0) > order.index(2)
    assert order.index(1) > order.index(booth_index)


def test_disjoint_views_keep_far_to_near() -> None:
    left, right = square(8.0, 3.0, 0.3), square(3.0, -3.0, 0.3)
    assert in_front(left, right) is None
    assert paint_order([right, left], [False, False]) == [1, 0]


@pytest.mark.parametrize("count", [2, 5, 20])
def test_people_in_a_row_are_drawn_far_to_near(count: int) -> None:
    row = [square(2.0 + k, 0.05 * k, 0.25) for k in range(count)]
    assert paint_order(row, [False] * count) == list(range(count))[::-1]
