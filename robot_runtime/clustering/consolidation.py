"""The consolidation pass over the engine's clusters: plan the merges, explain them, fold them.

The plan is :mod:`.consolidate`'s (average linkage, then attachment of small fragments, under
cannot-links); this module runs it on the engine's table (through the
:class:`~robot_runtime.clustering.host.Host` protocol) and gives each merge its explanation
(:mod:`.notes`): the slots the absorbed cluster shares with the survivor, their pair score, and
the rule and value that admitted it to the group. Pure: numpy and the standard library.
"""

from __future__ import annotations

import logging

import numpy as np

from robot_runtime.clustering.consolidate import (
    Attachment,
    attach,
    decide_attachments,
    plan_merges,
)
from robot_runtime.clustering.host import Host
from robot_runtime.clustering.hybrid import HybridPolicy
from robot_runtime.clustering.notes import merge_note
from robot_runtime.clustering.state import Update
from tdsp_core.types import ClusterRecord, MergeRecord

logger = logging.getLogger(__name__)


def consolidate(engine: Host, now: float) -> Update:
    """See :meth:`robot_runtime.clustering.engine.ClusterEngine.consolidate`."""
    table, policy, config = engine.table, engine.policy, engine.config
    if not policy.consolidates or len(table) < 2:
        return Update()
    index = table.index
    rows = index.live_rows()
    ids = [index.ids[int(r)] for r in rows]
    position = {cluster_id: i for i, cluster_id in enumerate(ids)}
    scores = policy.pairwise(index, rows)
    links = [(position[a], position[b]) for a, b in table.tracks.cluster_links()
             if a in position and b in position]
    merged = plan_merges(scores, links, policy.consolidate_threshold)
    attachments: list[Attachment] = []
    if config.attach_max_views > 0:
        sizes = np.array([table[c].member_count if c is not None else 0 for c in ids])
        attachments = decide_attachments(scores, sizes, merged, links, config.attach_threshold,
                                         config.attach_margin, config.attach_max_views)
        attachments = _without_clashes(engine, rows, merged, attachments)
    groups = attach(len(ids), merged, attachments)
    explain = _Explainer(engine, rows, scores, merged, attachments)
    plans = []  # explained before any fold changes the survivors' rows and votes
    for group in groups:
        survivor = min(group, key=lambda i: str(ids[i]))
        absorbed = sorted((i for i in group if i != survivor), key=lambda i: str(ids[i]))
        plans.append((survivor, [(i, explain(i, survivor)) for i in absorbed]))
    merges: list[MergeRecord] = []
    changed: list[ClusterRecord] = []
    for survivor, explained in plans:
        kept = table[str(ids[survivor])]
        for i, note in explained:
            if (merge := engine.absorb(kept, table[str(ids[i])], now, note)) is not None:
                merges.append(merge)
        changed.append(kept.record())
    if merges:
        logger.info("consolidation merged %d clusters into %d", len(merges), len(groups))
    return Update(tuple(changed), tuple(merges))


def _without_clashes(engine: Host, rows: np.ndarray, merged: list[list[int]],
                     attachments: list[Attachment]) -> list[Attachment]:
    """The attachments whose fragment has no slot clashing by more than ``attach_max_clash``
    nats with any cluster of the group it would join: a fragment's few views make its score
    small, but one confident clash ("red" against "green") is still evidence against it."""
    policy = engine.policy
    if not isinstance(policy, HybridPolicy):
        return attachments
    limit = -engine.config.attach_max_clash
    group_of = {group[0]: group for group in merged}
    kept = []
    for attachment in attachments:
        group = group_of.get(attachment.head, [attachment.head])
        fragment = int(rows[attachment.index])
        if all(policy.worst_slot(engine.table.index, fragment, int(rows[j])) >= limit
               for j in group):
            kept.append(attachment)
    return kept


class _Explainer:
    """The explanation of absorbing row position ``i`` into ``survivor`` (positions in
    ``rows``), from the plan's scores."""

    def __init__(self, engine: Host, rows: np.ndarray, scores: np.ndarray,
                 merged: list[list[int]], attachments: list[Attachment]) -> None:
        self._engine = engine
        self._rows = rows
        self._scores = scores
        self._group_of = {i: group for group in merged for i in group}
        self._attached = {a.index: a for a in attachments}

    def __call__(self, i: int, survivor: int) -> str:
        engine = self._engine
        index = engine.table.index
        name, kept = index.ids[int(self._rows[i])], index.ids[int(self._rows[survivor])]
        gone, held = engine.table[str(name)], engine.table[str(kept)]
        parts = engine.policy.pair_parts(index, int(self._rows[i]), int(self._rows[survivor]))
        return merge_note(f"{name} merged", *engine.space.explain(gone.votes, held.votes),
                          f"{parts.text()}; {self._rule(i, survivor)}")

    def _rule(self, i: int, survivor: int) -> str:
        """The rule and value that put ``i`` in the survivor's group: its own attachment, its
        linkage in a merge group, or (a lone cluster) the attachment of the survivor to it."""
        attachment = self._attached.get(i)
        if attachment is None and i not in self._group_of:
            attachment = self._attached.get(survivor)
        if attachment is not None:
            config = self._engine.config
            fragment = self._engine.table.index.ids[int(self._rows[attachment.index])]
            lead = attachment.score - attachment.runner_up
            ratio = (f"lead {lead:.2f} >= {config.attach_margin:.2f}" if np.isfinite(lead)
                     else "no other candidate")
            return (f"fragment {fragment} attached: best score {attachment.score:.2f} >= "
                    f"{config.attach_threshold:.2f}, {ratio}")
        group = self._group_of.get(i, [i, survivor])
        linkage = float(self._scores[i, [j for j in group if j != i]].mean())
        return (f"consolidation: mean score to its group of {len(group)} {linkage:.2f} >= "
                f"{self._engine.policy.consolidate_threshold:.2f}")
