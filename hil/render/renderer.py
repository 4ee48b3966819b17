"""The synthetic robot camera: a ``WorldSnapshot`` seen from one robot, with ground truth.

Per frame: the venue (floor, ceiling, walls) is warped from baked textures; people, obstacles and
the other robots are ordered for the painter's algorithm (:mod:`hil.render.ordering`) and drawn
far to near, people as figures painted at their image scale (:mod:`hil.render.figure`), solids
as shaded polygons (:mod:`hil.render.solids`). A person-id mask is painted alongside for the
ground truth; then the camera effects run (:mod:`hil.render.effects`). JPEG encoding is left to
:meth:`RenderedFrame.jpeg` so callers that only need pixels do not pay for it.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np

from hil.render.background import VenueBackground, VenueLighting, rgb_to_bgr
from hil.render.camera import CameraPose, PinholeCamera
from hil.render.camera_spec import CameraSpec
from hil.render.effects import CameraEffects
from hil.render.figure import FigurePainter, Sprite
from hil.render.groundtruth import GroundTruthPerson, Placement, collect
from hil.render.ordering import Footprint, in_front, paint_order
from hil.render.solids import SolidPainter
from hil.world.state import Obstacle, PersonState, RobotState, Venue, WorldSnapshot
from tdsp_core.errors import InputError

PERSON_RADIUS_M = 0.28  # footprint used for ordering [m]
MIN_DEPTH_M = 0.35  # people nearer than this to the lens are not drawn [m]
PERSON_LIGHT = 0.82  # figure colours are albedos: the venue's brightest light must not clip skin
ROBOT_BODY_BGR = np.array([225.0, 228.0, 230.0])
ROBOT_TORSO_BGR = np.array([60.0, 62.0, 66.0])


@dataclass(slots=True)
class RenderedFrame:
    """One camera frame: the image after camera effects (before JPEG) and its ground truth."""

    image: np.ndarray  # (H, W, 3) uint8 BGR
    people: list[GroundTruthPerson]
    robot_id: int
    t: float  # simulated time [s]
    pose: tuple[float, float, float]  # robot x [m], y [m], theta [rad]
    jpeg_quality: int = 85
    #: (H, W) uint8 (uint16 for >= 255 people): k > 0 where ``snapshot.people[k - 1]`` is seen.
    person_mask: np.ndarray | None = None

    def jpeg(self) -> bytes:
        """The frame as served by the camera: JPEG at the spec's quality."""
        ok, buffer = cv2.imencode(".jpg", self.image, [cv2.IMWRITE_JPEG_QUALITY, self.jpeg_quality])
        if not ok:
            raise InputError("could not JPEG-encode the rendered frame")
        return buffer.tobytes()

    def ground_truth(self, frame_index: int) -> dict[str, object]:
        """The frame's ``gt.jsonl`` record."""
        return {
            "frame": frame_index,
            "t": round(self.t, 4),
            "robot": self.robot_id,
            "pose": [round(value, 4) for value in self.pose],
            "people": [person.to_dict() for person in self.people],
        }


