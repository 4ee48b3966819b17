"""Re-identification ranking metrics: CMC and mAP as torchreid's ``eval_market1501`` computes them.

Each query has a ranked gallery (best first) and a boolean ``relevant`` per gallery entry. For a
query with at least one relevant entry: ``cmc[k] = 1`` when a relevant entry is within the first
``k + 1``; ``AP = mean over relevant entries at rank r (1-based) of (relevant within the first r) /
r``. Queries without any relevant entry are skipped and counted. CMC values at ranks beyond a
query's gallery length repeat its last value (1 for a valid query), where torchreid instead
truncates ``max_rank`` to the gallery size. Pure numpy.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

CMC_RANKS: tuple[int, ...] = (1, 5, 10, 20)


@dataclass(frozen=True, slots=True)
class RankingResult:
    """CMC at :data:`CMC_RANKS` and mAP over the valid queries, with the query counts."""

    cmc: dict[str, float] | None  # None when no query was valid (nothing to rank)
    mean_ap: float | None
    queries: int  # valid queries: the denominators
    skipped: int  # queries without any relevant gallery entry


def average_precision(relevant_sorted: np.ndarray) -> float:
    """AP of one ranked list (``(G,)`` bool, best first); 0 when nothing is relevant."""
    hits = np.asarray(relevant_sorted, dtype=np.float64)
    count = hits.sum()
    if count == 0:
        return 0.0
    precision_at = np.cumsum(hits) / np.arange(1, hits.size + 1)
    return float((precision_at * hits).sum() / count)


def cmc_curve(relevant_sorted: np.ndarray, max_rank: int = max(CMC_RANKS)) -> np.ndarray:
    """``(max_rank,)`` 0/1 curve: a relevant entry within the first k+1 (padded with the last)."""
    hits = np.asarray(relevant_sorted, dtype=bool)[:max_rank]
    curve = (np.cumsum(hits) > 0).astype(np.float64)
    if curve.size < max_rank:
        last = curve[-1] if curve.size else 0.0
        curve = np.concatenate([curve, np.full(max_rank - curve.size, last)])
    return curve


def rank_queries(ranked_relevance: Sequence[np.ndarray],
                 ranks: Sequence[int] = CMC_RANKS) -> RankingResult:
    """CMC and mAP over queries, each given as its gallery's relevance in ranked order.

    Args:
        ranked_relevance: per query, ``(G_q,)`` bool, gallery sorted best first.
        ranks: 1-based CMC ranks to report.
    """
    max_rank = max(ranks)
    curves, aps = [], []
    skipped = 0
    for relevant in ranked_relevance:
        if not np.any(relevant):
            skipped += 1
            continue
        curves.append(cmc_curve(relevant, max_rank))
        aps.append(average_precision(relevant))
    if not curves:  # undefined, not zero: a robot that saw nobody is left out of the mean
        return RankingResult(None, None, 0, skipped)
    mean_curve = np.mean(curves, axis=0)
    return RankingResult({str(r): float(mean_curve[r - 1]) for r in ranks}, float(np.mean(aps)),
                         len(curves), skipped)


def order_by_distance(distances: np.ndarray) -> np.ndarray:
    """Gallery indices, nearest first; ties keep gallery order (stable sort)."""
    return np.argsort(distances, kind="stable")
