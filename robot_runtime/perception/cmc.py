"""Camera-motion compensation (CMC) by sparse optical flow: an OpenCV adapter.

A turning robot moves every person in the image by the same global motion; the tracker's
constant-velocity prediction does not know that. :class:`SparseFlowCMC` estimates the 2x3
similarity between consecutive frames (BoT-SORT's ``sparseOptFlow`` GMC): Shi-Tomasi corners on a
downscaled grey frame, capped at ``max_corners`` so the cost is bounded, tracked with pyramidal
Lucas-Kanade, and a RANSAC fit of a partial affine (rotation, uniform scale, translation).
Corners inside people boxes are masked out, since people move on their own. The result feeds
``Tracker.update(..., warp=...)``.

A robot turning in place shifts the whole scene further than the flow finds on its own: at
0.8 rad/s and 2.5 frames/s a 58 deg camera sees the scene move ~190 px between frames, and on
rendered HIL runs the fit then failed on 86 % of turning frames and fell back to the identity.
The robot knows how far it turned (its base's odometry), so :meth:`SparseFlowCMC.estimate`
takes the shift that yaw change predicts (:func:`yaw_shift`): the flow starts there; when that
fit fails, the flow alone is tried (odometry that lags a frame predicts a turn that has just
ended), and when both fail that pure translation stands in for the identity.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np

from robot_runtime.config.tracker import TrackerConfig
from tdsp_core.errors import InputError

logger = logging.getLogger(__name__)

#: Fewer tracked corners than this and the estimate is not trusted (identity is returned).
MIN_INLIERS = 8
#: A yaw change larger than this between two frames is an odometry reset, not a turn [rad].
MAX_YAW_STEP = math.radians(60.0)


@dataclass(slots=True)
class CMCStats:
    """Counters since the estimator started."""

    frames: int = 0
    estimated: int = 0
    fallbacks: int = 0  # frames where too few corners or no fit gave the identity
    predicted: int = 0  # frames where the fit failed and the odometry's shift stood in


def yaw_shift(yaw_change: float, width: int, hfov_deg: float) -> float | None:
    """The horizontal image shift [px] of the scene when the camera turns by ``yaw_change``.

    Pinhole camera on a base turning about its vertical axis: ``f tan(yaw_change)`` with
    ``f = (width / 2) / tan(hfov / 2)``; turning left (counter-clockwise, positive) moves the
    scene right (positive). ``None`` for a change over :data:`MAX_YAW_STEP` (a reset).
    """
    if not math.isfinite(yaw_change) or abs(yaw_change) > MAX_YAW_STEP:
        return None
    focal = (width / 2.0) / math.tan(math.radians(hfov_deg) / 2.0)
    return focal * math.tan(yaw_change)


def identity() -> np.ndarray:
    """The ``(2, 3)`` affine of a still camera."""
    return np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])


class SparseFlowCMC:
    """Frame-to-frame camera motion from sparse optical flow.

    Args:
        max_corners: cap on corners detected per frame (bounds the per-frame cost).
        downscale: the frame is shrunk by this integer factor before anything else.
    """

    def __init__(self, max_corners: int = 200, downscale: int = 2) -> None:
        if max_corners < MIN_INLIERS or downscale < 1:
            raise InputError(
                f"CMC: need max_corners >= {MIN_INLIERS} and downscale >= 1, "
                f"got {max_corners} and {downscale}"
            )
        self.max_corners = max_corners
        self.downscale = downscale
        self.stats = CMCStats()
        self._previous: np.ndarray | None = None  # previous downscaled grey frame
        self._corners: np.ndarray | None = None  # (K, 1, 2) float32 corners of that frame

    @classmethod
    def from_config(cls, config: TrackerConfig) -> SparseFlowCMC:
        return cls(config.cmc_max_corners, config.cmc_downscale)

    def estimate(
        self, image: np.ndarray, people: Sequence[tuple[float, float, float, float]] = (),
        shift: float | None = None,
    ) -> np.ndarray:
        """The affine mapping the previous frame's pixels to this frame's.

        Args:
            image: ``(H, W, 3)`` BGR uint8 (or ``(H, W)`` grey) frame.
            people: boxes ``(x1, y1, x2, y2)`` [px] of this frame's people, masked out of the
                corners kept for the next frame.
            shift: the horizontal shift of the scene since the previous frame that the base's
                yaw change predicts (:func:`yaw_shift`) [px], or ``None``: the flow starts
                from it (then from no motion), and it stands in when both fits fail.

        Returns:
            ``(2, 3)`` float64 affine: the identity on the first frame; when no fit is found,
            the translation by ``shift`` if given, else the identity.
        """
        grey = self._prepare(image)
        self.stats.frames += 1
        if shift is not None and not math.isfinite(shift):
            shift = None
        warp = identity()
        if self._previous is not None:
            fitted = None
            if self._corners is not None and len(self._corners):
                fitted = self._fit(self._previous, grey, self._corners, shift)
                if fitted is None and shift is not None:  # odometry may lag: the flow alone
                    fitted = self._fit(self._previous, grey, self._corners)
            if fitted is not None:
                warp = fitted
                self.stats.estimated += 1
            elif shift is not None:
                warp[0, 2] = shift
                self.stats.predicted += 1
            else:
                self.stats.fallbacks += 1
        self._previous = grey
        self._corners = self._detect(grey, people)
        return warp

    def _prepare(self, image: np.ndarray) -> np.ndarray:
        if not isinstance(image, np.ndarray) or image.ndim not in (2, 3) or image.size == 0:
            raise InputError(f"CMC: expected an (H, W, 3) or (H, W) image, got {image!r:.80}")
        grey = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY) if image.ndim == 3 else image
        if self.downscale > 1:
            height, width = grey.shape
            grey = cv2.resize(
                grey, (width // self.downscale, height // self.downscale),
                interpolation=cv2.INTER_AREA,
            )
        if self._previous is not None and grey.shape != self._previous.shape:
            self._previous = None  # the resolution changed: start over
        return grey

    def _detect(
        self, grey: np.ndarray, people: Sequence[tuple[float, float, float, float]]
    ) -> np.ndarray | None:
        """Corners of the static scene (image border and people boxes masked)."""
        height, width = grey.shape
        mask = np.zeros_like(grey)
        mask[int(0.02 * height):int(0.98 * height), int(0.02 * width):int(0.98 * width)] = 255
        for x1, y1, x2, y2 in people:
            left, top = max(0, int(x1 / self.downscale)), max(0, int(y1 / self.downscale))
            mask[top:int(y2 / self.downscale) + 1, left:int(x2 / self.downscale) + 1] = 0
        return cv2.goodFeaturesToTrack(
            grey, maxCorners=self.max_corners, qualityLevel=0.01, minDistance=3,
            blockSize=3, mask=mask,
        )

    def _fit(
        self, previous: np.ndarray, grey: np.ndarray, corners: np.ndarray,
        shift: float | None = None,
    ) -> np.ndarray | None:
        guess, flags = None, 0
        if shift is not None:  # start every corner where the odometry says it went
            guess = corners.copy()
            guess[:, :, 0] += shift / self.downscale
            flags = cv2.OPTFLOW_USE_INITIAL_FLOW
        moved, status, _ = cv2.calcOpticalFlowPyrLK(
            previous, grey, corners, guess, flags=flags  # type: ignore[arg-type]
        )
        if moved is None or status is None:
            return None
        good = status.reshape(-1).astype(bool)
        if int(good.sum()) < MIN_INLIERS:
            return None
        affine, inliers = cv2.estimateAffinePartial2D(
            corners[good], moved[good], method=cv2.RANSAC, ransacReprojThreshold=1.0
        )
        if affine is None or inliers is None or int(inliers.sum()) < MIN_INLIERS:
            return None
        affine = affine.astype(np.float64)
        affine[:, 2] *= self.downscale  # translation back to full-resolution pixels
        return affine
