"""``[camera]`` of a scenario: the simulated robot camera (intrinsics, mount, image effects)."""

from __future__ import annotations

from pydantic import Field

from robot_runtime.config.base import Section


class CameraSpec(Section):
    width: int = Field(640, ge=64, le=4096, description="Image width [px]")
    height: int = Field(480, ge=48, le=4096, description="Image height [px]")
    hfov_deg: float = Field(58.0, gt=10, lt=170, description="Horizontal field of view [deg]")
    mount_height_m: float = Field(1.0, gt=0.1, le=3.0, description="Optical centre height [m]")
    pitch_deg: float = Field(
        0.0, ge=-30, le=30, description="Upward tilt of the optical axis [deg]"
    )
    fps: float = Field(10.0, gt=0, le=60, description="Frame rate [frames/s]")
    max_range_m: float = Field(30.0, gt=1, le=100, description="People farther are not drawn [m]")
    jpeg_quality: int = Field(85, ge=10, le=100, description="JPEG quality of served frames")
    noise_sigma: float = Field(3.0, ge=0, le=50, description="Sensor noise std-dev [8-bit levels]")
    motion_blur: bool = Field(True, description="Blur horizontally while the robot turns")
    lens_blur_px: float = Field(
        0.7, ge=0, le=5, description="Blur of the lens and the demosaicing: Gaussian sigma [px]"
    )
    exposure_spread: float = Field(
        0.15, ge=0, le=1, description="Per-robot exposure variation (relative gain spread)"
    )
    white_balance_spread: float = Field(
        0.06, ge=0, le=0.5, description="Per-robot white-balance variation (per-channel gain)"
    )