class Renderer:
    """Renders snapshots from any robot's camera; deterministic in ``seed``."""

    def __init__(self, spec: CameraSpec, venue: Venue, obstacles: Sequence[Obstacle], seed: int
                 ) -> None:
        self.spec = spec
        self.venue = venue
        self.obstacles = tuple(obstacles)
        self.seed = seed
        self.camera = PinholeCamera(spec)
        self.lighting = VenueLighting(venue)
        rng = np.random.default_rng([seed, 0x5CE4E])
        self.background = VenueBackground(spec, venue, self.obstacles, self.lighting, rng)
        self.painter = FigurePainter(np.random.default_rng([seed, 0xF16]))
        self.solids = SolidPainter(self.camera)
        self.effects = CameraEffects(spec, seed)
        self._mask_dtype = np.uint8

    def render(self, snapshot: WorldSnapshot, robot_id: int) -> RenderedFrame:
        """The frame robot ``robot_id`` sees in ``snapshot``."""
        robot = next((r for r in snapshot.robots if r.id == robot_id), None)
        if robot is None:
            known = ", ".join(str(r.id) for r in snapshot.robots)
            raise InputError(f"render: no robot {robot_id} in the snapshot (robots: {known})")
        spec = self.spec
        pose = self.camera.pose_of(robot.x, robot.y, robot.theta)
        image = np.empty((spec.height, spec.width, 3), dtype=np.uint8)
        self.background.draw(pose, image)
        dtype = np.uint8 if len(snapshot.people) < 255 else np.uint16
        id_mask = np.zeros((spec.height, spec.width), dtype=dtype)
        placements = self._draw_scene(snapshot, robot, pose, image, id_mask)
        people = collect(id_mask, placements)
        self.effects.apply(image, robot_id, snapshot.step, robot.w)
        return RenderedFrame(image, people, robot_id, snapshot.t, (robot.x, robot.y, robot.theta),
                             spec.jpeg_quality, id_mask)

    # -- scene ----------------------------------------------------------------------------------
    def _draw_scene(self, snapshot: WorldSnapshot, robot: RobotState, pose: CameraPose,
                    image: np.ndarray, id_mask: np.ndarray) -> list[Placement]:
        forward = (math.cos(pose.theta), math.sin(pose.theta))
        left = (-forward[1], forward[0])
        footprints: list[Footprint] = []
        exact: list[bool] = []
        drawers: list[tuple[str, object]] = []

        def relative(x: float, y: float) -> tuple[float, float]:
            dx, dy = x - pose.x, y - pose.y
            return dx * forward[0] + dy * forward[1], dx * left[0] + dy * left[1]

        half_fov = math.atan2(spec_half_width(self.camera), self.camera.focal_px) + 0.1
        for index, person in enumerate(snapshot.people):
            depth, lateral = relative(person.x, person.y)
            if depth < MIN_DEPTH_M or math.hypot(depth, lateral) > self.spec.max_range_m:
                continue
            if abs(math.atan2(lateral, depth)) > half_fov + math.atan2(0.5, depth):
                continue
            footprints.append(_circle(depth, lateral, PERSON_RADIUS_M, 8))
            exact.append(False)
            drawers.append(("person", (index, person)))
        for other in snapshot.robots:
            if other.id == robot.id:
                continue
            depth, lateral = relative(other.x, other.y)
            if depth < other.radius + 0.1 or abs(math.atan2(lateral, depth)) > half_fov + 0.5:
                continue
            footprints.append(_circle(depth, lateral, other.radius, 8))
            exact.append(False)
            drawers.append(("robot", other))
        for obstacle in self.obstacles:
            footprint = _obstacle_footprint(obstacle, relative)
            if footprint is None:
                continue
            footprints.append(footprint)
            exact.append(True)
            drawers.append(("obstacle", obstacle))
        hidden = _hidden_behind_tall(footprints, drawers)
        placements: list[Placement] = []
        for item in paint_order(footprints, exact):
            if item in hidden:
                continue
            kind, payload = drawers[item]
            if kind == "person":
                index, person = payload  # type: ignore[misc]
                placement = self._draw_person(index, person, pose, image, id_mask)
                if placement is not None:
                    placements.append(placement)
            elif kind == "robot":
                self._draw_robot(payload, pose, image, id_mask)  # type: ignore[arg-type]
            else:
                self._draw_obstacle(payload, pose, image, id_mask)  # type: ignore[arg-type]
        return placements

    def _draw_person(self, index: int, person: PersonState, pose: CameraPose, image: np.ndarray,
                     id_mask: np.ndarray) -> Placement | None:
        camera = self.camera
        axis = np.array([[person.x, person.y, 0.0], [person.x, person.y, pose.z]])
        pixels, depths = camera.project(pose, axis)
        depth = float(depths[1])
        if depth < MIN_DEPTH_M:
            return None
        scale = camera.focal_px / depth
        to_camera = (pose.x - person.x, pose.y - person.y)
        distance = math.hypot(*to_camera)
        heading = person.heading
        forward = (math.cos(heading), math.sin(heading))
        right = (forward[1], -forward[0])
        toward = ((to_camera[0] * right[0] + to_camera[1] * right[1]) / distance,
                  (to_camera[0] * forward[0] + to_camera[1] * forward[1]) / distance)
        light = PERSON_LIGHT * self.lighting.at(person.x, person.y)
        u_foot, v_foot = float(pixels[0, 0]), float(pixels[0, 1])
        width, rows, foot_x, foot_y = self.painter.canvas_size(person.appearance, scale)
        x0, y0 = int(round(u_foot - foot_x)), int(round(v_foot - foot_y))
        window = (max(0, -x0), max(0, -y0), min(width, self.spec.width - x0),
                  min(rows, self.spec.height - y0))
        if window[2] <= window[0] or window[3] <= window[1]:
            return None
        paint = (person.appearance, toward, person.gait_phase, person.speed)
        sprite = self.painter.paint(*paint, scale, light, window)
        full = None
        if window != (0, 0, width, rows):
            # Cut by the image border: measure the whole silhouette on a small painting.
            small_scale = min(scale, 120.0)
            whole = self.painter.paint(*paint, small_scale, light)
            full = _silhouette_extent(whole, small_scale / scale, u_foot, v_foot)
        _floor_shadow(image, u_foot, v_foot, scale)
        return _composite(sprite, index, person.id, x0 + window[0], y0 + window[1], distance,
                          image, id_mask, full)

    def _draw_obstacle(self, obstacle: Obstacle, pose: CameraPose, image: np.ndarray,
                       id_mask: np.ndarray) -> None:
        light = self.lighting.at(obstacle.x, obstacle.y)
        bgr = rgb_to_bgr(obstacle.rgb)
        if obstacle.is_cylinder:
            self.solids.cylinder(image, id_mask, pose, (obstacle.x, obstacle.y),
                                 obstacle.size_x / 2, 0.0, obstacle.height, bgr, light, strips=10)
            return
        band = np.minimum(bgr * 0.55 + 90.0, 255.0) if obstacle.kind == "booth" else None
        self.solids.box(image, id_mask, pose, (obstacle.x, obstacle.y),
                        (obstacle.size_x / 2, obstacle.size_y / 2), obstacle.height, bgr, light,
                        band)

    def _draw_robot(self, other: RobotState, pose: CameraPose, image: np.ndarray,
                    id_mask: np.ndarray) -> None:
        light = self.lighting.at(other.x, other.y)
        centre = (other.x, other.y)
        self.solids.cylinder(image, id_mask, pose, centre, other.radius, 0.0, 0.38,
                             ROBOT_BODY_BGR, light, strips=6)
        self.solids.cylinder(image, id_mask, pose, centre, other.radius * 0.45, 0.38, 0.95,
                             ROBOT_TORSO_BGR, light, strips=4)
        self.solids.cylinder(image, id_mask, pose, centre, other.radius * 0.6, 0.95, 1.12,
                             ROBOT_TORSO_BGR * 0.8, light, strips=4)


