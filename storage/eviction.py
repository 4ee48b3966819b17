"""The store's retention policy: which observations and clusters to keep when bounds are hit.

Pure: standard library and numpy only, so the decisions are unit-tested without a database.
Two decisions:

* **Within a cluster** (:func:`diverse_subset`): when a cluster keeps more observations than its
  share, keep the one closest to the cluster representative, then repeatedly the one farthest
  (cosine) from everything kept so far (farthest-point sampling), so the kept subset spans the
  cluster's variety of views. Counts are kept elsewhere (``member_count`` never decreases).
* **Across clusters** (:func:`plan_cluster_eviction`): when the store has too many clusters or
  too many bytes, evict the stalest small clusters first: priority is staleness divided by the
  square root of the member count, so a cluster seen 100 times must be 10 times staler than a
  one-off before it goes.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, slots=True)
class ClusterUsage:
    """What the policy needs to know about one cluster (a few numbers, no embeddings).

    ``kept_bytes`` estimates the bytes of its kept observations (payload plus row overhead).
    """

    cluster_id: str
    last_seen: float  # [s since the epoch] on the shared clock (a peer's may be ahead of ours)
    member_count: int
    kept_bytes: int


@dataclass(frozen=True, slots=True)
class EvictionReport:
    """What one :meth:`storage.store.Store.enforce_bounds` call removed, and the size after it."""

    observations_trimmed: int = 0  # rows dropped from over-full clusters
    thumbnails_dropped: int = 0  # thumbnails removed from non-best observations
    clusters_evicted: int = 0
    merges_pruned: int = 0
    bytes_before: int = 0  # used database bytes (pages in use * page size)
    bytes_after: int = 0
    evicted_ids: tuple[str, ...] = ()  # the clusters evicted, so callers can forget them too


def diverse_subset(
    embeddings: np.ndarray,
    keep: int,
    anchor: np.ndarray | None = None,
    must_keep: Sequence[int] = (),
) -> list[int]:
    """Farthest-point sampling on cosine distance.

    Args:
        embeddings: ``(N, D)`` float32 rows, L2-normalized.
        keep: how many rows to keep (``>= 1``).
        anchor: ``(D,)`` representative embedding; the row nearest to it is kept first. Without
            it, the row nearest to the mean is kept first.
        must_keep: row indices kept regardless (e.g. the best thumbnail, the newest row),
            counted in ``keep``.

    Returns:
        Sorted indices of the kept rows, ``min(keep, N)`` of them (more only when the anchor row
        plus ``must_keep`` already exceed ``keep``).
    """
    count = int(embeddings.shape[0])
    if keep < 1:
        raise ValueError(f"keep: expected >= 1, got {keep}")
    if count <= keep:
        return list(range(count))
    center = anchor if anchor is not None else embeddings.mean(axis=0)
    first = int(np.argmax(embeddings @ np.asarray(center, dtype=np.float32)))
    chosen = list(dict.fromkeys([first, *(int(i) for i in must_keep if 0 <= int(i) < count)]))
    # distance of every row to its nearest chosen row (cosine distance = 1 - dot)
    nearest = np.min(1.0 - embeddings @ embeddings[chosen].T, axis=1)
    nearest[chosen] = -np.inf
    while len(chosen) < keep:
        pick = int(np.argmax(nearest))
        chosen.append(pick)
        nearest = np.minimum(nearest, 1.0 - embeddings @ embeddings[pick])
        nearest[chosen] = -np.inf
    return sorted(chosen)


def eviction_priority(usage: ClusterUsage, now: float) -> float:
    """Higher goes first: staleness [s] over sqrt(member count); ties broken by fewer members.

    A ``last_seen`` ahead of ``now`` (a peer whose clock is ahead of ours) is not stale.
    """
    staleness = max(0.0, now - usage.last_seen)
    return staleness / math.sqrt(max(1, usage.member_count))


def plan_cluster_eviction(
    clusters: Sequence[ClusterUsage],
    *,
    max_clusters: int,
    bytes_to_free: int,
    now: float,
    protect: frozenset[str] = frozenset(),
) -> list[str]:
    """Choose clusters to evict, stalest small ones first.

    Args:
        clusters: every live cluster.
        max_clusters: keep at most this many clusters.
        bytes_to_free: evict until the evicted clusters' ``kept_bytes`` sum to at least this.
        now: the shared clock now [s], from the store's injected clock. Not the newest
            ``last_seen``: that may be a peer's, and clocks differ.
        protect: cluster ids never evicted (e.g. the ones being written right now).

    Returns:
        Cluster ids to evict, in eviction order (empty when within bounds).
    """
    excess_clusters = len(clusters) - max_clusters
    if excess_clusters <= 0 and bytes_to_free <= 0:
        return []
    candidates = [c for c in clusters if c.cluster_id not in protect]
    candidates.sort(
        key=lambda c: (-eviction_priority(c, now), c.member_count, c.last_seen, c.cluster_id)
    )
    evicted: list[str] = []
    freed = 0
    for usage in candidates:
        if len(evicted) >= excess_clusters and freed >= bytes_to_free:
            break
        evicted.append(usage.cluster_id)
        freed += usage.kept_bytes
    return evicted


def pick_thumbnails(scores: Sequence[float], keep: int) -> list[int]:
    """Indices of the ``keep`` best thumbnails by score (confidence x box area), best first."""
    order = sorted(range(len(scores)), key=lambda i: (-scores[i], i))
    return order[: max(0, keep)]
