"""``[summary]``: member descriptions -> a cluster's representative description."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from robot_runtime.config.base import Section
from robot_runtime.config.describer import OpenAIBackendConfig


class SummaryConfig(Section):
    name: Literal["consensus", "openai"] = Field("consensus", description="Summarizer backend")
    debounce_s: float = Field(
        2.0, ge=0, le=600, description="Wait after a membership change before regenerating [s]"
    )
    max_members: int = Field(8, ge=1, le=64, description="Descriptions sent to an LLM summarizer")
    openai: OpenAIBackendConfig = OpenAIBackendConfig(model="qwen3-4b")
