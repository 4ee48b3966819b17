"""Renderer geometry: pinhole heights, occlusion by obstacles and people, GT against pixels."""

from __future__ import annotations

import dataclasses
import math

import cv2
import numpy as np
import pytest

from hil.render.camera import PinholeCamera
from hil.render.camera_spec import CameraSpec
from hil.render.renderer import Renderer
from hil.render.samples import hall_venue, make_appearance
from hil.world.state import Obstacle, PersonState, RobotState, WorldSnapshot
from tdsp_core.attributes import PersonAttributes

SPEC = CameraSpec()
ROBOT = RobotState(0, 5.0, 12.5, 0.0, 0.0, 0.0)  # looking east along y = 12.5


def person(pid: int, x: float, y: float, height: float = 1.75, heading: float = math.pi,
           speed: float = 0.0) -> PersonState:
    attributes = PersonAttributes(
        presentation="man", skin_tone="medium", hair_color="black", hair_length="short",
        upper_type="t-shirt", upper_color="red", upper_pattern="plain", sleeves="short",
        lower_type="jeans", lower_color="blue", shoes_color="white", accessories=frozenset())
    return PersonState(pid, x, y, heading, speed, 0.0, make_appearance(attributes, height))


def snapshot(people: tuple[PersonState, ...], obstacles: tuple[Obstacle, ...] = (),
             robot: RobotState = ROBOT) -> WorldSnapshot:
    return WorldSnapshot(0.0, 0, hall_venue(), obstacles, people, (robot,))


def render(people: tuple[PersonState, ...], obstacles: tuple[Obstacle, ...] = (), seed: int = 3):
    renderer = Renderer(SPEC, hall_venue(), obstacles, seed)
    return renderer.render(snapshot(people, obstacles), 0)


@pytest.mark.parametrize("distance", [2.5, 4.0, 7.0, 12.0])
def test_person_height_follows_the_pinhole_model(distance: float) -> None:
    focal = PinholeCamera(SPEC).focal_px
    frame = render((person(1, ROBOT.x + distance, ROBOT.y, height=1.75),))
    (seen,) = frame.people
    x1, y1, x2, y2 = seen.box
    expected = focal * 1.75 / distance
    assert abs((y2 - y1) - expected) <= max(2.0, 0.02 * expected)
    # The feet stand on the floor: the bottom row is where the floor at that distance projects.
    floor_row = SPEC.height / 2 + focal * SPEC.mount_height_m / distance
    assert abs(y2 - floor_row) <= max(2.0, 0.02 * expected)
    # Straight ahead: centred on the principal point.
    assert abs((x1 + x2) / 2 - SPEC.width / 2) <= 3
    assert seen.distance_m == pytest.approx(distance, abs=1e-6)
    assert seen.visible_fraction == pytest.approx(1.0)


def test_lateral_offset_moves_the_person_left() -> None:
    focal = PinholeCamera(SPEC).focal_px
    frame = render((person(1, ROBOT.x + 5.0, ROBOT.y + 1.0),))  # 1 m to the robot's left
    (seen,) = frame.people
    centre = (seen.box[0] + seen.box[2]) / 2
    assert centre == pytest.approx(SPEC.width / 2 - focal * 1.0 / 5.0, abs=4)


def test_booth_between_camera_and_person_hides_them() -> None:
    booth = Obstacle("booth", ROBOT.x + 3.0, ROBOT.y, 1.0, 2.0, 2.3, (40, 80, 150))
    frame = render((person(1, ROBOT.x + 6.0, ROBOT.y),), (booth,))
    assert frame.people == []


def test_person_in_front_of_booth_is_whole() -> None:
    booth = Obstacle("booth", ROBOT.x + 6.0, ROBOT.y, 1.0, 2.0, 2.3, (40, 80, 150))
    frame = render((person(1, ROBOT.x + 3.0, ROBOT.y),), (booth,))
    (seen,) = frame.people
    assert seen.visible_fraction == pytest.approx(1.0)


def test_table_hides_the_legs_up_to_its_top_edge() -> None:
    """A 0.75 m table seen from 1.0 m: its far top edge is the last row of the person seen."""
    table = Obstacle("table", ROBOT.x + 3.0, ROBOT.y, 0.8, 2.0, 0.75, (230, 230, 225))
    alone = render((person(1, ROBOT.x + 5.0, ROBOT.y),))
    hidden = render((person(1, ROBOT.x + 5.0, ROBOT.y),), (table,))
    (whole,), (part,) = alone.people, hidden.people
    focal = PinholeCamera(SPEC).focal_px
    far_edge = table.x + table.size_x / 2 - ROBOT.x
    edge_row = SPEC.height / 2 + focal * (SPEC.mount_height_m - table.height) / far_edge
    assert part.visible_box[3] == pytest.approx(edge_row, abs=2)
    assert part.box == whole.box  # the full box does not shrink
    # Visible share = the silhouette rows above the edge, measured on the unoccluded render.
    mask = alone.person_mask == 1
    expected = mask[: int(round(edge_row))].sum() / mask.sum()
    assert part.visible_fraction == pytest.approx(expected, abs=0.02)
    assert 0.3 < part.visible_fraction < 0.9


