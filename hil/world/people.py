"""Walking people: goal-directed walking between random waypoints, with pauses and avoidance.

A light social-force model, vectorized over the crowd. Each person walks towards a waypoint at a
preferred speed (drawn once per person in ``[speed_min, speed_max]``), is repelled by other people
and robots (exponential, anisotropic: people ahead count more) and by walls and obstacles, and
pauses at some waypoints; with booths in the hall, some waypoints are in front of a booth, where
visitors gather. Waypoints are drawn so that the straight path to them is clear of
static geometry; a person who makes no progress for :data:`STUCK_AFTER_S` picks a new one.
Overlaps are not resolved here: the world resolves collisions of all bodies together.
"""

from __future__ import annotations

import math

import numpy as np

from hil.world.geometry import StaticGeometry
from hil.world.scenario import WalkSpec

AGENT_PUSH_MPS2 = 2.0  # strength of person/person and person/robot repulsion [m/s^2]
AGENT_RANGE_M = 0.35  # decay length of that repulsion [m]
WALL_PUSH_MPS2 = 4.0  # strength of wall/obstacle repulsion [m/s^2]
WALL_RANGE_M = 0.2  # its decay length [m]
RELAX_S = 0.5  # time to reach the desired velocity [s]
ANISOTROPY = 0.3  # weight of people behind relative to people ahead
SIDESTEP = 0.8  # share of the repulsion of a body ahead that pushes to the walker's right
ARRIVE_M = 0.5  # waypoint reached within this distance [m]
STUCK_AFTER_S = 8.0  # no progress for this long -> new waypoint [s]
STRIDE_M = 1.3  # distance walked per gait cycle (two steps) [m]
GOAL_CANDIDATES = 16  # waypoints tried per draw
BOOTH_VISIT_CHANCE = 0.35  # share of waypoints drawn in front of a booth (when there are booths)
BOOTH_JITTER_M = 0.4  # spread of visitors around a booth's front point [m]
INTERACTION_M = 2.5  # bodies farther than this exert no force [m]
_WALL_NORMALS = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]])


