"""What a real robot camera does to a clean render: lens and turning blur, vignetting, exposure,
noise.

Per robot, exposure gain and white balance are drawn once from the spreads in ``CameraSpec``
(deterministic in ``(seed, robot id)``) and folded with the lens vignetting into one per-robot
gain image, so together they cost one saturating ``cv2.multiply``. Sensor noise comes from a few
noise tiles computed at start; each frame adds a window of one of them chosen by hashing
``(seed, robot, step)``, so no random numbers are generated per frame and replays are bit-exact.
JPEG compression is :meth:`hil.render.renderer.RenderedFrame.jpeg`.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from hil.render.camera_spec import CameraSpec

EXPOSURE_S = 0.02  # shutter time, for turning blur [s]
NOISE_TILES = 4
NOISE_MARGIN = 32  # noise tiles are this much larger than the image, for random windows [px]
MAX_ROBOTS_CACHED = 32  # bound of the per-robot gain-image cache (~1 MB each at 640x480)
GAIN_SCALE = 160.0  # a gain image value of 160 means x1; 255 allows gains up to x1.59


class CameraEffects:
    """Applies optics, motion blur, exposure/white balance, vignetting and sensor noise."""

    def __init__(self, spec: CameraSpec, seed: int) -> None:
        self.spec = spec
        self.seed = seed
        self.focal_px = (spec.width / 2.0) / math.tan(math.radians(spec.hfov_deg) / 2.0)
        rng = np.random.default_rng([seed, 0x4E015E])
        shape = (spec.height + NOISE_MARGIN, spec.width + NOISE_MARGIN, 3)
        self.noise_up: list[np.ndarray] = []
        self.noise_down: list[np.ndarray] = []
        for _ in range(NOISE_TILES):
            noise = rng.normal(0.0, spec.noise_sigma, size=shape)
            self.noise_up.append(np.clip(noise, 0, 255).round().astype(np.uint8))
            self.noise_down.append(np.clip(-noise, 0, 255).round().astype(np.uint8))
        self.vignette = _vignette(spec.width, spec.height)
        self._gains: dict[int, np.ndarray] = {}

    def gain_image(self, robot_id: int) -> np.ndarray:
        """The robot's (H, W, 3) uint8 gain image (``GAIN_SCALE`` = x1): vignette, exposure, WB."""
        gains = self._gains.get(robot_id)
        if gains is None:
            if len(self._gains) >= MAX_ROBOTS_CACHED:
                self._gains.clear()
            channel_gains = robot_gains(self.spec, self.seed, robot_id)
            gains = np.clip(self.vignette[:, :, None] * channel_gains[None, None, :] * GAIN_SCALE,
                            0, 255).round().astype(np.uint8)
            self._gains[robot_id] = gains
        return gains

    def apply(self, image: np.ndarray, robot_id: int, step: int, turn_rate: float) -> None:
        """Apply every effect to ``image`` (H, W, 3) uint8 BGR in place.

        Args:
            turn_rate: the robot's yaw rate [rad/s]; it smears the image horizontally.
        """
        spec = self.spec
        if spec.lens_blur_px > 0:  # no real lens and sensor give a pixel-sharp edge
            cv2.GaussianBlur(image, (0, 0), spec.lens_blur_px, dst=image)
        if spec.motion_blur:
            length = int(round(abs(turn_rate) * EXPOSURE_S * self.focal_px))
            if length >= 2:
                cv2.blur(image, (length, 1), dst=image)
        cv2.multiply(image, self.gain_image(robot_id), dst=image, scale=1 / GAIN_SCALE)
        if spec.noise_sigma > 0:
            key = (self.seed * 1_000_003 + robot_id * 7_919 + step * 104_729) & 0x7FFFFFFF
            tile = key % NOISE_TILES
            dx = (key >> 3) % NOISE_MARGIN
            dy = (key >> 9) % NOISE_MARGIN
            window = np.s_[dy : dy + spec.height, dx : dx + spec.width]
            cv2.add(image, self.noise_up[tile][window], dst=image)
            cv2.subtract(image, self.noise_down[tile][window], dst=image)


def robot_gains(spec: CameraSpec, seed: int, robot_id: int) -> np.ndarray:
    """Per-channel (B, G, R) gains of one robot's camera: exposure x white balance, shape (3,)."""
    rng = np.random.default_rng([seed, robot_id, 0xCA3E7A])
    exposure = float(np.clip(1.0 + spec.exposure_spread * rng.standard_normal(), 0.6, 1.4))
    balance = np.clip(1.0 + spec.white_balance_spread * rng.standard_normal(3), 0.75, 1.25)
    return np.minimum(exposure * balance, 255.0 / GAIN_SCALE)


def _vignette(width: int, height: int) -> np.ndarray:
    """(H, W) float gain: smooth fall-off to ~0.8 in the corners."""
    ys, xs = np.mgrid[0:height, 0:width].astype(np.float64)
    r2 = ((xs - width / 2) ** 2 + (ys - height / 2) ** 2) / ((width / 2) ** 2 + (height / 2) ** 2)
    return 1.0 - 0.2 * r2
