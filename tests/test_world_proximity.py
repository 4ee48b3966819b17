"""The proximity ring against hand-computed geometry."""

from __future__ import annotations

import numpy as np
import pytest

from hil.world.scenario import Scenario
from hil.world.simulation import World
from robot_runtime.config.base import parse_model

R = 0.215  # robot radius


def world_with(poses: list[list[float]], obstacles: list[dict] | bool = False,
               people_at: list[list[float]] | None = None) -> World:
    scenario = parse_model(Scenario, {"people": 3, "robots": len(poses), "robot_poses": poses,
                                      "obstacles": obstacles})
    world = World(scenario, seed=0)
    world.crowd.pos[:] = people_at or [[1.0, 24.0], [1.0, 23.0], [2.0, 24.0]]
    return world


def test_ranges_to_walls_in_an_empty_hall() -> None:
    world = world_with([[2.0, 10.0, 0.0]])
    ranges = world.proximity(0)
    assert ranges.shape == (16,)
    assert ranges[8] == pytest.approx(2.0 - R)  # west wall, behind
    assert ranges[12] == pytest.approx(4.0)  # south wall 10 m away: max range
    assert ranges[0] == pytest.approx(4.0)
    # 45 deg behind-left: the west wall at 2 / cos(45 deg)
    assert ranges[6] == pytest.approx(2.0 / np.cos(np.pi / 4) - R)


def test_heading_rotates_the_ring() -> None:
    world = world_with([[2.0, 10.0, np.pi / 2]])
    assert world.proximity(0)[4] == pytest.approx(2.0 - R)  # beam 4 now faces west


def test_ranges_to_a_box_a_pillar_a_person_and_a_robot() -> None:
    booth = {"kind": "booth", "x": 14.0, "y": 12.5, "size_x": 2.0, "size_y": 2.0, "height": 2.2}
    pillar = {"kind": "pillar", "x": 12.5, "y": 15.0, "size_x": 0.6, "height": 3.5}
    world = world_with([[10.0, 12.5, 0.0], [10.0, 10.0, 0.0]], [booth, pillar],
                       people_at=[[8.0, 12.5], [1.0, 24.0], [2.0, 24.0]])
    ranges = world.proximity(0)
    assert ranges[0] == pytest.approx(13.0 - 10.0 - R)  # booth's west face
    assert ranges[8] == pytest.approx(2.0 - 0.25 - R)  # person 2 m west, radius 0.25
    assert ranges[12] == pytest.approx(2.5 - R - R)  # robot 1 2.5 m south
    assert ranges[2] == pytest.approx(2.5 * np.sqrt(2) - 0.3 - R)  # pillar on the 45 deg beam
    assert world.proximity(1)[4] == pytest.approx(2.5 - 2 * R)  # and robot 1 sees robot 0


def test_max_range_and_noise_free_repeatability() -> None:
    world = world_with([[12.5, 12.5, 0.3]])
    assert (world.proximity(0) == 4.0).all()
    assert np.array_equal(world.proximity(0), world.proximity(0))
