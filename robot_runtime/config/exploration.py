"""``[exploration]``: ballistic random walk (``robot_runtime.exploration``)."""

from __future__ import annotations

import math

from pydantic import Field, model_validator

from robot_runtime.config.base import Section


class ExplorationConfig(Section):
    enabled: bool = Field(True, description="Drive the base (off: perception only)")
    speed_mps: float = Field(0.3, ge=0, le=2.0, description="Straight-line speed [m/s]")
    turn_rate_rps: float = Field(0.8, gt=0, le=6.0, description="Turn-in-place rate [rad/s]")
    obstacle_distance_m: float = Field(
        0.6, gt=0, le=5.0, description="Turn when a proximity range ahead is below this [m]"
    )
    min_turn_rad: float = Field(
        math.pi / 4, gt=0, le=2 * math.pi, description="Smallest random turn angle [rad]"
    )
    max_turn_rad: float = Field(
        math.pi, gt=0, le=2 * math.pi, description="Largest random turn angle [rad]"
    )
    front_half_angle_rad: float = Field(
        math.pi / 2, gt=0, le=math.pi, description="Ranges within +-this of the heading count [rad]"
    )
    proximity_timeout_s: float = Field(
        0.5, gt=0, le=10, description="Older proximity data means stand still [s]"
    )
    control_period_s: float = Field(
        0.05, gt=0, le=1.0, description="Period of the exploration decision [s]"
    )
    seed: int = Field(0, ge=0, description="Seed of the random turn angles")

    @model_validator(mode="after")
    def _turn_range(self) -> ExplorationConfig:
        if self.min_turn_rad > self.max_turn_rad:
            raise ValueError(
                f"min_turn_rad ({self.min_turn_rad}) must be <= max_turn_rad ({self.max_turn_rad})"
            )
        return self
