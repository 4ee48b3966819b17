"""Physical collision resolution: bodies never overlap walls, obstacles or each other."""

from __future__ import annotations

import numpy as np
import pytest

from hil.world.scenario import Scenario, load_scenario
from hil.world.simulation import World
from hil.world.venue import obstacle_distance
from robot_runtime.config.base import parse_model

PILLAR = {"kind": "pillar", "x": 12.5, "y": 12.5, "size_x": 0.6, "height": 3.5}


def world_with(poses: list[list[float]], obstacles: list[dict] | bool = False) -> World:
    scenario = parse_model(Scenario, {
        "people": 3, "robots": len(poses), "robot_poses": poses, "obstacles": obstacles,
        "base": {"odom_v_noise": 0.0, "odom_w_noise": 0.0},
    })
    world = World(scenario, seed=0)
    world.crowd.pos[:] = [[1.0, 24.0], [2.0, 24.0], [3.0, 24.0]]
    world.crowd.pause_left[:] = 1e6
    return world


def test_robot_stops_at_a_wall_and_reports_zero_speed() -> None:
    world = world_with([[2.0, 12.5, np.pi]])
    for _ in range(100):  # 5 s at 0.8 m/s towards the west wall 2 m away
        world.step({0: (0.8, 0.0)})
    x, _, _ = world.true_pose(0)
    assert x == pytest.approx(0.215, abs=1e-9)
    assert world.fleet.v[0] == pytest.approx(0.0, abs=1e-9)
    assert world.proximity(0)[0] == pytest.approx(0.0, abs=1e-9)  # beam 0 faces the wall


def test_robot_does_not_enter_a_pillar() -> None:
    world = world_with([[10.0, 12.5, 0.0]], [PILLAR])
    pillar = world.obstacles[0]
    for _ in range(200):
        world.step({0: (0.8, 0.0)})
        assert obstacle_distance(*world.true_pose(0)[:2], pillar) >= 0.215 - 1e-6


def test_two_robots_head_on_share_the_push() -> None:
    world = world_with([[10.0, 12.5, 0.0], [15.0, 12.5, np.pi]])
    for _ in range(200):
        world.step({0: (0.5, 0.0), 1: (0.5, 0.0)})
    a, b = world.true_pose(0), world.true_pose(1)
    assert b[0] - a[0] == pytest.approx(0.43, abs=0.02)
    assert (a[0] + b[0]) / 2 == pytest.approx(12.5, abs=0.02)  # symmetric: half each


def test_crowd_never_overlaps_obstacles_or_walls() -> None:
    world = World(load_scenario("fifty-people-obstacles"), seed=5)
    worst_obstacle, worst_wall = np.inf, np.inf
    for _ in range(600):  # 30 s
        world.step({r: (0.8, 0.0) for r in world.robot_ids})
        radius = world.crowd.radius
        clearance = world.geometry.clearance(world.crowd.pos) - radius
        worst_obstacle = min(worst_obstacle, float(clearance.min()))
        walls = world.geometry.wall_distances(world.fleet.pose[:, :2]) - world.fleet.radius[:, None]
        worst_wall = min(worst_wall, float(walls.min()))
    assert worst_obstacle > -0.02  # at most 2 cm penetration after resolution
    assert worst_wall > -1e-9


def test_people_keep_apart_from_each_other() -> None:
    world = World(load_scenario("fifty-people"), seed=2)
    overlaps = []
    for _ in range(400):
        world.step({})
        p = world.crowd.pos
        d = np.hypot(*(p[:, None, :] - p[None, :, :]).transpose(2, 0, 1))
        np.fill_diagonal(d, np.inf)
        overlaps.append(float((2 * world.crowd.radius[0] - d).max()))
    assert max(overlaps) < 0.05  # a few cm of squeeze at most


def test_people_walk_around_a_standing_robot() -> None:
    world = world_with([[12.5, 12.5, 0.0]])
    world.crowd.pos[:] = [[8.0, 12.5], [1.0, 24.0], [3.0, 24.0]]
    world.crowd.pause_left[:] = [0.0, 1e6, 1e6]
    world.crowd.goal[0] = [17.0, 12.5]  # straight through the robot
    world.crowd.best_dist[0] = 9.0
    closest = np.inf
    for _ in range(300):  # 15 s
        world.step({0: (0.0, 0.0)})
        closest = min(closest, float(np.hypot(*(world.crowd.pos[0] - [12.5, 12.5]))))
    assert closest > 0.25 + 0.215 - 0.02  # steered around (at most 2 cm of contact)
    assert world.crowd.pos[0, 0] > 13.0  # and got past
    assert world.true_pose(0)[:2] == pytest.approx((12.5, 12.5), abs=0.05)


def test_two_people_head_on_pass_each_other() -> None:
    world = world_with([[2.0, 2.0, 0.0]])
    world.crowd.pos[:] = [[8.0, 12.5], [17.0, 12.5], [3.0, 24.0]]
    world.crowd.pause_left[:] = [0.0, 0.0, 1e6]
    world.crowd.goal[:2] = [[18.0, 12.5], [7.0, 12.5]]
    world.crowd.best_dist[:2] = 10.0
    world.crowd.pref_speed[:2] = 1.0
    closest = np.inf
    for _ in range(240):  # 12 s
        world.step({})
        closest = min(closest, float(np.hypot(*(world.crowd.pos[0] - world.crowd.pos[1]))))
    assert closest > 2 * 0.25 - 0.02
    assert world.crowd.pos[0, 0] > 15.0 and world.crowd.pos[1, 0] < 10.0
