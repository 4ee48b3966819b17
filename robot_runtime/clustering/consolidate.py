"""The consolidation plan: which cluster fragments to merge, under cannot-link constraints.

Greedy average-linkage agglomeration over a precomputed score matrix: candidate pairs above the
threshold are visited best first; two groups merge when no cannot-link pair joins them and the
mean score over all their cross pairs is still above the threshold (so a chain A~B~C does not pull
in a C that is unlike A). Pure: numpy and the standard library; unit-tested without an engine.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np


def plan_merges(
    scores: np.ndarray,
    cannot_link: Iterable[tuple[int, int]],
    threshold: float,
    max_candidates: int = 200_000,
) -> list[list[int]]:
    """Groups of row indices to merge (each of size >= 2, indices ascending, disjoint).

    Args:
        scores: ``(n, n)`` symmetric pairwise similarity.
        cannot_link: index pairs that must never end in the same group.
        threshold: minimum pair score and minimum average linkage of a merge.
        max_candidates: bound on the candidate pairs considered (best first).
    """
    n = int(scores.shape[0])
    if n < 2:
        return []
    upper = np.triu(scores >= threshold, k=1)
    rows, cols = np.nonzero(upper)
    if rows.size == 0:
        return []
    order = np.argsort(-scores[rows, cols], kind="stable")[:max_candidates]
    group_of = list(range(n))
    members: dict[int, list[int]] = {i: [i] for i in range(n)}
    forbidden: dict[int, set[int]] = {}
    for a, b in cannot_link:
        if a != b:
            forbidden.setdefault(a, set()).add(b)
            forbidden.setdefault(b, set()).add(a)
    for k in order:
        ga, gb = group_of[int(rows[k])], group_of[int(cols[k])]
        if ga == gb:
            continue
        left, right = members[ga], members[gb]
        banned = forbidden.get(ga, set())
        if any(j in banned for j in right):
            continue
        if float(scores[np.ix_(left, right)].mean()) < threshold:
            continue
        keep, drop = (ga, gb) if len(left) >= len(right) else (gb, ga)
        members[keep].extend(members.pop(drop))
        for i in members[keep]:
            group_of[i] = keep
        merged_ban = forbidden.pop(keep, set()) | forbidden.pop(drop, set())
        if merged_ban:
            forbidden[keep] = merged_ban
    return [sorted(group) for group in members.values() if len(group) > 1]
