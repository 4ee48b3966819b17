"""The venue behind everything: floor, walls and ceiling, and the light that falls on them.

Each surface is a texture baked once (colour, carpet tiles, posters, doors, ceiling panels,
lighting and obstacle shadows); a frame draws each visible surface with one
``cv2.warpPerspective`` through the plane's homography, so the per-frame cost does not depend on how
detailed the textures are. The camera is always inside the convex venue box, so along every ray
exactly one surface is hit in front of the camera; restricting each wall to the image columns
whose rays exit through it, and floor/ceiling to the rows below/above the horizon, removes the
mirror images a homography produces behind the camera.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import cv2
import numpy as np

from hil.render.camera import CameraPose, PinholeCamera
from hil.render.camera_spec import CameraSpec
from hil.world.state import Obstacle, Venue

FLOOR_RES_M = 0.04  # floor texel [m]
WALL_RES_M = 0.04  # wall texel [m]
CEILING_RES_M = 0.08  # ceiling texel [m]
PAD_TEXELS = 4  # floor/ceiling textures extend this far past the walls
LIGHT_SIGMA_M = 5.0  # spread of one ceiling light's pool on the floor [m]


class VenueLighting:
    """Relative illuminance over the floor plan: ambient plus a Gaussian pool under each light."""

    def __init__(self, venue: Venue, grid_m: float = 0.25) -> None:
        self.venue = venue
        self.grid_m = grid_m
        xs = np.arange(0.0, venue.width + grid_m, grid_m)
        ys = np.arange(0.0, venue.depth + grid_m, grid_m)
        gx, gy = np.meshgrid(xs, ys)
        #: (rows=y, cols=x) grid of relative illuminance, mean ~1.
        self.grid = self.evaluate(gx, gy)

    def evaluate(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Illuminance at world points (any shape) [relative, ~0.6-1.3]."""
        x = np.asarray(x, dtype=np.float64)
        y = np.asarray(y, dtype=np.float64)
        if not self.venue.lights:
            # No lights declared: a gentle deterministic gradient, brighter towards the centre.
            cx, cy = self.venue.width / 2, self.venue.depth / 2
            r2 = ((x - cx) / cx) ** 2 + ((y - cy) / cy) ** 2
            return 1.08 - 0.18 * np.clip(r2, 0.0, 2.0) / 2.0
        total = np.zeros(np.broadcast(x, y).shape)
        for light in self.venue.lights:
            d2 = (x - light.x) ** 2 + (y - light.y) ** 2
            total += light.intensity * np.exp(-d2 / (2 * LIGHT_SIGMA_M**2))
        peak = max(light.intensity for light in self.venue.lights)
        return 0.62 + 0.55 * np.clip(total / (1.6 * peak), 0.0, 1.2)

    def at(self, x: float, y: float) -> float:
        """Illuminance at one floor point (grid lookup, clamped to the venue)."""
        col = min(max(int(round(x / self.grid_m)), 0), self.grid.shape[1] - 1)
        row = min(max(int(round(y / self.grid_m)), 0), self.grid.shape[0] - 1)
        return float(self.grid[row, col])


def rgb_to_bgr(rgb: tuple[int, int, int]) -> np.ndarray:
    return np.array(rgb[::-1], dtype=np.float32)


def _floor_texture(
    venue: Venue, obstacles: Sequence[Obstacle], lighting: VenueLighting, rng: np.random.Generator
) -> np.ndarray:
    """Carpet tiles, fibre noise, light pools and soft obstacle shadows; (rows=y, cols=x, 3)."""
    res = FLOOR_RES_M
    cols = int(math.ceil(venue.width / res)) + 2 * PAD_TEXELS
    rows = int(math.ceil(venue.depth / res)) + 2 * PAD_TEXELS
    x = (np.arange(cols) - PAD_TEXELS + 0.5) * res
    y = (np.arange(rows) - PAD_TEXELS + 0.5) * res
    tile = 0.5
    tiles_x, tiles_y = int(venue.width / tile) + 2, int(venue.depth / tile) + 2
    tile_gain = 1.0 + 0.035 * rng.standard_normal((tiles_y, tiles_x))
    ti = np.clip(((y + tile) / tile).astype(int), 0, tiles_y - 1)
    tj = np.clip(((x + tile) / tile).astype(int), 0, tiles_x - 1)
    gain = tile_gain[ti][:, tj]
    seam_x = (np.mod(x, tile) < res).astype(np.float64)
    seam_y = (np.mod(y, tile) < res).astype(np.float64)
    gain *= 1.0 - 0.12 * np.maximum(seam_y[:, None], seam_x[None, :])
    gain *= 1.0 + 0.05 * rng.standard_normal((rows, cols))
    gx, gy = np.meshgrid(x, y)
    gain *= lighting.evaluate(gx, gy)
    for obstacle in obstacles:
        gain *= _shadow(obstacle, gx, gy)
    texture = gain[:, :, None] * rgb_to_bgr(venue.floor_rgb)[None, None, :]
    return np.ascontiguousarray(np.clip(texture, 0, 255), dtype=np.uint8)


