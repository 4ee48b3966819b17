"""``[embedder]``: sentence embeddings (all-MiniLM-L6-v2 on onnxruntime)."""

from __future__ import annotations

from pydantic import Field

from robot_runtime.config.base import Section


class EmbedderConfig(Section):
    model: str = Field(
        "int8", min_length=1, description="'int8' (packaged) or a path to a MiniLM ONNX file"
    )
    threads: int = Field(1, ge=1, le=16, description="onnxruntime intra-op threads")
    batch_size: int = Field(16, ge=1, le=256, description="Sentences per inference")
    max_tokens: int = Field(128, ge=8, le=512, description="Token cap per sentence [tokens]")
