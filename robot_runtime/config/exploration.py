"""``[exploration]``: ballistic random walk."""

from __future__ import annotations

from pydantic import Field

from robot_runtime.config.base import Section


class ExplorationConfig(Section):
    enabled: bool = Field(True, description="Drive the base (off: perception only)")
    speed_mps: float = Field(0.3, ge=0, le=2.0, description="Straight-line speed [m/s]")
    turn_rate_rps: float = Field(0.8, gt=0, le=6.0, description="Turn-in-place rate [rad/s]")
    obstacle_distance_m: float = Field(
        0.6, gt=0, le=5.0, description="Turn when a proximity range is below this [m]"
    )
    seed: int = Field(0, ge=0, description="Seed of the random turn angles")
