"""The tracking stage of the pipeline: camera-motion compensation, colour cue and tracker.

:class:`TrackingStage` wires what ``[tracker]`` asks for around the pure
:class:`~robot_runtime.perception.tracking.Tracker`: the OpenCV sparse-flow CMC when
``cmc = "sparse"`` and the colour embedding when ``appearance = true``. The daemon's pipeline
and ``tdsp track`` both use it, so they track the same way.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence

import numpy as np

from robot_runtime.config.tracker import TrackerConfig
from robot_runtime.perception.cmc import SparseFlowCMC, yaw_shift
from robot_runtime.perception.tracking import Tracker, color_embeddings
from tdsp_core.types import Detection, Frame, TrackedBox


class TrackingStage:
    """Frames and their detections in, tracks out.

    Args:
        config: the ``[tracker]`` section.
        fps: camera frame rate [frames/s].
        ids: optional track id source (see :class:`Tracker`).
        hfov_deg: the camera's horizontal field of view (``camera.hfov_deg``) [deg].
    """

    def __init__(self, config: TrackerConfig, fps: float, ids: Iterator[int] | None = None,
                 hfov_deg: float = 60.0) -> None:
        self.config = config
        self.hfov_deg = hfov_deg
        self.tracker = Tracker(config, fps, ids)
        self.cmc = SparseFlowCMC.from_config(config) if config.cmc == "sparse" else None
        self._last_yaw: float | None = None

    def step(self, frame: Frame, detections: Sequence[Detection], yaw: float | None = None
             ) -> list[TrackedBox]:
        """Track one frame.

        Args:
            frame: the camera frame (``t`` is its capture time).
            detections: the detector's people in that frame.
            yaw: the base's odometry heading when the frame came [rad], or ``None`` (no base,
                or no odometry yet); with ``cmc_odometry`` its change since the last frame
                predicts the scene's shift.

        Returns:
            The confirmed tracks matched in this frame (see :meth:`Tracker.update`).
        """
        boxes = [d.box for d in detections]
        warp = None
        if self.cmc is not None:
            warp = self.cmc.estimate(frame.image, boxes, self._predicted_shift(frame, yaw))
        features = None
        if self.config.appearance and detections:
            features = color_embeddings(frame.image, np.array(boxes, dtype=np.float32))
        return self.tracker.update(detections, frame.t, warp=warp, features=features)

    def _predicted_shift(self, frame: Frame, yaw: float | None) -> float | None:
        last, self._last_yaw = self._last_yaw, yaw
        if not self.config.cmc_odometry or yaw is None or last is None:
            return None
        change = math.remainder(yaw - last, math.tau)
        return yaw_shift(change, int(frame.image.shape[1]), self.hfov_deg)