class Crowd:
    """The state of all walking people; arrays are indexed by person id.

    Args:
        positions: ``(N, 2)`` start positions [m], already in free space.
        walk: walking behaviour.
        geometry: the venue's walls and obstacles.
        rng: the crowd's own random stream (waypoints, pauses, speeds).
        attractions: ``(A, 2)`` points people like to visit (in front of booths) [m].
    """

    def __init__(self, positions: np.ndarray, walk: WalkSpec, geometry: StaticGeometry,
                 rng: np.random.Generator, attractions: np.ndarray | None = None) -> None:
        n = positions.shape[0]
        self.walk = walk
        self.geometry = geometry
        self.rng = rng
        self.attractions = np.zeros((0, 2)) if attractions is None else attractions.reshape(-1, 2)
        self.pos = positions.astype(np.float64).copy()
        self.vel = np.zeros((n, 2))
        self.radius = np.full(n, walk.radius_m)
        self.pref_speed: np.ndarray = np.asarray(
            rng.uniform(walk.speed_min_mps, walk.speed_max_mps, size=n))
        self.heading: np.ndarray = np.asarray(rng.uniform(-math.pi, math.pi, size=n))
        self.gait_phase: np.ndarray = np.asarray(rng.uniform(0.0, 2 * math.pi, size=n))
        self.goal = self.pos.copy()
        self.pause_left = np.zeros(n)
        self.best_dist = np.zeros(n)
        self.stuck_s = np.zeros(n)
        for i in range(n):
            if rng.random() < 0.3:  # some people start paused, talking at a booth
                self.pause_left[i] = rng.uniform(walk.pause_min_s, walk.pause_max_s)
            self._new_goal(i)

    @property
    def count(self) -> int:
        return int(self.pos.shape[0])

    def _new_goal(self, i: int) -> None:
        """Draw a waypoint whose straight path from the person is clear of walls and obstacles."""
        g = self.geometry
        margin = self.walk.radius_m + 0.4
        candidates = np.column_stack([
            self.rng.uniform(margin, g.width - margin, GOAL_CANDIDATES),
            self.rng.uniform(margin, g.depth - margin, GOAL_CANDIDATES),
        ])
        if len(self.attractions) and self.rng.random() < BOOTH_VISIT_CHANCE:
            half = GOAL_CANDIDATES // 2
            picks = self.rng.integers(len(self.attractions), size=half)
            candidates[:half] = (self.attractions[picks]
                                 + self.rng.normal(0.0, BOOTH_JITTER_M, size=(half, 2)))
        start = self.pos[i]
        steps = np.linspace(0.0, 1.0, 24)
        samples = start + steps[None, :, None] * (candidates - start)[:, None, :]  # (C, S, 2)
        clear = g.clearance(samples.reshape(-1, 2)).reshape(GOAL_CANDIDATES, -1)
        ok = clear[:, -1] >= margin
        path_ok = ok & (clear[:, 1:].min(axis=1) >= self.walk.radius_m + 0.1)
        far = np.hypot(*(candidates - start).T) > 3.0
        for mask in (path_ok & far, path_ok, ok):
            if mask.any():
                self.goal[i] = candidates[int(np.argmax(mask))]
                break
        self.best_dist[i] = float(np.hypot(*(self.goal[i] - start)))
        self.stuck_s[i] = 0.0

    def _forces(self, others: np.ndarray, other_radius: np.ndarray,
                direction: np.ndarray) -> np.ndarray:
        """``(N, 2)`` repulsion from other bodies, walls and obstacles [m/s^2]."""
        n = self.count
        bodies = np.concatenate([self.pos, others])
        radii = np.concatenate([self.radius, other_radius])
        dx = self.pos[:, 0:1] - bodies[:, 0]  # (N, N+R)
        dy = self.pos[:, 1:2] - bodies[:, 1]
        near = dx * dx + dy * dy < INTERACTION_M * INTERACTION_M
        np.fill_diagonal(near[:, :n], False)
        i, j = np.nonzero(near)  # sparse: only bodies within the interaction range
        gx, gy = dx[i, j], dy[i, j]
        dist = np.maximum(np.hypot(gx, gy), 1e-6)
        cos_ahead = -(gx * direction[i, 0] + gy * direction[i, 1]) / dist
        weight = ANISOTROPY + (1 - ANISOTROPY) * (1 + cos_ahead) / 2
        magnitude = AGENT_PUSH_MPS2 * np.exp((self.radius[i] + radii[j] - dist) / AGENT_RANGE_M)
        scale = magnitude * weight / dist
        # Bodies ahead also push to the walker's right: head-on encounters resolve by both
        # stepping right instead of dead-locking on the line between them.
        side = SIDESTEP * magnitude * np.maximum(cos_ahead, 0.0)
        force = np.zeros((n, 2))
        force[:, 0] = np.bincount(i, weights=scale * gx + side * direction[i, 1], minlength=n)
        force[:, 1] = np.bincount(i, weights=scale * gy - side * direction[i, 0], minlength=n)
        index, _, d, normal = self.geometry.contacts(self.pos, 1.0)
        near = d < 1.0
        if near.any():
            push = WALL_PUSH_MPS2 * np.exp((self.radius[index[near]] - d[near]) / WALL_RANGE_M)
            np.add.at(force, index[near], push[:, None] * normal[near])
        walls = self.geometry.wall_distances(self.pos)
        push = np.where(walls < 1.0, WALL_PUSH_MPS2 * np.exp((self.radius[:, None] - walls)
                                                             / WALL_RANGE_M), 0.0)
        force += push @ _WALL_NORMALS
        return force

    def _update_goals(self, dt: float) -> np.ndarray:
        """Advance pauses, arrivals and stuck timers; returns the ``(N,)`` walking mask."""
        to_goal = self.goal - self.pos
        dist = np.hypot(to_goal[:, 0], to_goal[:, 1])
        paused = self.pause_left > 0
        self.pause_left = np.maximum(self.pause_left - dt, 0.0)
        for i in np.flatnonzero(paused & (self.pause_left <= 0)):
            self._new_goal(int(i))
        walking = ~paused
        for i in np.flatnonzero(walking & (dist < ARRIVE_M)):
            if self.rng.random() < self.walk.pause_probability:
                self.pause_left[i] = self.rng.uniform(self.walk.pause_min_s, self.walk.pause_max_s)
                walking[i] = False
            else:
                self._new_goal(int(i))
        progress = dist < self.best_dist - 0.25
        self.best_dist = np.where(progress, dist, self.best_dist)
        self.stuck_s = np.where(progress | ~walking, 0.0, self.stuck_s + dt)
        for i in np.flatnonzero(self.stuck_s > STUCK_AFTER_S):
            self._new_goal(int(i))
        return walking

    def step(self, dt: float, others: np.ndarray, other_radius: np.ndarray) -> None:
        """Advance everyone by ``dt`` [s], avoiding ``others`` (robots, ``(R, 2)``)."""
        if self.count == 0:
            return
        walking = self._update_goals(dt)
        to_goal = self.goal - self.pos
        dist: np.ndarray = np.maximum(np.hypot(to_goal[:, 0], to_goal[:, 1]), 1e-6)
        direction = to_goal / dist[:, None]
        desired = np.where(walking[:, None], direction * self.pref_speed[:, None], 0.0)
        force = self._forces(others, other_radius, direction)
        self.vel += dt * ((desired - self.vel) / RELAX_S + force)
        speed = np.hypot(self.vel[:, 0], self.vel[:, 1])
        scale = np.minimum(1.0, self.pref_speed / np.maximum(speed, 1e-9))
        self.vel *= scale[:, None]
        self.pos += self.vel * dt

    def after_collisions(self, old_pos: np.ndarray, dt: float) -> None:
        """Update speed, heading and gait from the resolved displacement since ``old_pos``."""
        moved = self.pos - old_pos
        step = np.hypot(moved[:, 0], moved[:, 1])
        self.vel = moved / dt
        turning = step / dt > 0.1
        self.heading = np.where(turning, np.arctan2(moved[:, 1], moved[:, 0]), self.heading)
        self.gait_phase = (self.gait_phase + step * (2 * math.pi / STRIDE_M)) % (2 * math.pi)
