"""The pure retention policy: diverse subsets and stalest-small-first eviction, no database."""

from __future__ import annotations

import numpy as np
import pytest

from storage.eviction import (
    ClusterUsage,
    diverse_subset,
    eviction_priority,
    pick_thumbnails,
    plan_cluster_eviction,
)


def _normalize(rows: np.ndarray) -> np.ndarray:
    return (rows / np.linalg.norm(rows, axis=1, keepdims=True)).astype(np.float32)


def test_diverse_subset_covers_every_mode() -> None:
    # 4 tight groups of 25 views each: keeping 4 must keep one view of each group
    rng = np.random.default_rng(1)
    centers = np.eye(8, dtype=np.float32)[:4]
    rows = _normalize(np.repeat(centers, 25, axis=0) + 0.01 * rng.normal(size=(100, 8)))
    kept = diverse_subset(rows, keep=4)
    assert sorted({i // 25 for i in kept}) == [0, 1, 2, 3]


def test_diverse_subset_starts_at_the_representative() -> None:
    rows = _normalize(np.array([[1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 0]], dtype=np.float32))
    anchor = np.array([0.0, 0.0, 1.0], dtype=np.float32)
    assert 2 in diverse_subset(rows, keep=1, anchor=anchor)
    assert diverse_subset(rows, keep=1, anchor=anchor) == [2]


def test_diverse_subset_beats_keeping_the_newest() -> None:
    # the newest 5 views are near-duplicates; FPS spreads over the whole cluster
    rng = np.random.default_rng(2)
    spread = _normalize(rng.normal(size=(20, 16)))
    dupes = _normalize(spread[-1] + 0.001 * rng.normal(size=(5, 16)))
    rows = np.vstack([spread, dupes])
    kept = diverse_subset(rows, keep=5)
    min_pairwise = lambda idx: min(  # noqa: E731
        1 - float(rows[a] @ rows[b]) for a in idx for b in idx if a < b
    )
    assert min_pairwise(kept) > min_pairwise(list(range(20, 25))) + 0.1


@pytest.mark.parametrize(
    ("count", "keep", "must", "expected_len"),
    [(3, 5, (), 3), (10, 3, (), 3), (10, 3, (7, 8), 3), (10, 1, (7, 8), 3), (10, 10, (), 10)],
)
def test_diverse_subset_sizes(
    count: int, keep: int, must: tuple[int, ...], expected_len: int
) -> None:
    rows = _normalize(np.random.default_rng(count).normal(size=(count, 6)))
    kept = diverse_subset(rows, keep=keep, must_keep=must)
    assert len(kept) == expected_len
    assert kept == sorted(set(kept))
    assert set(must) <= set(kept) or count <= keep


def test_diverse_subset_rejects_zero() -> None:
    with pytest.raises(ValueError, match="keep"):
        diverse_subset(np.ones((3, 2), dtype=np.float32), keep=0)


def _usage(cid: str, last_seen: float, members: int, kept_bytes: int = 1000) -> ClusterUsage:
    return ClusterUsage(cid, last_seen, members, kept_bytes)


def test_within_bounds_evicts_nothing() -> None:
    usage = [_usage("a", 0, 1), _usage("b", 10, 5)]
    assert plan_cluster_eviction(usage, max_clusters=2, bytes_to_free=0, now=10) == []


def test_stalest_small_clusters_go_first() -> None:
    usage = [
        _usage("fresh-small", 99, 1),
        _usage("stale-small", 10, 1),
        _usage("stale-big", 10, 100),
        _usage("mid-small", 50, 1),
    ]
    order = plan_cluster_eviction(usage, max_clusters=1, bytes_to_free=0, now=100)
    assert order == ["stale-small", "mid-small", "stale-big"]


def test_big_clusters_survive_moderate_staleness() -> None:
    # seen 100 times, 40 s ago vs seen once, 10 s ago: the one-off goes first
    assert eviction_priority(_usage("big", 60, 100), 100) < eviction_priority(
        _usage("once", 90, 1), 100
    )


def test_byte_target_evicts_until_enough_is_freed() -> None:
    usage = [_usage(f"c{i}", float(i), 1, kept_bytes=100) for i in range(10)]
    doomed = plan_cluster_eviction(usage, max_clusters=100, bytes_to_free=250, now=10)
    assert doomed == ["c0", "c1", "c2"]


def test_protected_clusters_are_never_evicted() -> None:
    usage = [_usage("a", 0, 1), _usage("b", 1, 1), _usage("c", 2, 1)]
    doomed = plan_cluster_eviction(
        usage, max_clusters=1, bytes_to_free=0, now=5, protect=frozenset({"a"})
    )
    assert doomed == ["b", "c"]


def test_ties_are_deterministic() -> None:
    usage = [_usage(c, 0, 1) for c in ("z", "a", "m")]
    assert plan_cluster_eviction(usage, max_clusters=1, bytes_to_free=0, now=1) == ["a", "m"]


def test_pick_thumbnails() -> None:
    assert pick_thumbnails([0.1, 5.0, 3.0, 5.0], 2) == [1, 3]
    assert pick_thumbnails([1.0], 0) == []
