"""Vectorized 2-D geometry of the venue floor: distances, push-out and ray casting.

Everything is numpy over arrays of points: ``points`` are ``(N, 2)`` metres. Static geometry is
the venue's four walls (the inside of ``[0, width] x [0, depth]``), axis-aligned boxes (booths,
tables) and vertical cylinders (pillars). Moving bodies (people, robots) are discs.
"""

from __future__ import annotations

import numpy as np

from hil.world.state import Obstacle

INF = np.inf


class StaticGeometry:
    """Walls, boxes and cylinders as arrays, for fast queries over many points or rays.

    Args:
        width: venue extent along x [m].
        depth: venue extent along y [m].
        obstacles: the static obstacles.
    """

    def __init__(self, width: float, depth: float, obstacles: tuple[Obstacle, ...]) -> None:
        self.width = float(width)
        self.depth = float(depth)
        boxes = [o for o in obstacles if not o.is_cylinder]
        cylinders = [o for o in obstacles if o.is_cylinder]
        # (M, 4): xmin, ymin, xmax, ymax
        self.boxes = np.array(
            [[o.x - o.size_x / 2, o.y - o.size_y / 2, o.x + o.size_x / 2, o.y + o.size_y / 2]
             for o in boxes], dtype=np.float64).reshape(-1, 4)
        # (K, 3): x, y, radius
        self.cylinders = np.array([[o.x, o.y, o.size_x / 2] for o in cylinders],
                                  dtype=np.float64).reshape(-1, 3)

    def obstacle_vectors(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Per point and obstacle, the signed distance and the outward unit normal.

        Args:
            points: ``(N, 2)`` positions [m].

        Returns:
            ``(N, M + K)`` distances (negative inside) and ``(N, M + K, 2)`` unit vectors pointing
            from the obstacle towards the point.
        """
        n = points.shape[0]
        dists, normals = [np.empty((n, 0))], [np.empty((n, 0, 2))]
        if len(self.boxes):
            lo, hi = self.boxes[None, :, :2], self.boxes[None, :, 2:]
            p = points[:, None, :]
            closest = np.clip(p, lo, hi)
            diff = p - closest
            outside = np.hypot(diff[..., 0], diff[..., 1])
            # inside: nearest face
            to_faces = np.concatenate([p - lo, hi - p], axis=2)  # (N, M, 4): left, bottom, right, top
            face = np.argmin(to_faces, axis=2)
            depth_in = np.take_along_axis(to_faces, face[..., None], axis=2)[..., 0]
            face_normals = np.array([[-1.0, 0.0], [0.0, -1.0], [1.0, 0.0], [0.0, 1.0]])
            inside = outside <= 1e-12
            safe = np.where(outside > 1e-12, outside, 1.0)
            normal = np.where(inside[..., None], face_normals[face], diff / safe[..., None])
            dists.append(np.where(inside, -depth_in, outside))
            normals.append(normal)
        if len(self.cylinders):
            diff = points[:, None, :] - self.cylinders[None, :, :2]
            centre = np.hypot(diff[..., 0], diff[..., 1])
            safe = np.where(centre > 1e-12, centre, 1.0)
            normal = np.where(centre[..., None] > 1e-12, diff / safe[..., None], [1.0, 0.0])
            dists.append(centre - self.cylinders[None, :, 2])
            normals.append(normal)
        return np.concatenate(dists, axis=1), np.concatenate(normals, axis=1)

    def wall_distances(self, points: np.ndarray) -> np.ndarray:
        """``(N, 4)`` distances to the west, south, east and north walls [m] (negative beyond)."""
        x, y = points[:, 0], points[:, 1]
        return np.stack([x, y, self.width - x, self.depth - y], axis=1)

    def clearance(self, points: np.ndarray) -> np.ndarray:
        """``(N,)`` distance to the nearest wall or obstacle [m] (negative inside one)."""
        best = self.wall_distances(points).min(axis=1)
        dist, _ = self.obstacle_vectors(points)
        if dist.shape[1]:
            best = np.minimum(best, dist.min(axis=1))
        return best

    def push_out(self, points: np.ndarray, radii: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Move discs out of walls and obstacles (one pass, obstacles then walls).

        Args:
            points: ``(N, 2)`` disc centres [m].
            radii: ``(N,)`` disc radii [m].

        Returns:
            The corrected ``(N, 2)`` centres and an ``(N,)`` bool mask of discs that collided.
        """
        out = points.copy()
        hit = np.zeros(points.shape[0], dtype=bool)
        dist, normal = self.obstacle_vectors(out)
        if dist.shape[1]:
            depth = radii[:, None] - dist
            touching = depth > 0
            out += (np.where(touching, depth, 0.0)[..., None] * normal).sum(axis=1)
            hit |= touching.any(axis=1)
        low = radii
        clipped = np.stack([np.clip(out[:, 0], low, self.width - low),
                            np.clip(out[:, 1], low, self.depth - low)], axis=1)
        hit |= (clipped != out).any(axis=1)
        return clipped, hit

    def segment_clear(self, start: np.ndarray, end: np.ndarray, margin: float,
                      step: float = 0.25) -> bool:
        """True when every point of segment ``start -> end`` keeps ``margin`` from geometry."""
        length = float(np.hypot(*(end - start)))
        count = max(2, int(length / step) + 1)
        samples = start[None, :] + np.linspace(0.0, 1.0, count)[:, None] * (end - start)[None, :]
        return bool((self.clearance(samples) >= margin).all())

    def ray_cast(self, origins: np.ndarray, angles: np.ndarray) -> np.ndarray:
        """Distance along each ray to the first wall or obstacle [m].

        Args:
            origins: ``(R, 2)`` ray origins [m].
            angles: ``(R, B)`` ray directions [rad].

        Returns:
            ``(R, B)`` distances; 0 for an origin inside an obstacle.
        """
        dx, dy = np.cos(angles), np.sin(angles)
        ox, oy = origins[:, 0:1], origins[:, 1:2]
        with np.errstate(divide="ignore", invalid="ignore"):
            tx = np.where(dx > 0, (self.width - ox) / dx, np.where(dx < 0, -ox / dx, INF))
            ty = np.where(dy > 0, (self.depth - oy) / dy, np.where(dy < 0, -oy / dy, INF))
        best = np.maximum(np.minimum(tx, ty), 0.0)
        if len(self.boxes):
            best = np.minimum(best, _ray_boxes(ox, oy, dx, dy, self.boxes))
        if len(self.cylinders):
            best = np.minimum(best, ray_discs(origins, dx, dy, self.cylinders))
        return best


def _ray_boxes(ox: np.ndarray, oy: np.ndarray, dx: np.ndarray, dy: np.ndarray,
               boxes: np.ndarray) -> np.ndarray:
    """Slab-method ray/box intersection; ``(R, B)`` nearest distance over boxes."""
    ox, oy = ox[..., None], oy[..., None]
    dx, dy = dx[..., None], dy[..., None]
    with np.errstate(divide="ignore", invalid="ignore"):
        inv_x, inv_y = 1.0 / dx, 1.0 / dy
        t1, t2 = (boxes[:, 0] - ox) * inv_x, (boxes[:, 2] - ox) * inv_x
        t3, t4 = (boxes[:, 1] - oy) * inv_y, (boxes[:, 3] - oy) * inv_y
    # A ray parallel to a slab: inside the slab -> unconstrained, outside -> miss.
    in_x = (ox >= boxes[:, 0]) & (ox <= boxes[:, 2])
    in_y = (oy >= boxes[:, 1]) & (oy <= boxes[:, 3])
    par_x, par_y = dx == 0, dy == 0
    near_x = np.where(par_x, np.where(in_x, -INF, INF), np.minimum(t1, t2))
    far_x = np.where(par_x, np.where(in_x, INF, -INF), np.maximum(t1, t2))
    near_y = np.where(par_y, np.where(in_y, -INF, INF), np.minimum(t3, t4))
    far_y = np.where(par_y, np.where(in_y, INF, -INF), np.maximum(t3, t4))
    near, far = np.maximum(near_x, near_y), np.minimum(far_x, far_y)
    hit = (near <= far) & (far >= 0)
    return np.where(hit, np.maximum(near, 0.0), INF).min(axis=-1)


def ray_discs(origins: np.ndarray, dx: np.ndarray, dy: np.ndarray, discs: np.ndarray,
              exclude: np.ndarray | None = None) -> np.ndarray:
    """Ray/disc intersection; ``(R, B)`` nearest distance over discs.

    Args:
        origins: ``(R, 2)``.
        dx: ``(R, B)`` ray direction x components (unit rays).
        dy: ``(R, B)`` ray direction y components.
        discs: ``(D, 3)`` x, y, radius.
        exclude: optional ``(R, D)`` bool mask of discs a ray ignores (e.g. the robot itself).
    """
    if len(discs) == 0:
        return np.full(dx.shape, INF)
    ocx = discs[None, None, :, 0] - origins[:, None, None, 0]  # (R, 1, D)
    ocy = discs[None, None, :, 1] - origins[:, None, None, 1]
    b = ocx * dx[..., None] + ocy * dy[..., None]  # (R, B, D)
    c = ocx**2 + ocy**2 - discs[None, None, :, 2] ** 2
    disc = b * b - c
    root = np.sqrt(np.maximum(disc, 0.0))
    t = np.where(c <= 0, 0.0, b - root)
    t = np.where((disc >= 0) & (t >= 0), t, INF)
    if exclude is not None:
        t = np.where(exclude[:, None, :], INF, t)
    return t.min(axis=-1)
