"""Differential-drive robots: kinematics, odometry with noise, and the proximity ring.

The world integrates each robot's commanded ``(v, w)`` exactly along a circular arc, then resolves
collisions (see :mod:`hil.world.simulation`). The *actual* speed is measured from the resolved
displacement: a robot pushing against a wall has ``v ~ 0``. Odometry integrates the actual
``(v, w)`` corrupted by relative Gaussian noise (and an optional turn-rate bias), as wheel encoders
and a gyro would: noise-free while standing still, drifting while moving. The odometry frame
starts at the robot's true start pose.
"""

from __future__ import annotations

import math

import numpy as np

from hil.world.geometry import StaticGeometry, ray_discs
from hil.world.scenario import BaseSpec


def wrap_angle(angle: np.ndarray) -> np.ndarray:
    """Angles wrapped to ``[-pi, pi)`` [rad]."""
    return (angle + math.pi) % (2 * math.pi) - math.pi


def arc_motion(pose: np.ndarray, v: np.ndarray, w: np.ndarray, dt: float) -> np.ndarray:
    """Exact unicycle integration.

    Args:
        pose: ``(R, 3)`` x [m], y [m], theta [rad].
        v: ``(R,)`` forward speeds [m/s].
        w: ``(R,)`` turn rates [rad/s].
        dt: step [s].

    Returns:
        ``(R, 3)`` poses after ``dt``.
    """
    x, y, th = pose[:, 0], pose[:, 1], pose[:, 2]
    th_new = th + w * dt
    straight = np.abs(w) < 1e-9
    safe_w = np.where(straight, 1.0, w)
    dx = np.where(straight, v * dt * np.cos(th), v / safe_w * (np.sin(th_new) - np.sin(th)))
    dy = np.where(straight, v * dt * np.sin(th), -v / safe_w * (np.cos(th_new) - np.cos(th)))
    return np.column_stack([x + dx, y + dy, wrap_angle(th_new)])


class Fleet:
    """All robots' true and odometric state; arrays are indexed by robot id.

    Args:
        poses: ``(R, 3)`` start poses.
        base: footprint, limits, sensor and noise settings.
        rng: the fleet's own random stream (odometry and range noise).
    """

    def __init__(self, poses: np.ndarray, base: BaseSpec, rng: np.random.Generator) -> None:
        count = poses.shape[0]
        self.base = base
        self.rng = rng
        self.pose = poses.astype(np.float64).copy()
        self.v = np.zeros(count)
        self.w = np.zeros(count)
        self.command = np.zeros((count, 2))
        self.radius = np.full(count, base.radius_m)
        self.odom_pose = self.pose.copy()
        self.odom_v = np.zeros(count)
        self.odom_w = np.zeros(count)
        self.beam_offsets = np.arange(base.proximity_beams) * (2 * math.pi / base.proximity_beams)

    @property
    def count(self) -> int:
        return int(self.pose.shape[0])

    def set_commands(self, v: np.ndarray, w: np.ndarray) -> None:
        """Store commands, clipped to the base's limits."""
        self.command[:, 0] = np.clip(v, -self.base.max_speed_mps, self.base.max_speed_mps)
        self.command[:, 1] = np.clip(w, -self.base.max_turn_rps, self.base.max_turn_rps)

    def move(self, dt: float) -> np.ndarray:
        """Integrate commands (no collisions yet); returns the previous ``(R, 3)`` poses."""
        old = self.pose.copy()
        self.pose = arc_motion(self.pose, self.command[:, 0], self.command[:, 1], dt)
        return old

    def after_collisions(self, old_pose: np.ndarray, dt: float) -> None:
        """Measure actual ``(v, w)`` from the resolved motion and advance odometry."""
        moved = self.pose[:, :2] - old_pose[:, :2]
        mid = old_pose[:, 2] + wrap_angle(self.pose[:, 2] - old_pose[:, 2]) / 2
        self.v = (moved[:, 0] * np.cos(mid) + moved[:, 1] * np.sin(mid)) / dt
        self.w = wrap_angle(self.pose[:, 2] - old_pose[:, 2]) / dt
        count = self.count
        self.odom_v = self.v * (1 + self.base.odom_v_noise * self.rng.standard_normal(count))
        self.odom_w = (self.w * (1 + self.base.odom_w_noise * self.rng.standard_normal(count))
                       + self.base.odom_w_bias_rps)
        self.odom_pose = arc_motion(self.odom_pose, self.odom_v, self.odom_w, dt)

    def proximity(self, geometry: StaticGeometry, people: np.ndarray, people_radius: np.ndarray,
                  noise_rng: np.random.Generator | None = None) -> np.ndarray:
        """Ranges of every robot's ring, from the robot's rim to the first hit [m].

        Beam ``k`` points at ``theta + 2 pi k / n_beams`` (beam 0 ahead, counter-clockwise).
        Ranges are clipped to ``[0, proximity_range_m]``; no hit reads the max range.

        Args:
            geometry: walls and obstacles.
            people: ``(N, 2)`` people positions [m].
            people_radius: ``(N,)`` their body radii [m].
            noise_rng: stream for range noise (the world derives one per step, so reading the
                sensors never changes the simulation's own random streams).

        Returns:
            ``(R, n_beams)`` ranges.
        """
        if self.count == 0:
            return np.zeros((0, self.beam_offsets.size))
        origins = self.pose[:, :2]
        angles = self.pose[:, 2:3] + self.beam_offsets[None, :]
        hit = geometry.ray_cast(origins, angles)
        dx, dy = np.cos(angles), np.sin(angles)
        discs = np.concatenate([
            np.column_stack([people, people_radius]).reshape(-1, 3),
            np.column_stack([origins, self.radius]),
        ])
        exclude = np.zeros((self.count, discs.shape[0]), dtype=bool)
        exclude[np.arange(self.count), people.shape[0] + np.arange(self.count)] = True
        hit = np.minimum(hit, ray_discs(origins, dx, dy, discs, exclude))
        ranges = hit - self.radius[:, None]
        if self.base.proximity_noise_m > 0 and noise_rng is not None:
            ranges = ranges + self.base.proximity_noise_m * noise_rng.standard_normal(ranges.shape)
        return np.clip(ranges, 0.0, self.base.proximity_range_m)
