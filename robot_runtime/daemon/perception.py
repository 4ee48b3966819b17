"""The camera-side stages: detect, track, choose key frames. Cheap enough for every frame.

:class:`FramePerception` owns the detector, the tracking stage
(:class:`~robot_runtime.perception.tracking_stage.TrackingStage`: the same wiring of camera-motion
compensation, colour cue and tracker that ``tdsp track`` runs) and the key-frame selector. Each
crop it hands on carries what the identity stage needs of the camera side: the other tracks of its
frame (cannot-links: two tracks in one frame of one camera are two people) and the tracker's
continuation hint, taken when the crop was cut, so the identity thread reads no camera-side state.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import asdict

from robot_runtime.config.keyframes import KeyframesConfig
from robot_runtime.config.tracker import TrackerConfig
from robot_runtime.daemon.status import DaemonStatus
from robot_runtime.perception.keyframes import Crop, KeyframeSelector
from robot_runtime.perception.tracking_stage import TrackingStage
from robot_runtime.ports import Detector
from tdsp_core.types import Frame, TrackedBox


class FramePerception:
    """Detection, tracking and key-frame choice of one camera.

    Args:
        tracker: the ``[tracker]`` section.
        keyframes: the ``[keyframes]`` section.
        detector: the person detector.
        fps: the camera's frame rate [frames/s].
        status: where timings and counts go.
        hfov_deg: the camera's horizontal field of view [deg].
        yaw: the base's odometry heading now [rad] (``None`` while unknown), read once per
            frame for the tracker's camera-motion compensation; ``None``: no base.
    """

    def __init__(self, tracker: TrackerConfig, keyframes: KeyframesConfig, detector: Detector,
                 fps: float, status: DaemonStatus, hfov_deg: float = 60.0,
                 yaw: Callable[[], float | None] | None = None) -> None:
        self._detector = detector
        self._tracking = TrackingStage(tracker, fps, hfov_deg=hfov_deg)
        self._yaw = yaw
        self.keyframes = KeyframeSelector(keyframes)
        self._status = status

    def process(self, frame: Frame) -> list[TrackedBox]:
        """Detect and track people in one frame and offer the views to the key-frame selector."""
        start = time.perf_counter()
        detections = self._detector.detect(frame.image)
        detected = time.perf_counter()
        tracks = self._tracking.step(frame, detections,
                                     self._yaw() if self._yaw is not None else None)
        self.keyframes.offer(frame, tracks)
        done = time.perf_counter()
        self._status.time("detect", detected - start)
        self._status.time("track", done - detected)
        self._status.count("frames_processed")
        self._status.count("detections", len(detections))
        return tracks

    def take_crop(self, timeout: float = 0.0) -> Crop | None:
        """The next crop for the describer, waiting up to ``timeout`` [s] for one to be queued."""
        return self.keyframes.take(timeout)

    def stats(self) -> dict[str, object]:
        tracker = self._tracking.tracker
        return {"tracks_live": tracker.live_track_count(),
                "tracker": asdict(tracker.stats),
                "keyframes": asdict(self.keyframes.snapshot())}
