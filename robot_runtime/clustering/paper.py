"""Paper mode: the published rule, kept as the baseline TD-SP must beat.

A new track's description embedding is compared (cosine) with every cluster's representative
(the embedding of its summary sentence); above ``threshold`` it joins the best, else it starts a
new cluster. An observation of a track already assigned joins that track's cluster. There are no
attribute slots, no cannot-link constraints and no consolidation; the representative is
regenerated on every membership change (no debounce).

Pure: numpy only.
"""

from __future__ import annotations

import numpy as np

from robot_runtime.clustering.index import ClusterIndex
from robot_runtime.config.clustering import ClusteringConfig


class PaperPolicy:
    """Cosine against cluster representatives, one threshold."""

    name = "paper"
    constrained = False
    consolidates = False
    summary_debounce_s: float | None = 0.0  # regenerate at once

    def __init__(self, config: ClusteringConfig) -> None:
        self.threshold = config.threshold
        self.consolidate_threshold = float("inf")

    def scores(
        self, index: ClusterIndex, rows: np.ndarray, embedding: np.ndarray, attributes: np.ndarray
    ) -> np.ndarray:
        """``(len(rows),)`` cosine of ``embedding`` ``(D,)`` with each row's representative."""
        return (index.representative @ embedding)[rows]

    def keeps_track(self, score: float) -> bool:
        """Paper mode trusts the tracker: a track never leaves its cluster."""
        return True

    def pairwise(self, index: ClusterIndex, rows: np.ndarray) -> np.ndarray:
        """``(n, n)`` representative cosine (only used by diagnostics: paper mode never merges)."""
        reps = index.representative[rows]
        return reps @ reps.T
