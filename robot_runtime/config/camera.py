"""``[camera]``: the frame source, chosen by URL (``robot_runtime.camera``)."""

from __future__ import annotations

from pydantic import Field

from robot_runtime.config.base import Section


class CameraConfig(Section):
    url: str = Field(
        "v4l2:///dev/video0",
        min_length=1,
        description="Frame source: v4l2:///dev/videoN, file://clip.mp4, ros2:///topic, sim://...",
    )
    fps: float = Field(10.0, gt=0, le=120, description="Requested frame rate [frames/s]")
    hfov_deg: float = Field(
        60.0, gt=10, lt=170,
        description="Horizontal field of view [deg]: the tracker turns the base's yaw change "
        "between two frames into the image shift it causes (tracker.cmc_odometry)")
    width: int = Field(0, ge=0, le=7680, description="Requested width, 0 = device default [px]")
    height: int = Field(0, ge=0, le=4320, description="Requested height, 0 = device default [px]")
    stall_timeout_s: float = Field(
        2.0, gt=0, le=60, description="No frame for this long means the camera stalled [s]"
    )
    queue_frames: int = Field(
        2, ge=1, le=64, description="Frames buffered before the oldest is dropped [frames]"
    )
    reopen_max_s: float = Field(
        5.0, gt=0, le=300, description="Upper bound of the device reopen backoff [s]"
    )
