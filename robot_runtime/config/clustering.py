"""``[clustering]``: descriptions -> identities."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from robot_runtime.config.base import Section


class ClusteringConfig(Section):
    mode: Literal["hybrid", "paper"] = Field(
        "hybrid", description="'hybrid' (default, TD-SP) or 'paper' (cosine threshold only)"
    )
    threshold: float = Field(
        0.75, ge=-1, le=1, description="Similarity above which a description joins a cluster"
    )
    consolidate_every_s: float = Field(
        30.0, ge=0, le=3600, description="Period of the fragment-merging pass (0: off) [s]"
    )
