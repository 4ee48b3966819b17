"""Pinhole projection for a robot's forward camera, and plane-to-image homographies.

Camera frame: the optical centre sits ``mount_height_m`` above the robot's centre; the optical axis
points along the robot heading, tilted up by ``pitch_deg``; no roll. Image ``u`` grows to the
right, ``v`` downwards; the principal point is the image centre.

Pure numpy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hil.render.camera_spec import CameraSpec

#: Points closer than this along the optical axis are behind the near plane [m].
NEAR_M = 0.05


@dataclass(frozen=True, slots=True)
class CameraPose:
    """Where a camera is and where it looks: world position [m] and heading [rad]."""

    x: float
    y: float
    z: float
    theta: float


class PinholeCamera:
    """Projects world points into a ``CameraSpec`` image from a ``CameraPose``."""

    def __init__(self, spec: CameraSpec) -> None:
        self.spec = spec
        self.width = spec.width
        self.height = spec.height
        self.focal_px = (spec.width / 2.0) / math.tan(math.radians(spec.hfov_deg) / 2.0)
        self.cx = spec.width / 2.0
        self.cy = spec.height / 2.0
        self.pitch = math.radians(spec.pitch_deg)
        #: Row of the horizon (no roll: a horizontal line) [px].
        self.horizon_v = self.cy + self.focal_px * math.tan(self.pitch)
        self._axes: tuple[float, tuple[np.ndarray, np.ndarray, np.ndarray]] | None = None

    def pose_of(self, x: float, y: float, theta: float) -> CameraPose:
        """Camera pose of a robot at ``(x, y)`` [m] heading ``theta`` [rad]."""
        return CameraPose(x, y, self.spec.mount_height_m, theta)

    def axes(self, pose: CameraPose) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """World unit vectors ``forward``, ``left``, ``up`` of the camera, each shape (3,),
        read-only (those of the last heading asked for are kept: a frame asks dozens of times).
        """
        if self._axes is not None and self._axes[0] == pose.theta:
            return self._axes[1]
        ct, st = math.cos(pose.theta), math.sin(pose.theta)
        cp, sp = math.cos(self.pitch), math.sin(self.pitch)
        axes = (np.array([ct * cp, st * cp, sp]), np.array([-st, ct, 0.0]),
                np.array([-ct * sp, -st * sp, cp]))
        for axis in axes:
            axis.flags.writeable = False
        self._axes = (pose.theta, axes)
        return axes

    def to_camera(self, pose: CameraPose, points: np.ndarray) -> np.ndarray:
        """World points (N, 3) [m] -> camera coordinates (N, 3): depth, left, up [m]."""
        forward, left, up = self.axes(pose)
        rel = np.asarray(points, dtype=np.float64) - np.array([pose.x, pose.y, pose.z])
        cam = np.empty(rel.shape[:-1] + (3,))
        cam[..., 0], cam[..., 1], cam[..., 2] = rel @ forward, rel @ left, rel @ up
        return cam

    def camera_to_pixels(self, cam: np.ndarray) -> np.ndarray:
        """Camera coordinates (N, 3) with depth > 0 -> pixels (N, 2) ``(u, v)``."""
        depth = cam[:, 0]
        pixels = np.empty((cam.shape[0], 2))
        pixels[:, 0] = self.cx - self.focal_px * cam[:, 1] / depth
        pixels[:, 1] = self.cy - self.focal_px * cam[:, 2] / depth
        return pixels

    def project(self, pose: CameraPose, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World points (N, 3) -> pixels (N, 2) and depths (N,) [m] (pixels invalid if depth<=0)."""
        cam = self.to_camera(pose, points)
        depth = cam[:, 0]
        safe = np.where(depth > 1e-9, depth, 1e-9)
        pixels = np.empty((cam.shape[0], 2))
        pixels[:, 0] = self.cx - self.focal_px * cam[:, 1] / safe
        pixels[:, 1] = self.cy - self.focal_px * cam[:, 2] / safe
        return pixels, depth

    def ray_matrix(self, pose: CameraPose) -> np.ndarray:
        """3x3 ``M`` with ``M @ (u, v, 1)`` = world direction of the ray through pixel (u, v)."""
        forward, left, up = self.axes(pose)
        f = self.focal_px
        const = forward + (self.cx / f) * left + (self.cy / f) * up
        return np.stack([-left / f, -up / f, const], axis=1)

    def horizontal_plane_homography(self, pose: CameraPose, z: float) -> np.ndarray:
        """3x3 homography from pixels to world ``(x, y)`` on the plane at height ``z`` [m].

        Valid only for pixels whose ray actually reaches the plane (below the horizon for the
        floor, above it for the ceiling).
        """
        lift = z - pose.z
        plane = np.array([[lift, 0.0, pose.x], [0.0, lift, pose.y], [0.0, 0.0, 1.0]])
        return plane @ self.ray_matrix(pose)

    def wall_homography(self, pose: CameraPose, axis: int, coord: float) -> np.ndarray:
        """3x3 homography from pixels to ``(s, z)`` on the vertical plane ``x|y = coord``.

        Args:
            axis: 0 for a plane ``x = coord`` (``s`` = world y), 1 for ``y = coord`` (``s`` = x).
            coord: plane position [m].
        """
        gap = coord - (pose.x if axis == 0 else pose.y)
        along = pose.y if axis == 0 else pose.x
        # Rows act on the ray direction (dx, dy, dz).
        if axis == 0:  # t = gap / dx
            plane = np.array([[along, gap, 0.0], [pose.z, 0.0, gap], [1.0, 0.0, 0.0]])
        else:  # t = gap / dy
            plane = np.array([[gap, along, 0.0], [0.0, pose.z, gap], [0.0, 1.0, 0.0]])
        return plane @ self.ray_matrix(pose)

    def column_directions(self, pose: CameraPose, v: float) -> np.ndarray:
        """Horizontal world directions (W, 2) of the rays through row ``v``, one per column."""
        ray = self.ray_matrix(pose)
        u = np.arange(self.width, dtype=np.float64)
        pixels = np.stack([u, np.full_like(u, v), np.ones_like(u)])
        directions = (ray @ pixels)[:2].T
        return directions / np.linalg.norm(directions, axis=1, keepdims=True)
