"""Paper mode: the published rule, kept as the baseline TD-SP must beat.

A new track's description embedding is compared (cosine) with every cluster's representative
(the embedding of its summary sentence); above ``threshold`` it joins the best, else it starts a
new cluster. An observation of a track already assigned joins that track's cluster. There are no
attribute slots, no cannot-link constraints and no consolidation; the representative is
regenerated on every membership change (no debounce).

No I/O: numpy, the standard library, and its ``[clustering]`` section (a pydantic model).
"""

from __future__ import annotations

import numpy as np

from robot_runtime.clustering.index import ClusterIndex
from robot_runtime.clustering.notes import ScoreParts
from robot_runtime.config.clustering import ClusteringConfig


class PaperPolicy:
    """Cosine against cluster representatives, one threshold.

    Subclasses compare with another matrix of the index (:meth:`_vectors`).
    """

    name = "paper"
    constrained = False
    consolidates = False
    #: A remote cluster is matched by its members' centroid (else by its summary embedding).
    matches_by_centroid = False
    #: Centroids live in the summary sentences' space: a cluster without members may use its
    #: summary embedding as centroid.
    text_centroids = True
    summary_debounce_s: float | None = 0.0  # regenerate at once
    #: What the cosine compares (named in merge explanations).
    cosine_label = "summary cosine"

    def __init__(self, config: ClusteringConfig) -> None:
        self.threshold = config.threshold
        self.consolidate_threshold = float("inf")

    def continues(self, index: ClusterIndex, row: int, score: float,
                  attributes: np.ndarray) -> bool:
        """The paper's rule knows no tracker hints: a new track joins by the threshold only."""
        return False

    @property
    def remote_threshold(self) -> float:
        """A peer's cluster merges by the same rule as a new track."""
        return self.threshold

    #: No ratio test on a peer's cluster: the published rule has none.
    remote_margin = 0.0

    def _vectors(self, index: ClusterIndex) -> np.ndarray:
        """``(rows, D)`` the vectors a new track is compared with: the representatives."""
        return index.representative

    def scores(
        self, index: ClusterIndex, rows: np.ndarray, embedding: np.ndarray, attributes: np.ndarray
    ) -> np.ndarray:
        """``(len(rows),)`` cosine of ``embedding`` ``(D,)`` with each row's vector.

        Args:
            embedding: ``(D,)`` L2-normalized, of the size of :meth:`_vectors`' rows.
            attributes: ignored (no attribute slots).

        Raises:
            ValueError: ``embedding`` is not of that size.
        """
        vectors = self._vectors(index)
        if embedding.shape[0] != vectors.shape[1]:
            raise ValueError(f"{self.name} embedding of size {embedding.shape[0]}, the clusters' "
                             f"vectors have {vectors.shape[1]}")
        return (vectors @ embedding)[rows]

    def score_parts(self, index: ClusterIndex, row: int, embedding: np.ndarray,
                    attributes: np.ndarray) -> ScoreParts:
        """The parts of :meth:`scores` for one row (for a merge explanation): the cosine."""
        return ScoreParts(float(self._vectors(index)[row] @ embedding), label=self.cosine_label)

    def pair_parts(self, index: ClusterIndex, a: int, b: int) -> ScoreParts:
        """The parts of :meth:`pairwise` for rows ``a`` and ``b``."""
        vectors = self._vectors(index)
        return ScoreParts(float(vectors[a] @ vectors[b]), label=self.cosine_label)

    def keeps_track(self, score: float) -> bool:
        """Paper mode trusts the tracker: a track never leaves its cluster."""
        return True

    def pairwise(self, index: ClusterIndex, rows: np.ndarray) -> np.ndarray:
        """``(n, n)`` cosine between the rows' vectors (diagnostics only: never merges)."""
        vectors = self._vectors(index)[rows]
        return vectors @ vectors.T