def _shadow(obstacle: Obstacle, gx: np.ndarray, gy: np.ndarray) -> np.ndarray:
    """Multiplicative contact shadow around an obstacle's footprint (1 far away)."""
    if obstacle.is_cylinder:
        outside = np.hypot(gx - obstacle.x, gy - obstacle.y) - obstacle.size_x / 2
    else:
        dx = np.abs(gx - obstacle.x) - obstacle.size_x / 2
        dy = np.abs(gy - obstacle.y) - obstacle.size_y / 2
        outside = np.hypot(np.maximum(dx, 0), np.maximum(dy, 0)) + np.minimum(np.maximum(dx, dy), 0)
    outside = np.maximum(outside, 0.0)
    return 1.0 - 0.45 * np.exp(-(outside**2) / (2 * 0.18**2))


def _ceiling_texture(venue: Venue, lighting: VenueLighting) -> np.ndarray:
    """Plain ceiling with a bright panel over each light; (rows=y, cols=x, 3).

    No tile grid: a fine grid aliases into moire near the horizon, and that pattern makes the
    YOLOv8s person model report a whole-image "person" in empty frames.
    """
    res = CEILING_RES_M
    cols = int(math.ceil(venue.width / res)) + 2 * PAD_TEXELS
    rows = int(math.ceil(venue.depth / res)) + 2 * PAD_TEXELS
    x = (np.arange(cols) - PAD_TEXELS + 0.5) * res
    y = (np.arange(rows) - PAD_TEXELS + 0.5) * res
    gx, gy = np.meshgrid(x, y)
    gain = 0.7 * lighting.evaluate(gx, gy)
    texture = gain[:, :, None] * np.array([215.0, 218.0, 220.0])[None, None, :]
    for light in venue.lights:
        inside = (np.abs(gx - light.x) < 0.6) & (np.abs(gy - light.y) < 0.3)
        texture[inside] = np.array([250.0, 252.0, 255.0]) * min(1.0, 0.8 + 0.2 * light.intensity)
    return np.ascontiguousarray(np.clip(texture, 0, 255), dtype=np.uint8)


def _wall_texture(
    venue: Venue, length: float, points: tuple[np.ndarray, np.ndarray],
    lighting: VenueLighting, rng: np.random.Generator,
) -> np.ndarray:
    """One wall: paint, skirting board, doors and posters; (rows = height from top, cols = s, 3).

    Args:
        length: wall length [m].
        points: world ``(x, y)`` of each texture column at the wall foot, each shape (cols,).
    """
    res = WALL_RES_M
    cols = int(math.ceil(length / res))
    rows = int(math.ceil(venue.wall_height / res))
    z = venue.wall_height - (np.arange(rows) + 0.5) * res
    light = lighting.evaluate(*points)[None, :] * (0.9 + 0.1 * np.clip(z / 2.0, 0, 1))[:, None]
    paint = rgb_to_bgr(venue.wall_rgb)
    texture = np.broadcast_to(paint, (rows, cols, 3)).astype(np.float32).copy()
    texture *= (1.0 + 0.025 * rng.standard_normal((rows, cols)))[:, :, None]
    texture *= 0.85
    texture[z < 0.12] = (70.0, 72.0, 75.0)
    s = (np.arange(cols) + 0.5) * res
    for _ in range(int(rng.integers(1, 3))):  # doors
        s0 = float(rng.uniform(1.0, max(1.5, length - 2.0)))
        door = (s >= s0) & (s < s0 + 1.0)
        frame = (s >= s0 - 0.06) & (s < s0 + 1.06)
        texture[np.ix_(z < 2.16, frame)] = (60.0, 62.0, 66.0)
        texture[np.ix_(z < 2.1, door)] = (45.0, 70.0, 100.0)
    for _ in range(int(rng.integers(2, 5))):  # posters and banners
        w, h = float(rng.uniform(0.8, 2.2)), float(rng.uniform(0.6, 1.2))
        s0, z0 = float(rng.uniform(0.5, max(1.0, length - w - 0.5))), float(rng.uniform(1.3, 2.0))
        colour = rng.integers(40, 230, size=3).astype(np.float32)
        cols_in = (s >= s0) & (s < s0 + w)
        rows_in = (z >= z0) & (z < z0 + h)
        texture[np.ix_(rows_in, cols_in)] = colour
        ink = 255.0 - colour
        for line in range(int(h / 0.15) - 1):  # lines of "text"
            zl = z0 + h - 0.15 * (line + 1)
            text_rows = (z >= zl) & (z < zl + 0.05)
            text_cols = cols_in & (s < s0 + w * float(rng.uniform(0.5, 0.95))) & (s > s0 + 0.08)
            texture[np.ix_(text_rows, text_cols)] = 0.6 * ink + 0.4 * colour
    texture *= light[:, :, None]
    return np.clip(texture, 0, 255).astype(np.uint8)


