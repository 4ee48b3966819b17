"""Ballistic random walk: the exploration policy of the swarm robots. Pure: stdlib only.

Drive straight at ``speed_mps``. When a proximity range ahead (within ``front_half_angle_rad`` of
the heading) is closer than ``obstacle_distance_m`` (a wall, a person, another robot), stop and
turn in place by a random angle drawn uniformly from ``[min_turn_rad, max_turn_rad]``, towards the
side away from the nearest such range, at ``turn_rate_rps``; then drive straight again. An
obstacle straight ahead (within ``tie_bearing_rad``) turns to a random side. Without fresh
proximity data (older than ``proximity_timeout_s``) the walk stands still: driving blind is not
an option. Time and randomness are injected (``now`` arguments, ``random.Random``), so a seed
gives the same walk every run.
"""

from __future__ import annotations

import math
import random
from collections.abc import Sequence
from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class WalkParameters:
    """Parameters of the ballistic random walk.

    Attributes:
        speed_mps: Straight-line speed [m/s].
        turn_rate_rps: Turn-in-place rate, magnitude [rad/s].
        obstacle_distance_m: A range ahead below this triggers a turn [m].
        min_turn_rad: Smallest random turn [rad].
        max_turn_rad: Largest random turn [rad].
        front_half_angle_rad: Ranges within +-this of the heading count as ahead [rad].
        tie_bearing_rad: An obstacle within +-this of the heading turns to a random side [rad].
        proximity_timeout_s: Proximity older than this is no proximity: stand still [s].
    """

    speed_mps: float = 0.3
    turn_rate_rps: float = 0.8
    obstacle_distance_m: float = 0.6
    min_turn_rad: float = math.pi / 4
    max_turn_rad: float = math.pi
    front_half_angle_rad: float = math.pi / 2
    tie_bearing_rad: float = 0.05
    proximity_timeout_s: float = 0.5

    @classmethod
    def from_config(cls, section: object) -> WalkParameters:
        """From the ``[exploration]`` section (any object with these attribute names)."""
        names = [name for name in cls.__dataclass_fields__ if hasattr(section, name)]
        return cls(**{name: getattr(section, name) for name in names})

    def __post_init__(self) -> None:
        if not 0.0 < self.min_turn_rad <= self.max_turn_rad <= 2 * math.pi:
            raise ValueError(
                f"need 0 < min_turn_rad <= max_turn_rad <= 2 pi, got "
                f"{self.min_turn_rad}, {self.max_turn_rad}"
            )
        if self.turn_rate_rps <= 0 or self.speed_mps < 0 or self.obstacle_distance_m <= 0:
            raise ValueError("turn_rate_rps and obstacle_distance_m must be > 0, speed_mps >= 0")


@dataclass(frozen=True, slots=True)
class VelocityCommand:
    """Forward speed ``v`` [m/s] and turn rate ``w`` [rad/s, CCW positive]."""

    v: float
    w: float


STOPPED = VelocityCommand(0.0, 0.0)


def nearest_ahead(
    ranges: Sequence[tuple[float, float]], front_half_angle_rad: float
) -> tuple[float, float] | None:
    """The nearest ``(bearing [rad], range [m])`` within the front sector, or ``None``."""
    ahead = [
        (bearing, distance)
        for bearing, distance in ranges
        if abs(math.remainder(bearing, math.tau)) <= front_half_angle_rad and distance >= 0.0
    ]
    return min(ahead, key=lambda item: item[1]) if ahead else None


class BallisticWalk:
    """The walk's two states: driving straight, or turning in place until a deadline.

    Args:
        parameters: See :class:`WalkParameters`.
        rng: Source of the turn angles and tie-break sides.
    """

    def __init__(self, parameters: WalkParameters, rng: random.Random) -> None:
        self.parameters = parameters
        self._rng = rng
        self._turn_until: float | None = None  # end of the current turn [s]
        self._turn_sign = 0.0
        self.turns = 0  # turns started, for status and tests
        self.last_turn_rad = 0.0

    @property
    def turning(self) -> bool:
        return self._turn_until is not None

    def step(
        self,
        now: float,
        ranges: Sequence[tuple[float, float]] | None,
        ranges_t: float | None = None,
    ) -> VelocityCommand:
        """The command for time ``now``.

        Args:
            now: Current time [s].
            ranges: Latest proximity as ``(bearing [rad, 0 ahead, CCW+], range [m])`` pairs
                (``inf`` for no echo); ``None`` when none was ever received.
            ranges_t: Time the ranges were measured [s]; ``None`` means ``now``.

        Returns:
            The velocity to command until the next step.
        """
        p = self.parameters
        if self._turn_until is not None:
            if now < self._turn_until:
                return VelocityCommand(0.0, self._turn_sign * p.turn_rate_rps)
            self._turn_until = None
        fresh = ranges is not None and (ranges_t is None or now - ranges_t <= p.proximity_timeout_s)
        if not fresh:
            return STOPPED
        nearest = nearest_ahead(ranges or (), p.front_half_angle_rad)
        if nearest is None or nearest[1] >= p.obstacle_distance_m:
            return VelocityCommand(p.speed_mps, 0.0)
        return self._start_turn(now, nearest[0])

    def _start_turn(self, now: float, obstacle_bearing: float) -> VelocityCommand:
        p = self.parameters
        bearing = math.remainder(obstacle_bearing, math.tau)
        if abs(bearing) <= p.tie_bearing_rad:
            self._turn_sign = self._rng.choice((-1.0, 1.0))
        else:
            self._turn_sign = -1.0 if bearing > 0 else 1.0  # obstacle on the left: turn right
        angle = self._rng.uniform(p.min_turn_rad, p.max_turn_rad)
        self._turn_until = now + angle / p.turn_rate_rps
        self.turns += 1
        self.last_turn_rad = self._turn_sign * angle
        return VelocityCommand(0.0, self._turn_sign * p.turn_rate_rps)
