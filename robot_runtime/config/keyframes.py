"""``[keyframes]``: which crops get described, and how often."""

from __future__ import annotations

from pydantic import Field

from robot_runtime.config.base import Section


class KeyframesConfig(Section):
    interval_s: float = Field(
        2.0, ge=0, le=600, description="Describe a track at most once per interval [s]"
    )
    min_height_px: int = Field(
        100, ge=16, le=480,
        description="Smallest box worth describing [px] (a 1.7 m person at ~10 m, 640x480, 58 deg)",
    )
    better_view: float = Field(
        1.3, ge=1.0, le=10, description="Quality ratio that re-describes before the interval"
    )
    queue_size: int = Field(16, ge=1, le=1024, description="Crops waiting for the describer")
    edge_margin_px: int = Field(
        2, ge=0, le=100, description="A box this close to the frame edge is cut off [px]"
    )
    max_overlap: float = Field(
        0.3, ge=0, le=1, description="Largest fraction of a box covered by another person's box"
    )
    bottom_margin: float = Field(
        0.1, ge=0, le=0.5,
        description="Share of the box height also cut below the box for the describer (a "
                    "detector's box often ends above the feet)",
    )
    sharpness_ref: float = Field(
        60.0, gt=0, le=10000,
        description="Variance of the Laplacian (64 px tall grey crop) that counts as half sharp",
    )
