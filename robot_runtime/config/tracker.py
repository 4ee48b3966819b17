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
        30, ge=1, le=600,
        description="Lost-track buffer at 30 fps, scaled by the camera fps [frames]",
    )
    max_lost_tracks: int = Field(
        256, ge=1, le=10000, description="Lost tracks kept for re-association; oldest go first"
    )
    cmc: Literal["off", "sparse"] = Field(
        "sparse",
        description="Camera-motion compensation: sparse optical flow, or off. On by default: "
        "with turning robots on rendered HIL runs it raised IDF1 by 0.09-0.19",
    )
    cmc_max_corners: int = Field(
        200, ge=8, le=2000, description="Corners tracked by sparse-flow CMC per frame [corners]"
    )
    cmc_downscale: int = Field(
        2, ge=1, le=8, description="CMC works on the frame shrunk by this factor"
    )
    cmc_odometry: bool = Field(
        True,
        description="CMC starts from the image shift the base's odometry yaw change predicts "
        "(camera.hfov_deg), and falls back to it when the flow fit fails: a robot turning in "
        "place moves the scene further between frames than optical flow finds on its own",
    )
    appearance: bool = Field(False, description="Use a colour-histogram appearance cue")
    # BoT-SORT's 0.5 / 0.25 suit deep re-id features; the colour histogram needs a stricter
    # look-alike test and may bridge wider gaps (measured on three HIL sequences).
    proximity: float = Field(
        0.8, gt=0, le=1, description="Appearance may match only pairs with 1 - IoU below this"
    )
    appearance_match: float = Field(
        0.1, gt=0, le=1, description="Largest halved cosine distance trusted as a match"
    )
    appearance_momentum: float = Field(
        0.9, ge=0, lt=1, description="EMA weight of a track's past appearance embedding"
    )
    continue_s: float = Field(
        0.0, ge=0, le=60,
        description="A new track may continue one that ended this recently: the hint lets the "
        "clustering join it to that track's cluster on weaker description evidence (0: off, "
        "the default: at 3 s it was right for 9 of 9 joins on a tuning run and 4 of 10 on a "
        "held-out one, docs/results.md) [s]",
    )
    continue_distance: float = Field(
        1.0, gt=0, le=10,
        description="... when its box is this near the ended track's predicted box "
        "(centre distance over box height)",
    )
