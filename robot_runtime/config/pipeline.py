"""``[pipeline]``: how the daemon schedules its stages."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from robot_runtime.config.base import Section


class PipelineConfig(Section):
    scheduling: Literal["threads", "lockstep"] = Field(
        "threads",
        description="'threads': camera, identity and control loops run concurrently (a robot); "
        "'lockstep': one loop handles each frame completely before asking for the next, so a "
        "run against a lock-step frame server (the HIL) repeats exactly",
    )
    embedding: Literal["text", "visual"] = Field(
        "text",
        description="What an observation's embedding is, so what clusters compare: 'text' (the "
        "description's sentence embedding) or 'visual' (the crop's [visual] embedding, ve-sp)",
    )
    thumbnail_height_px: int = Field(
        128, ge=16, le=480, description="Crops are scaled to this height for thumbnails [px]"
    )
    thumbnail_quality: int = Field(75, ge=10, le=100, description="JPEG quality of thumbnails")
    exchange_period_s: float = Field(
        0.2, gt=0, le=10, description="Swarm exchange tick period in threads mode [s]"
    )
    proximity_wait_s: float = Field(
        2.0, gt=0, le=60, description="Lock-step: wait this long for a frame's proximity [s]"
    )
    watchdog_stall_s: float = Field(
        10.0, gt=0, le=600, description="No frame processed this long: stop pinging systemd [s]"
    )
