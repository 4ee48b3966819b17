"""``[visual]``: the visual-embedding baseline (``ve-sp``): which crop embedder, and its threads."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from robot_runtime.config.base import Section


class VisualConfig(Section):
    model: Literal["reid", "histogram"] = Field(
        "reid", description="'reid' (the packaged int8 CNN) or 'histogram' (HSV colour floor)"
    )
    threads: int = Field(1, ge=1, le=16, description="onnxruntime intra-op threads")
    model_path: str = Field(
        "", description="Path to a re-id ONNX file instead of the packaged one ('': packaged)"
    )
    batch_size: int = Field(16, ge=1, le=256, description="Crops per inference [crops]")
