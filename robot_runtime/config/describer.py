"""``[describer]``: crop -> sentence + attributes."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from robot_runtime.config.base import Section


class OpenAIBackendConfig(Section):
    base_url: str = Field(
        "http://127.0.0.1:8080/v1", min_length=1, description="OpenAI-compatible API root [URL]"
    )
    model: str = Field("qwen2.5-vl-3b-instruct", min_length=1, description="Served model name")
    api_key_env: str = Field(
        "TDSP_OPENAI_API_KEY", description="Environment variable holding the API key (optional)"
    )
    timeout_s: float = Field(10.0, gt=0, le=300, description="Per-request timeout [s]")
    concurrency: int = Field(1, ge=1, le=16, description="Requests in flight")
    max_tokens: int = Field(96, ge=8, le=4096, description="Reply length cap [tokens]")
    jpeg_quality: int = Field(85, ge=30, le=100, description="JPEG quality of the sent crop")
    max_image_side: int = Field(
        448, ge=32, le=2048, description="Crops are downscaled to fit this side before sending [px]"
    )
    temperature: float = Field(0.0, ge=0.0, le=2.0, description="Sampling temperature")
    response_format: Literal["json_schema", "text"] = Field(
        "json_schema", description="Ask for the slots as JSON (response_format json_schema; a "
        "server that refuses it is asked for a sentence), or for a sentence")
    prompt: str = Field(
        "Describe this person's visible appearance in one sentence: presentation, hair, upper "
        "garment type and colour, lower garment type and colour, shoes, accessories.",
        min_length=1,
        description="Instruction sent with each crop",
    )


class DescriberConfig(Section):
    name: Literal["attributes", "openai"] = Field("attributes", description="Describer backend")
    phrasing: Literal["canonical", "varied"] = Field(
        "canonical", description="'varied' words the same attributes differently per view"
    )
    seed: int = Field(0, ge=0, description="Seed of the varied phrasing")
    pose: Literal["blazepose", "none"] = Field(
        "none", description="'blazepose': body parts from BlazePose keypoints + mask (LiteRT; "
        "better on real people, not yet on the HIL's renderer, +30 ms a crop), or 'none': fixed "
        "bands of a standing full-body box (no model)")
    min_slot_confidence: float = Field(
        0.5, ge=0.0, le=1.0, description="Slots less confident than this are not stated [0, 1]")
    openai: OpenAIBackendConfig = OpenAIBackendConfig()