TALL_M = 2.0  # obstacles at least this tall hide whole people behind them (camera at ~1 m)


def _hidden_behind_tall(footprints: list[Footprint], drawers: list[tuple[str, object]]
                        ) -> set[int]:
    """People whose every ray meets a tall obstacle first: not drawn at all (a cheap cull)."""
    tall = [i for i, (kind, payload) in enumerate(drawers)
            if kind == "obstacle" and payload.height >= TALL_M]  # type: ignore[attr-defined]
    hidden: set[int] = set()
    if not tall:
        return hidden
    for i, (kind, _) in enumerate(drawers):
        if kind != "person":
            continue
        person = footprints[i]
        for j in tall:
            wall = footprints[j]
            if wall.low <= person.low and person.high <= wall.high and \
                    in_front(wall, person):
                hidden.add(i)
                break
    return hidden


def spec_half_width(camera: PinholeCamera) -> float:
    return camera.width / 2.0


@functools.cache
def _unit_circle(sides: int) -> tuple[np.ndarray, np.ndarray]:
    """Cosines and sines of ``sides`` angles round the circle (read-only: shared)."""
    angles = np.linspace(0, 2 * math.pi, sides, endpoint=False)
    cos, sin = np.cos(angles), np.sin(angles)
    cos.flags.writeable = sin.flags.writeable = False
    return cos, sin


def _circle(depth: float, lateral: float, radius: float, sides: int) -> Footprint:
    cos, sin = _unit_circle(sides)
    polygon = np.empty((sides, 2))
    polygon[:, 0], polygon[:, 1] = depth + radius * cos, lateral + radius * sin
    return Footprint(polygon)


def _obstacle_footprint(obstacle: Obstacle, relative) -> Footprint | None:  # type: ignore[no-untyped-def]
    """Camera-relative footprint of an obstacle, clipped to the half-plane in front of the lens."""
    if obstacle.is_cylinder:
        r = obstacle.size_x / 2
        angles = np.linspace(0, 2 * math.pi, 16, endpoint=False)
        points = [(obstacle.x + r * math.cos(a), obstacle.y + r * math.sin(a)) for a in angles]
    else:
        hx, hy = obstacle.size_x / 2, obstacle.size_y / 2
        points = [(obstacle.x - hx, obstacle.y - hy), (obstacle.x + hx, obstacle.y - hy),
                  (obstacle.x + hx, obstacle.y + hy), (obstacle.x - hx, obstacle.y + hy)]
    polygon = np.array([relative(x, y) for x, y in points])
    polygon = _clip_depth(polygon, 0.02)
    return None if polygon is None else Footprint(polygon)