def test_person_behind_person_is_partly_hidden() -> None:
    near = person(1, ROBOT.x + 3.0, ROBOT.y)
    far = person(2, ROBOT.x + 6.0, ROBOT.y - 0.4)  # 0.4 m to the right, behind
    frame = render((far, near))
    by_id = {p.id: p for p in frame.people}
    assert by_id[1].visible_fraction == pytest.approx(1.0)
    assert 0.05 < by_id[2].visible_fraction < 0.95
    # Every pixel left to the far person lies outside the near person's silhouette.
    near_mask = render((near,)).person_mask == 1
    far_mask = frame.person_mask == 1  # index 0 in this snapshot = the far person
    assert not np.any(near_mask & far_mask)
    alone = render((far,)).person_mask == 1
    assert by_id[2].visible_fraction == pytest.approx(
        (alone & ~near_mask).sum() / alone.sum(), abs=0.01)


def test_person_beside_long_booth_is_not_hidden() -> None:
    """Centre-distance sorting would draw a long booth over a person standing beside its end."""
    booth = Obstacle("booth", ROBOT.x + 6.0, ROBOT.y + 4.5, 8.0, 1.0, 2.3, (150, 60, 40))
    standing = person(1, ROBOT.x + 9.0, ROBOT.y + 2.0)  # in front of the booth's far part
    frame = render((standing,), (booth,))
    (seen,) = frame.people
    assert seen.visible_fraction == pytest.approx(1.0)


def test_ground_truth_boxes_match_rendered_pixels() -> None:
    rng = np.random.default_rng(5)
    crowd = tuple(
        person(k, float(ROBOT.x + rng.uniform(2.5, 10)), float(ROBOT.y + rng.uniform(-3, 3)),
               heading=float(rng.uniform(-math.pi, math.pi)), speed=1.0)
        for k in range(6))
    renderer = Renderer(SPEC, hall_venue(), (), 3)
    with_people = renderer.render(snapshot(crowd), 0)
    empty = renderer.render(snapshot(()), 0)
    changed = np.any(with_people.image != empty.image, axis=2)
    assert with_people.people, "the crowd is in front of the camera"
    index_of = {p.id: k + 1 for k, p in enumerate(crowd)}
    for seen in with_people.people:
        mask = with_people.person_mask == index_of[seen.id]
        rows, cols = np.flatnonzero(mask.any(axis=1)), np.flatnonzero(mask.any(axis=0))
        assert seen.visible_box == (cols[0], rows[0], cols[-1] + 1, rows[-1] + 1)
        assert changed[mask].mean() > 0.97  # the mask is where the person was painted
    painted = with_people.person_mask > 0
    # Outside people (and their floor shadows, just under the feet) nothing changed.
    shadow_margin = np.zeros_like(painted)
    for seen in with_people.people:
        x1, y1, x2, y2 = seen.box
        pad = int(0.22 * (y2 - y1)) + 2  # the shadow ellipse is 0.32 m wide each side of 1.75 m
        shadow_margin[max(0, y2 - pad):y2 + pad // 3, max(0, x1 - pad):x2 + pad] = True
    # The lens blur spreads every edge by its kernel's radius (3 sigma).
    radius = math.ceil(3 * SPEC.lens_blur_px)
    kernel = np.ones((2 * radius + 1, 2 * radius + 1), np.uint8)
    near = cv2.dilate((painted | shadow_margin).astype(np.uint8), kernel).astype(bool)
    assert not np.any(changed & ~near)


def test_other_robots_occlude_like_obstacles() -> None:
    other = RobotState(1, ROBOT.x + 2.0, ROBOT.y, math.pi, 0.0, 0.0)
    standing = person(1, ROBOT.x + 5.0, ROBOT.y)
    renderer = Renderer(SPEC, hall_venue(), (), 3)
    scene = dataclasses.replace(snapshot((standing,)), robots=(ROBOT, other))
    (seen,) = renderer.render(scene, 0).people
    assert seen.visible_fraction < 0.95
