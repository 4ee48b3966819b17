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
        self._box_centre = (self.boxes[:, :2] + self.boxes[:, 2:]) / 2
        self._box_half = (self.boxes[:, 2:] - self.boxes[:, :2]) / 2
        # (K, 3): x, y, radius
        self.cylinders = np.array([[o.x, o.y, o.size_x / 2] for o in cylinders],
                                  dtype=np.float64).reshape(-1, 3)
        # All obstacles as bounding boxes (O, 2) + a cylinder flag, for sparse contact queries.
        self._centre = np.concatenate([self._box_centre, self.cylinders[:, :2]])
        self._half = np.concatenate([self._box_half, np.repeat(self.cylinders[:, 2:], 2, axis=1)])
        self._is_cyl = np.concatenate([np.zeros(len(self.boxes), bool),
                                       np.ones(len(self.cylinders), bool)])

    def contacts(self, points: np.ndarray, reach: np.ndarray | float,
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Sparse point/obstacle pairs closer than ``reach`` to the obstacle's bounding box.

        Cheaper than :meth:`obstacle_vectors` when few points are near obstacles.

        Args:
            points: ``(N, 2)`` positions [m].
            reach: ``(N,)`` or scalar search distance [m].

        Returns:
            ``(P,)`` point indices, ``(P,)`` obstacle indices, ``(P,)`` signed distances (negative
            inside) and ``(P, 2)`` unit normals pointing from the obstacle towards the point.
        """
        reach = np.broadcast_to(np.asarray(reach, dtype=np.float64), points.shape[:1])
        offset = points[:, None, :] - self._centre[None, :, :]
        gap = np.abs(offset) - self._half[None, :, :] - reach[:, None, None]
        point_index, obstacle_index = np.nonzero((gap < 0).all(axis=2))
        d = offset[point_index, obstacle_index]  # (P, 2)
        half = self._half[obstacle_index]
        q = np.abs(d) - half
        q_out = np.maximum(q, 0.0)
        outside = np.hypot(q_out[:, 0], q_out[:, 1])
        sign = np.where(d >= 0, 1.0, -1.0)
        x_face = q[:, 0] >= q[:, 1]
        inside_normal = np.column_stack([np.where(x_face, sign[:, 0], 0.0),
                                         np.where(x_face, 0.0, sign[:, 1])])
        is_out = outside > 1e-12
        box_normal = np.where(is_out[:, None],
                              sign * q_out / np.where(is_out, outside, 1.0)[:, None], inside_normal)
        box_dist = np.where(is_out, outside, np.maximum(q[:, 0], q[:, 1]))
        centre = np.hypot(d[:, 0], d[:, 1])
        away = centre > 1e-12
        cyl_normal = np.where(away[:, None], d / np.where(away, centre, 1.0)[:, None],
                              np.array([1.0, 0.0]))
        cyl = self._is_cyl[obstacle_index]
        dist = np.where(cyl, centre - half[:, 0], box_dist)
        normal = np.where(cyl[:, None], cyl_normal, box_normal)
        return point_index, obstacle_index, dist, normal

    def obstacle_vectors(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Per point and obstacle, the signed distance and the outward unit normal.

        Args:
            points: ``(N, 2)`` positions [m].

        Returns:
            ``(N, M + K)`` distances (negative inside) and ``(N, M + K, 2)`` unit vectors pointing
            from the obstacle towards the point.
        """
        n = points.shape[0]
        dists, normals = [], []
        if len(self.boxes):
            q_signed = points[:, None, :] - self._box_centre[None, :, :]  # (N, M, 2)
            q = np.abs(q_signed) - self._box_half[None, :, :]
            q_out = np.maximum(q, 0.0)
            outside = np.hypot(q_out[..., 0], q_out[..., 1])
            sign = np.where(q_signed >= 0, 1.0, -1.0)
            x_face = q[..., 0] >= q[..., 1]
            inside_normal = np.stack([np.where(x_face, sign[..., 0], 0.0),
                                      np.where(x_face, 0.0, sign[..., 1])], axis=-1)
            is_out = outside > 1e-12
            normal = np.where(is_out[..., None],
                              sign * q_out / np.where(is_out, outside, 1.0)[..., None],
                              inside_normal)
            dists.append(np.where(is_out, outside, np.maximum(q[..., 0], q[..., 1])))
            normals.append(normal)
        if len(self.cylinders):
            diff = points[:, None, :] - self.cylinders[None, :, :2]
            centre = np.hypot(diff[..., 0], diff[..., 1])
            away = centre > 1e-12
            normal = np.where(away[..., None], diff / np.where(away, centre, 1.0)[..., None],
                              np.array([1.0, 0.0]))
            dists.append(centre - self.cylinders[None, :, 2])
            normals.append(normal)
        if not dists:
            return np.empty((n, 0)), np.empty((n, 0, 2))
        if len(dists) == 1:
            return dists[0], normals[0]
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
        if len(self._centre):
            index, _, dist, normal = self.contacts(out, radii)
            depth = radii[index] - dist
            touching = depth > 0
            if touching.any():
                np.add.at(out, index[touching], depth[touching, None] * normal[touching])
                hit[index[touching]] = True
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