def _clip_depth(polygon: np.ndarray, near: float) -> np.ndarray | None:
    inside = polygon[:, 0] >= near
    if inside.all():
        return polygon
    if not inside.any():
        return None
    out = []
    for i in range(len(polygon)):
        a, b = polygon[i], polygon[(i + 1) % len(polygon)]
        if a[0] >= near:
            out.append(a)
        if (a[0] >= near) != (b[0] >= near):
            t = (near - a[0]) / (b[0] - a[0])
            out.append(a + t * (b - a))
    return np.array(out) if len(out) >= 3 else None


def _floor_shadow(image: np.ndarray, u: float, v: float, scale: float) -> None:
    """Darken an ellipse of floor under a person's feet (soft contact shadow)."""
    half_w, half_h = 0.32 * scale, 0.07 * scale
    x0, x1 = int(u - half_w) - 1, int(u + half_w) + 2
    y0, y1 = int(v - half_h) - 1, int(v + half_h) + 2
    height, width = image.shape[:2]
    cx0, cy0, cx1, cy1 = max(0, x0), max(0, y0), min(width, x1), min(height, y1)
    if cx1 - cx0 < 2 or cy1 - cy0 < 2:
        return
    region = image[cy0:cy1, cx0:cx1]
    shade = np.full(region.shape[:2], 255, dtype=np.uint8)
    cv2.ellipse(shade, (int(u) - cx0, int(v) - cy0), (max(1, int(half_w)), max(1, int(half_h))),
                0, 0, 360, 150, -1, cv2.LINE_AA)
    cv2.blur(shade, (3, 3), dst=shade)
    region[:] = cv2.multiply(region, cv2.merge([shade, shade, shade]), scale=1 / 255.0)


def _silhouette_extent(sprite: Sprite, ratio: float, u_foot: float, v_foot: float
                       ) -> tuple[tuple[int, int, int, int], int]:
    """Image box and pixel count of a whole silhouette painted at ``ratio`` of the image scale."""
    solid = sprite.bgra[:, :, 3] > 127
    cols = np.flatnonzero(solid.any(axis=0))
    rows = np.flatnonzero(solid.any(axis=1))
    if cols.size == 0:
        return (0, 0, 0, 0), 1
    def to_u(c: float) -> int:
        return int(round(u_foot + (c - sprite.foot_x) / ratio))
    def to_v(r: float) -> int:
        return int(round(v_foot + (r - sprite.foot_y) / ratio))
    box = (to_u(cols[0]), to_v(rows[0]), to_u(cols[-1] + 1), to_v(rows[-1] + 1))
    return box, max(1, int(round(np.count_nonzero(solid) / ratio**2)))


def _composite(sprite: Sprite, index: int, person_id: int, x0: int, y0: int, distance: float,
               image: np.ndarray, id_mask: np.ndarray,
               full: tuple[tuple[int, int, int, int], int] | None) -> Placement | None:
    """Paste a sprite's opaque pixels with its top-left at image ``(x0, y0)`` (inside the image).

    Args:
        full: box and pixel count of the whole silhouette when the sprite is cut by the image
            border; None when the sprite is the whole silhouette.
    """
    _, solid = cv2.threshold(sprite.bgra[:, :, 3], 127, 1, cv2.THRESH_BINARY)
    rows, cols = solid.shape
    bx, by, bw, bh = cv2.boundingRect(solid)
    if bw == 0:
        return None
    colours = cv2.cvtColor(sprite.bgra, cv2.COLOR_BGRA2BGR)
    cv2.copyTo(colours, solid, image[y0 : y0 + rows, x0 : x0 + cols])
    np.copyto(id_mask[y0 : y0 + rows, x0 : x0 + cols], index + 1, where=solid.view(np.bool_))
    box = (x0 + bx, y0 + by, x0 + bx + bw, y0 + by + bh)
    pixels = cv2.countNonZero(solid)
    height, width = id_mask.shape
    touches = box[0] <= 0 or box[1] <= 0 or box[2] >= width or box[3] >= height
    if full is not None and touches:  # cut by the border: the estimate covers the rest
        (ex1, ey1, ex2, ey2), estimate = full
        box = (min(box[0], ex1), min(box[1], ey1), max(box[2], ex2), max(box[3], ey2))
        pixels = max(pixels, estimate)
    return Placement(index, person_id, box, pixels, distance, (x0, y0, x0 + cols, y0 + rows))
