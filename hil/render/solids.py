"""Obstacles and robots: shaded boxes (booths, tables) and cylinders (pillars, robot bodies).

Faces are projected and filled with ``cv2`` polygons (faces reaching behind the lens are clipped
against the near plane first); each face's brightness comes from its orientation and the venue
light at the solid. The same polygons are cleared in the person-id mask, so a solid in front of a
person hides that person in the ground truth exactly where it hides them in the picture.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from hil.render.camera import NEAR_M, CameraPose, PinholeCamera

SHIFT = 3
ONE = 1 << SHIFT
_KEY = (0.59, 0.81)  # unit direction the key light comes from (north-north-east)


def face_gain(nx: float, ny: float) -> float:
    """Relative brightness of a vertical face with outward unit normal ``(nx, ny)``."""
    return 0.68 + 0.3 * (nx * _KEY[0] + ny * _KEY[1])


def _colour(bgr: np.ndarray, gain: float) -> tuple[float, float, float]:
    return (min(255.0, float(bgr[0]) * gain), min(255.0, float(bgr[1]) * gain),
            min(255.0, float(bgr[2]) * gain))


class SolidPainter:
    """Draws prisms seen from a camera into a BGR image and a uint8/uint16 id mask."""

    def __init__(self, camera: PinholeCamera) -> None:
        self.camera = camera

    def _faces(self, pose: CameraPose, faces: np.ndarray) -> list[np.ndarray | None]:
        """Project F quads (F, 4, 3) at once; per face (4|n, 2) int32 fixed-point pixels or None."""
        cam = self.camera.to_camera(pose, faces.reshape(-1, 3)).reshape(faces.shape)
        front = (cam[:, :, 0] >= NEAR_M).all(axis=1)
        # Faces wholly in front projected in one call (element-wise: the same numbers).
        with np.errstate(divide="ignore", invalid="ignore"):  # behind-the-lens points unused
            pixels = self.camera.camera_to_pixels(cam.reshape(-1, 3)).reshape(*faces.shape[:2], 2)
        fixed = np.clip(pixels * ONE, -1e6, 1e6).astype(np.int32)
        out: list[np.ndarray | None] = []
        for index in range(len(faces)):
            if front[index]:
                out.append(fixed[index])
                continue
            quad = _clip_near(cam[index])
            if quad is None:
                out.append(None)
                continue
            out.append(np.clip(self.camera.camera_to_pixels(quad) * ONE, -1e6, 1e6)
                       .astype(np.int32))
        return out

    def _fill(self, image: np.ndarray, mask: np.ndarray, polygon: np.ndarray,
              colour: tuple[float, float, float], edge: bool = True) -> None:
        cv2.fillConvexPoly(image, polygon, colour, cv2.LINE_AA, SHIFT)
        cv2.fillConvexPoly(mask, polygon, 0, cv2.LINE_8, SHIFT)
        if edge:
            dark = (colour[0] * 0.6, colour[1] * 0.6, colour[2] * 0.6)
            cv2.polylines(image, [polygon], True, dark, 1, cv2.LINE_AA, SHIFT)

    def box(self, image: np.ndarray, mask: np.ndarray, pose: CameraPose,
            centre: tuple[float, float], half: tuple[float, float], height: float,
            bgr: np.ndarray, light: float, band_bgr: np.ndarray | None = None) -> None:
        """An axis-aligned box on the floor; ``band_bgr`` paints a header band round the top."""
        x, y = centre
        hx, hy = half
        corners = ((x - hx, y - hy), (x + hx, y - hy), (x + hx, y + hy), (x - hx, y + hy))
        normals = ((0.0, -1.0), (1.0, 0.0), (0.0, 1.0), (-1.0, 0.0))
        quads, colours, edges = [], [], []
        band = band_bgr is not None and height > 1.2
        for k in range(4):
            (ax, ay), (bx, by) = corners[k], corners[(k + 1) % 4]
            nx, ny = normals[k]
            if (pose.x - (ax + bx) / 2) * nx + (pose.y - (ay + by) / 2) * ny <= 0:
                continue  # faces away from the camera
            gain = face_gain(nx, ny) * light
            quads.append(((ax, ay, 0.0), (bx, by, 0.0), (bx, by, height), (ax, ay, height)))
            colours.append(_colour(bgr, gain))
            edges.append(True)
            if band:
                low = height - 0.35
                quads.append(((ax, ay, low), (bx, by, low), (bx, by, height), (ax, ay, height)))
                colours.append(_colour(band_bgr, gain))  # type: ignore[arg-type]
                edges.append(True)
        if pose.z > height:
            quads.append(tuple((cx, cy, height) for cx, cy in corners))
            colours.append(_colour(bgr, 1.05 * light))
            edges.append(True)
        if not quads:
            return
        for polygon, colour, edge in zip(self._faces(pose, np.array(quads)), colours, edges,
                                         strict=True):
            if polygon is not None:
                self._fill(image, mask, polygon, colour, edge)

    def cylinder(self, image: np.ndarray, mask: np.ndarray, pose: CameraPose,
                 centre: tuple[float, float], radius: float, z0: float, z1: float,
                 bgr: np.ndarray, light: float, strips: int = 8) -> None:
        """A vertical cylinder from ``z0`` to ``z1`` [m], as shaded strips of its visible side."""
        x, y = centre
        dx, dy = pose.x - x, pose.y - y
        distance = math.hypot(dx, dy)
        if distance <= radius + NEAR_M:
            return
        facing = math.atan2(dy, dx)
        spread = math.acos(min(1.0, radius / distance))
        angles = np.linspace(facing - spread, facing + spread, strips + 1)
        ring_x, ring_y = x + radius * np.cos(angles), y + radius * np.sin(angles)
        quads = np.empty((strips, 4, 3))
        quads[:, 0] = np.stack([ring_x[:-1], ring_y[:-1], np.full(strips, z0)], axis=1)
        quads[:, 1] = np.stack([ring_x[1:], ring_y[1:], np.full(strips, z0)], axis=1)
        quads[:, 2] = np.stack([ring_x[1:], ring_y[1:], np.full(strips, z1)], axis=1)
        quads[:, 3] = np.stack([ring_x[:-1], ring_y[:-1], np.full(strips, z1)], axis=1)
        middles = (angles[:-1] + angles[1:]) / 2
        for k, polygon in enumerate(self._faces(pose, quads)):
            if polygon is not None:
                gain = face_gain(math.cos(middles[k]), math.sin(middles[k])) * light
                self._fill(image, mask, polygon, _colour(bgr, gain), edge=False)
        if pose.z > z1:
            rim = np.linspace(0, 2 * math.pi, 13)[:-1]
            cap = np.stack([x + radius * np.cos(rim), y + radius * np.sin(rim), np.full(12, z1)],
                           axis=1)
            polygon = self._faces(pose, cap[None])[0]
            if polygon is not None:
                self._fill(image, mask, polygon, _colour(bgr, 1.05 * light), edge=False)


def _clip_near(cam: np.ndarray) -> np.ndarray | None:
    """Sutherland-Hodgman clip of a camera-frame polygon (N, 3) to ``depth >= NEAR_M``."""
    inside = cam[:, 0] >= NEAR_M
    if not inside.any():
        return None
    out = []
    count = len(cam)
    for i in range(count):
        a, b = cam[i], cam[(i + 1) % count]
        a_in, b_in = a[0] >= NEAR_M, b[0] >= NEAR_M
        if a_in:
            out.append(a)
        if a_in != b_in:
            t = (NEAR_M - a[0]) / (b[0] - a[0])
            out.append(a + t * (b - a))
    return np.array(out) if len(out) >= 3 else None
