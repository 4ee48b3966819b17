"""``[tracker]``: BoT-SORT-style multi-object tracking. Defaults are BoT-SORT's."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from robot_runtime.config.base import Section


class TrackerConfig(Section):
    track_high: float = Field(0.6, ge=0, le=1, description="First-stage detection score")
    track_low: float = Field(0.1, ge=0, le=1, description="Second-stage (low) detection score")
    new_track: float = Field(0.7, ge=0, le=1, description="Score needed to start a track")
    match: float = Field(0.8, gt=0, le=1, description="Max association cost (1 - IoU) accepted")
    buffer_frames: int = Field(
        30, ge=1, le=600, description="Lost-track buffer at 30 fps, scaled by the camera fps [frames]"
    )
    cmc: Literal["off", "sparse"] = Field("off", description="Camera-motion compensation")
    appearance: bool = Field(False, description="Use a colour-histogram appearance cue")
