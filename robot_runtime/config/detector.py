"""``[detector]``: the ONNX person detector."""

from __future__ import annotations

from typing import Literal

from pydantic import Field, field_validator

from robot_runtime.config.base import Section


class DetectorConfig(Section):
    """The default (``model`` int8 at ``input_size``) is what `tdsp detect`, `make demo` and the
    HIL run; :data:`DEFAULT_MODEL` / :data:`DEFAULT_INPUT_SIZE` name it for other modules."""

    model: str = Field(
        "int8",
        min_length=1,
        description="'int8' (prepared by `tdsp models prepare`), 'fp32', or a path to an "
        "ultralytics YOLOv8/11 ONNX export",
    )
    input_size: Literal[320, 480, 640] = Field(
        480, description="Long side of the letterboxed input [px]; the short side is padded to "
        "a multiple of 32 (a 640x480 frame at 480 is a 480x384 input)"
    )
    frame_size: tuple[int, int] = Field(
        (640, 480), description="(width, height) of the camera's frames [px]: the detector is "
        "built and warmed up for them before READY (other sizes build on first sight)"
    )
    threads: int = Field(1, ge=1, le=16, description="onnxruntime intra-op threads")
    score_threshold: float = Field(
        0.2, ge=0.0, le=1.0, description="Minimum class score kept before NMS (0.2: chosen on "
        "tuning seeds with `tdsp hil render-quality --score-threshold`, docs/results.md)"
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

    @field_validator("frame_size")
    @classmethod
    def _positive_frame(cls, size: tuple[int, int]) -> tuple[int, int]:
        if not all(16 <= side <= 8192 for side in size):
            raise ValueError("each side must be 16..8192 px")
        return size


#: The default detector, as the HIL and the command line take it.
DEFAULT_MODEL: str = DetectorConfig.model_fields["model"].default
DEFAULT_INPUT_SIZE: int = DetectorConfig.model_fields["input_size"].default
