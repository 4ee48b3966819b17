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
from robot_runtime.clustering.paper import PaperPolicy
from robot_runtime.config.clustering import ClusteringConfig


class VisualPolicy(PaperPolicy):
    """Cosine against cluster centroids of visual member embeddings ``(D_c,)``, one threshold."""

    name = "visual"
    matches_by_centroid = True
    text_centroids = False
    #: Summaries never decide membership here, so they use the summary section's debounce.
    summary_debounce_s: float | None = None
    cosine_label = "visual cosine"

    def __init__(self, config: ClusteringConfig) -> None:
        super().__init__(config)
        self.threshold = config.visual_threshold

    def _vectors(self, index: ClusterIndex) -> np.ndarray:
        """``(rows, D_c)`` the clusters' visual centroids."""
        return index.centroid
