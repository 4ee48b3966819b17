"""The consolidation plan: best pairs first, cannot-links hold, average linkage stops chains."""

from __future__ import annotations

import numpy as np

from robot_runtime.clustering.consolidate import plan_merges


def sym(pairs: dict[tuple[int, int], float], n: int) -> np.ndarray:
    scores = np.zeros((n, n), dtype=np.float32)
    for (a, b), value in pairs.items():
        scores[a, b] = scores[b, a] = value
    return scores


def test_merges_similar_pairs() -> None:
    scores = sym({(0, 1): 0.9, (2, 3): 0.8, (0, 2): 0.1}, 4)
    assert plan_merges(scores, [], threshold=0.5) == [[0, 1], [2, 3]]


def test_cannot_link_blocks_a_merge_even_through_a_third_cluster() -> None:
    # 0~1 and 1~2 are strong, but 0 and 2 were seen together: they must stay apart.
    scores = sym({(0, 1): 0.95, (1, 2): 0.9, (0, 2): 0.9}, 3)
    groups = plan_merges(scores, [(0, 2)], threshold=0.5)
    assert groups == [[0, 1]]


def test_average_linkage_stops_a_chain() -> None:
    scores = sym({(0, 1): 0.9, (1, 2): 0.85, (0, 2): -0.5}, 3)
    assert plan_merges(scores, [], threshold=0.5) == [[0, 1]]


def test_nothing_above_threshold() -> None:
    assert plan_merges(sym({(0, 1): 0.2}, 2), [], threshold=0.5) == []
    assert plan_merges(np.zeros((1, 1)), [], threshold=0.5) == []
