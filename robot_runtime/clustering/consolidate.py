"""The consolidation plan: which cluster fragments to merge, under cannot-link constraints.

Greedy average-linkage agglomeration over a precomputed score matrix: candidate pairs above the
threshold are visited best first; two groups merge when no cannot-link pair joins them and the
mean score over all their cross pairs is still above the threshold (so a chain A~B~C does not pull
in a C that is unlike A). Then :func:`plan_attachments` gives each small fragment (a view or two,
too little evidence for that threshold) to the one larger cluster it clearly matches best.
Pure: numpy and the standard library; unit-tested without an engine.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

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


@dataclass(frozen=True, slots=True)
class Attachment:
    """Fragment ``index`` joins the group headed by ``head``: its best ``score`` there, and the
    best score to any other group, ``runner_up`` (``-inf`` when none)."""

    index: int
    head: int
    score: float
    runner_up: float


def plan_attachments(
    scores: np.ndarray,
    sizes: np.ndarray,
    groups: list[list[int]],
    cannot_link: Iterable[tuple[int, int]],
    threshold: float,
    margin: float,
    max_size: int,
) -> list[list[int]]:
    """``groups`` with small fragments attached to the one cluster they clearly belong to.

    A fragment of at most ``max_size`` members (one or two views: too little evidence to reach
    the merge threshold) joins the group of its best-scoring larger cluster when that score is
    at least ``threshold`` and beats the best other group by ``margin`` (a ratio test, as in
    descriptor matching); never across a cannot-link. Returns the groups (old ones extended, new
    ones of two), each sorted, disjoint.

    Args:
        scores: ``(n, n)`` symmetric pairwise similarity.
        sizes: ``(n,)`` member counts.
        groups: the merge groups already planned (:func:`plan_merges`).
        cannot_link: index pairs that must never end in the same group.
        threshold: minimum score of an attachment.
        margin: minimum lead of the best group over the second best.
        max_size: largest fragment that may be attached.
    """
    attachments = decide_attachments(scores, sizes, groups, cannot_link, threshold, margin,
                                     max_size)
    return attach(scores.shape[0], groups, attachments)


def attach(n: int, groups: list[list[int]], attachments: Iterable[Attachment]) -> list[list[int]]:
    """The merge ``groups`` of ``n`` rows extended by the ``attachments``, sorted, disjoint."""
    members = _members(n, groups)[1]
    for attachment in attachments:
        members[attachment.head].append(attachment.index)
        members.pop(attachment.index, None)
    return [sorted(group) for group in members.values() if len(group) > 1]


def _members(n: int, groups: list[list[int]]) -> tuple[list[int], dict[int, list[int]]]:
    """``(group head of each row, head -> its rows)``; each ungrouped row heads itself."""
    group_of = list(range(n))
    members: dict[int, list[int]] = {i: [i] for i in range(n)}
    for group in groups:
        head = group[0]
        for i in group:
            group_of[i] = head
            members.pop(i, None)
        members[head] = list(group)
    return group_of, members


def decide_attachments(
    scores: np.ndarray,
    sizes: np.ndarray,
    groups: list[list[int]],
    cannot_link: Iterable[tuple[int, int]],
    threshold: float,
    margin: float,
    max_size: int,
) -> list[Attachment]:
    """The attachments of :func:`plan_attachments` (same arguments), with the scores that
    decided them (for the merge explanations)."""
    n = int(scores.shape[0])
    group_of, members = _members(n, groups)
    forbidden: dict[int, set[int]] = {}
    for a, b in cannot_link:
        if a != b:
            forbidden.setdefault(a, set()).add(b)
            forbidden.setdefault(b, set()).add(a)
    head_total = {head: sum(int(sizes[m]) for m in group) for head, group in members.items()}
    total = np.array([head_total[group_of[j]] for j in range(n)])
    out: list[Attachment] = []
    for i in range(n):
        if len(members[group_of[i]]) > 1 or sizes[i] > max_size:
            continue
        best: dict[int, float] = {}
        banned = {group_of[j] for j in forbidden.get(i, ())}
        for j in np.argsort(-scores[i])[: min(n, 64)]:
            j = int(j)
            head = group_of[j]
            if j == i or head in banned or total[j] <= max_size:
                continue
            best[head] = max(best.get(head, -np.inf), float(scores[i, j]))
        if not best:
            continue
        ranked = sorted(best.items(), key=lambda item: -item[1])
        head, score = ranked[0]
        runner_up = ranked[1][1] if len(ranked) > 1 else -np.inf
        if score >= threshold and score - runner_up >= margin:
            out.append(Attachment(i, head, score, runner_up))
    return out
