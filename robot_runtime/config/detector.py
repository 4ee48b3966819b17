"""``[detector]``: the ONNX person detector."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from robot_runtime.config.base import Section


class DetectorConfig(Section):
    model: str = Field(
        "int8",
        min_length=1,
        description="'int8' (prepared by `tdsp models prepare`), 'fp32', or a path to an "
        "ultralytics YOLOv8/11 ONNX export",
    )
    input_size: Literal[320, 480, 640] = Field(
        320, description="Letterboxed input side [px] (int8 at 320: ~17 ms on one core)"
    )
    threads: int = Field(1, ge=1, le=16, description="onnxruntime intra-op threads")
    score_threshold: float = Field(
        0.25, ge=0.0, le=1.0, description="Minimum class score kept before NMS"
    )
    nms_iou: float = Field(0.6, gt=0.0, le=1.0, description="IoU above which NMS suppresses")
    person_class_ids: tuple[int, ...] = Field(
        (0, 1), min_length=1, description="Class ids that are people (Normal=0, Fall=1)"
    )
    max_detections: int = Field(100, ge=1, le=1000, description="Detections kept per frame")
    max_box_fraction: float = Field(
        0.8, gt=0.0, le=1.0,
        description="Boxes covering more of the frame area than this are dropped [fraction]: "
        "the packaged model emits a whole-frame 'Fall' box on unscaled 640x480 frames",
    )
