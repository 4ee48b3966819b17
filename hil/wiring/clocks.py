"""Each robot's own shared clock in a HIL run: an offset, a drift and steps over the world time.

A real swarm's robots read their wall clocks, which NTP keeps close but not equal (offsets,
drift between syncs, a step when NTP jumps). The world serves each robot's frames stamped with
its own clock (``stamp`` next to the world time ``t``), so the daemons store and exchange times
that differ between robots exactly as that, while their durations still run on ``t``.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass
class RobotClock:
    """``offset_s + t * (1 + drift_ppm * 1e-6) + stepped_s`` for world time ``t`` [s].

    Args:
        offset_s: the clock's reading at world time 0 [s].
        drift_ppm: how much faster than the world it runs [parts per million].
        stepped_s: the sum of the steps applied so far (:meth:`step`) [s].
    """

    offset_s: float = 0.0
    drift_ppm: float = 0.0
    stepped_s: float = 0.0

    def read(self, t: float) -> float:
        """The robot's clock at world time ``t`` [s]."""
        return self.offset_s + t * (1.0 + self.drift_ppm * 1e-6) + self.stepped_s

    def step(self, seconds: float) -> None:
        """Jump by ``seconds`` (an NTP step; negative goes back) [s]."""
        self.stepped_s += seconds


def robot_clocks(robot_ids: list[int], offset_s: float, drift_ppm: float) -> dict[int, RobotClock]:
    """The run's clocks: robot R is ``R * offset_s`` ahead of robot 0 and drifts by
    ``+drift_ppm`` when R is odd, ``-drift_ppm`` when even (neighbours drift apart).

    Args:
        robot_ids: the run's robots.
        offset_s: offset between consecutive robots [s] (3600: an hour apart).
        drift_ppm: each robot's drift magnitude [ppm].
    """
    return {rid: RobotClock(rid * offset_s, drift_ppm if rid % 2 else -drift_ppm)
            for rid in robot_ids}