class VenueBackground:
    """Baked venue textures and the per-frame drawing of floor, ceiling and walls.

    The surfaces are drawn at ``1 / downscale`` of the image size and enlarged: the warps are the
    renderer's most expensive step, and the venue surfaces carry no fine detail a detector needs.
    """

    def __init__(
        self, spec: CameraSpec, venue: Venue, obstacles: Sequence[Obstacle],
        lighting: VenueLighting, rng: np.random.Generator, downscale: int = 2,
    ) -> None:
        small = spec.model_copy(
            update={"width": spec.width // downscale, "height": spec.height // downscale}
        )
        self.camera = PinholeCamera(small)
        self.size = (spec.width, spec.height)
        self.venue = venue
        self.floor = _floor_texture(venue, obstacles, lighting, rng)
        self.ceiling = _ceiling_texture(venue, lighting)
        fill = np.array(venue.wall_rgb[::-1], dtype=np.float64) * 0.8
        self.small = np.empty((small.height, small.width, 3), dtype=np.uint8)
        self.fill = np.empty_like(self.small)
        self.fill[:] = fill.astype(np.uint8)
        w, d = venue.width, venue.depth
        xs = (np.arange(int(math.ceil(w / WALL_RES_M))) + 0.5) * WALL_RES_M
        ys = (np.arange(int(math.ceil(d / WALL_RES_M))) + 0.5) * WALL_RES_M
        # (axis, coordinate, texture): axis 0 = plane x = c (s = y), axis 1 = plane y = c (s = x).
        self.walls = (
            (0, 0.0, _wall_texture(venue, d, (np.full_like(ys, 0.3), ys), lighting, rng)),
            (0, w, _wall_texture(venue, d, (np.full_like(ys, w - 0.3), ys), lighting, rng)),
            (1, 0.0, _wall_texture(venue, w, (xs, np.full_like(xs, 0.3)), lighting, rng)),
            (1, d, _wall_texture(venue, w, (xs, np.full_like(xs, d - 0.3)), lighting, rng)),
        )

    def draw(self, pose: CameraPose, out: np.ndarray) -> None:
        """Fill ``out`` (H, W, 3) uint8 BGR with the venue seen from ``pose``."""
        self.draw_small(pose, self.small)
        cv2.resize(self.small, self.size, dst=out, interpolation=cv2.INTER_LINEAR)

    def draw_small(self, pose: CameraPose, out: np.ndarray) -> None:
        """Draw the venue at the reduced resolution into ``out`` (h, w, 3)."""
        cam = self.camera
        np.copyto(out, self.fill)
        horizon = int(math.ceil(cam.horizon_v))
        split = min(max(horizon, 0), cam.height)
        flags = cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP
        pad = PAD_TEXELS
        if split < cam.height:
            to_tex = _scale(1 / FLOOR_RES_M, 1 / FLOOR_RES_M, pad - 0.5, pad - 0.5)
            homography = to_tex @ cam.horizontal_plane_homography(pose, 0.0) @ _shift(0, split)
            cv2.warpPerspective(self.floor, homography, (cam.width, cam.height - split),
                                dst=out[split:], flags=flags, borderMode=cv2.BORDER_TRANSPARENT)
        if split > 0:
            to_tex = _scale(1 / CEILING_RES_M, 1 / CEILING_RES_M, pad - 0.5, pad - 0.5)
            homography = to_tex @ cam.horizontal_plane_homography(pose, self.venue.wall_height)
            cv2.warpPerspective(self.ceiling, homography, (cam.width, split),
                                dst=out[:split], flags=flags, borderMode=cv2.BORDER_TRANSPARENT)
        for index, (u0, u1) in self._wall_columns(pose):
            self._draw_wall(pose, index, u0, u1, out)

    def _wall_columns(self, pose: CameraPose) -> list[tuple[int, tuple[int, int]]]:
        """Which wall each image column's ray exits through, as ``(wall index, (u0, u1))``."""
        cam = self.camera
        rows = {cam.horizon_v if 0 <= cam.horizon_v < cam.height else cam.cy, 0.0,
                cam.height - 1.0}
        ranges: dict[int, list[int]] = {}
        for v in sorted(rows):
            directions = cam.column_directions(pose, v)
            index = _exit_walls(pose, directions, self.venue)
            for wall in np.unique(index):
                columns = np.flatnonzero(index == wall)
                low, high = int(columns[0]) - 2, int(columns[-1]) + 3
                span = ranges.setdefault(int(wall), [low, high])
                span[0], span[1] = min(span[0], low), max(span[1], high)
        return [(wall, (max(0, lo), min(cam.width, hi)))
                for wall, (lo, hi) in sorted(ranges.items())]

    def _draw_wall(self, pose: CameraPose, index: int, u0: int, u1: int, out: np.ndarray) -> None:
        cam = self.camera
        axis, coord, texture = self.walls[index]
        v0, v1 = self._wall_rows(pose, axis, coord, u0, u1)
        if u1 <= u0 or v1 <= v0:
            return
        top_row = self.venue.wall_height / WALL_RES_M - 0.5
        to_tex = _scale(1 / WALL_RES_M, -1 / WALL_RES_M, -0.5, top_row)
        homography = to_tex @ cam.wall_homography(pose, axis, coord) @ _shift(u0, v0)
        patch = out[v0:v1, u0:u1].copy()
        cv2.warpPerspective(texture, homography, (u1 - u0, v1 - v0), dst=patch,
                            flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                            borderMode=cv2.BORDER_TRANSPARENT)
        out[v0:v1, u0:u1] = patch

    def _wall_rows(self, pose: CameraPose, axis: int, coord: float, u0: int, u1: int
                   ) -> tuple[int, int]:
        """Image rows spanned by the wall's visible part between columns u0..u1."""
        cam = self.camera
        v = cam.horizon_v if 0 <= cam.horizon_v < cam.height else cam.cy
        directions = cam.column_directions(pose, v)[[u0, max(u0, u1 - 1)]]
        gap = coord - (pose.x if axis == 0 else pose.y)
        component = directions[:, axis]
        with np.errstate(divide="ignore"):
            t = np.where(np.abs(component) > 1e-9, gap / component, np.inf)
        t = np.clip(np.where(t > 0, t, np.inf), 0.05, 200.0)
        corners = []
        for (dx, dy), distance in zip(directions, t, strict=True):
            for z in (0.0, self.venue.wall_height):
                corners.append((pose.x + dx * distance, pose.y + dy * distance, z))
        pixels, depth = cam.project(pose, np.array(corners))
        if np.any(depth <= 0):
            return 0, cam.height
        v0 = int(math.floor(pixels[:, 1].min())) - 2
        v1 = int(math.ceil(pixels[:, 1].max())) + 3
        return max(0, v0), min(cam.height, v1)


def _exit_walls(pose: CameraPose, directions: np.ndarray, venue: Venue) -> np.ndarray:
    """Index (0 west, 1 east, 2 south, 3 north) of the wall each horizontal ray exits through."""
    dx, dy = directions[:, 0], directions[:, 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        tx = np.where(dx > 0, (venue.width - pose.x) / dx, np.where(dx < 0, -pose.x / dx, np.inf))
        ty = np.where(dy > 0, (venue.depth - pose.y) / dy, np.where(dy < 0, -pose.y / dy, np.inf))
    wall_x = np.where(dx > 0, 1, 0)
    wall_y = np.where(dy > 0, 3, 2)
    return np.where(tx < ty, wall_x, wall_y)


def _scale(sx: float, sy: float, ox: float, oy: float) -> np.ndarray:
    return np.array([[sx, 0.0, ox], [0.0, sy, oy], [0.0, 0.0, 1.0]])


def _shift(du: float, dv: float) -> np.ndarray:
    return np.array([[1.0, 0.0, du], [0.0, 1.0, dv], [0.0, 0.0, 1.0]])
