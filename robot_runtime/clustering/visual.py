"""Visual mode (the ``ve-sp`` baseline): the paper's rule on visual embeddings of the crops.

An observation's embedding is the visual embedding of its crop (``pipeline.embedding =
"visual"``). An observation of a track already assigned joins that track's cluster; a new track is
compared (cosine) with each cluster's centroid (the normalized mean of its members' visual
embeddings); above ``visual_threshold`` it joins the best, else it starts a new cluster. No
attributes, no cannot-link constraints, no consolidation. The cluster's representative stays the
summary sentence's embedding, which only the text query engine uses.

Pure: numpy only.
"""

from __future__ import annotations

import numpy as np

from robot_runtime.clustering.index import ClusterIndex
from robot_runtime.config.clustering import ClusteringConfig


class VisualPolicy:
    """Cosine against cluster centroids of visual member embeddings, one threshold."""

    name = "visual"
    constrained = False
    consolidates = False
    #: Summaries never decide membership here, so they use the summary section's debounce.
    summary_debounce_s: float | None = None

    def __init__(self, config: ClusteringConfig) -> None:
        self.threshold = config.visual_threshold
        self.consolidate_threshold = float("inf")

    def scores(
        self, index: ClusterIndex, rows: np.ndarray, embedding: np.ndarray, attributes: np.ndarray
    ) -> np.ndarray:
        """``(len(rows),)`` cosine of a visual ``embedding`` ``(D_c,)`` with each row's centroid.

        Args:
            embedding: ``(D_c,)`` L2-normalized visual embedding (``D_c`` = the index's
                ``centroid_dim``).
            attributes: ignored (visual mode has no attribute slots).
        """
        if embedding.shape[0] != index.centroid_dim:
            raise ValueError(
                f"visual embedding of size {embedding.shape[0]}, the clusters' visual centroids "
                f"have {index.centroid_dim}"
            )
        return (index.centroid @ embedding)[rows]

    def keeps_track(self, score: float) -> bool:
        """As the paper: a track never leaves its cluster."""
        return True

    def pairwise(self, index: ClusterIndex, rows: np.ndarray) -> np.ndarray:
        """``(n, n)`` centroid cosine (diagnostics only: visual mode never merges locally)."""
        cent = index.centroid[rows]
        return cent @ cent.T
