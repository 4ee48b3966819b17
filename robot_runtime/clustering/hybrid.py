"""Hybrid mode (TD-SP default): embedding cosine plus slot-wise attribute agreement.

``score = cos(description, cluster centroid) + attribute_weight * agreement``, where the centroid
is the normalized mean of the members' description embeddings (robust to one odd paraphrase,
unlike the paper's single summary sentence) and ``agreement`` is either
the learned, confusion-aware log-likelihood ratio of :mod:`robot_runtime.clustering.evidence`
(``clustering.evidence = "learned"``: a value pair the describer often confuses costs little, a
confident clash much) or the fixed rule of
:meth:`robot_runtime.clustering.similarity.AttributeSpace.agreement` (unknown slots neutral, a
conflicting colour strong evidence against). Cannot-link constraints and consolidation are applied
by the engine because this policy sets ``constrained`` and ``consolidates``.

Pure: numpy only.
"""

from __future__ import annotations

import numpy as np

from robot_runtime.clustering.evidence import SlotEvidence
from robot_runtime.clustering.index import ClusterIndex
from robot_runtime.clustering.notes import ScoreParts
from robot_runtime.clustering.similarity import AttributeSpace
from robot_runtime.config.clustering import ClusteringConfig


class HybridPolicy:
    """Cosine to the centroid plus weighted attribute agreement, with constraints."""

    name = "hybrid"
    constrained = True
    consolidates = True
    matches_by_centroid = True
    text_centroids = True
    summary_debounce_s: float | None = None  # use the summary section's debounce

    def __init__(self, config: ClusteringConfig, space: AttributeSpace,
                 evidence: SlotEvidence | None = None) -> None:
        self.threshold = config.hybrid_threshold
        #: A new track the tracker says continues an earlier one joins that track's cluster
        #: above this (:meth:`robot_runtime.clustering.engine.ClusterEngine.assign`).
        self.continue_threshold = config.continue_threshold
        self.max_clash = config.attach_max_clash
        #: A peer's cluster merges with a local one above this, leading the next best by
        #: ``remote_margin`` (see :func:`robot_runtime.clustering.remote.fold_remote`).
        self.remote_threshold = config.remote_threshold
        self.remote_margin = config.remote_margin
        self.consolidate_threshold = config.consolidate_threshold
        self.attribute_weight = config.attribute_weight
        self.track_break_score = config.track_break_score
        self.space = space
        #: Learned slot evidence (``clustering.evidence = "learned"``); None: the fixed rule.
        self.evidence = evidence

    def _agreement(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        if self.evidence is not None:
            return self.evidence.agreement(a, b)
        return self.space.agreement(a, b)

    def scores(
        self, index: ClusterIndex, rows: np.ndarray, embedding: np.ndarray, attributes: np.ndarray
    ) -> np.ndarray:
        """``(len(rows),)`` combined score of one description against the given cluster rows.

        Args:
            embedding: ``(D,)`` L2-normalized description embedding.
            attributes: ``(AttributeSpace.dim,)`` encoded description attributes.
        """
        # Score every allocated row (no gather copy of the matrices), then pick the live ones.
        cos = index.centroid @ embedding
        agree = self._agreement(attributes, index.attributes)[0]
        return (cos + self.attribute_weight * agree)[rows]

    def score_parts(self, index: ClusterIndex, row: int, embedding: np.ndarray,
                    attributes: np.ndarray) -> ScoreParts:
        """The parts of :meth:`scores` for one row (for a merge explanation)."""
        agreement = self._agreement(attributes, index.attributes[row])[0, 0]
        return self._parts(float(index.centroid[row] @ embedding), float(agreement))

    def pair_parts(self, index: ClusterIndex, a: int, b: int) -> ScoreParts:
        """The parts of :meth:`pairwise` for rows ``a`` and ``b``."""
        agreement = self._agreement(index.attributes[a], index.attributes[b])[0, 0]
        return self._parts(float(index.centroid[a] @ index.centroid[b]), float(agreement))

    def _parts(self, cosine: float, agreement: float) -> ScoreParts:
        return ScoreParts(cosine, agreement, self.attribute_weight, "cosine",
                          "evidence" if self.evidence is not None else "agreement")

    def worst_slot(self, index: ClusterIndex, a: int, b: int) -> float:
        """The hardest single-slot clash between rows ``a`` and ``b`` (learned evidence, nats;
        0: none). The fixed rule has no per-slot likelihood: 0 there."""
        if self.evidence is None:
            return 0.0
        return self.evidence.worst_slot(index.attributes[a], index.attributes[b])

    def continues(self, index: ClusterIndex, row: int, score: float,
                  attributes: np.ndarray) -> bool:
        """A new track the tracker says continues the track of cluster ``row`` may join it:
        its ``score`` there reaches ``continue_threshold`` and none of its slots clashes with
        the cluster by more than ``attach_max_clash`` nats (learned evidence)."""
        if score < self.continue_threshold:
            return False
        return self.evidence is None or (
            self.evidence.worst_slot(attributes, index.attributes[row]) >= -self.max_clash)

    def keeps_track(self, score: float) -> bool:
        """A track whose new description contradicts its cluster this much leaves it (ID switch)."""
        return score >= self.track_break_score

    def pairwise(self, index: ClusterIndex, rows: np.ndarray) -> np.ndarray:
        """``(n, n)`` combined score between clusters (for consolidation)."""
        cent = index.centroid[rows]
        attrs = index.attributes[rows]
        agree = self._agreement(attrs, attrs)
        return cent @ cent.T + self.attribute_weight * agree
