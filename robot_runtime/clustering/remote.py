"""Clusters from elsewhere: a peer's cluster (swarm exchange) and the store's records at start.

Clients of the engine's :class:`~robot_runtime.clustering.table.ClusterTable`, called by
:class:`robot_runtime.clustering.engine.ClusterEngine`, which they reach only through the small
:class:`~robot_runtime.clustering.host.Host` protocol, so this module does not import the
engine. Pure: numpy and the standard library.
"""

from __future__ import annotations

import logging
import re
from collections import deque
from collections.abc import Iterable, Mapping, Sequence

import numpy as np

from robot_runtime.clustering.host import Host
from robot_runtime.clustering.notes import merge_note, threshold_text
from robot_runtime.clustering.similarity import normalize
from robot_runtime.clustering.state import (
    Assignment,
    AssignmentReason,
    ClusterState,
    Update,
)
from tdsp_core.errors import InputError
from tdsp_core.types import MERGE_NOTES_KEPT, ClusterRecord, Description, MergeRecord, Observation
from tdsp_core.votes import add_votes, merge_survivor

logger = logging.getLogger(__name__)


def _descriptions(members: Sequence[Observation]) -> list[Description]:
    return [Description(o.text, o.attributes, o.confidence, source="observation",
                        slot_confidence=o.slot_confidence) for o in members]


def state_from_record(
    record: ClusterRecord, members: Sequence[Observation], recent: int,
    centroid_dim: int | None = None,
) -> ClusterState:
    """A cluster state from a record and (some of) its members.

    Votes and counts come from the record (the store keeps counts for evicted observations); the
    centroid is the mean of the given members' embeddings, or if none the summary embedding (text
    modes, ``centroid_dim`` None) or a zero vector of ``centroid_dim`` (visual mode: it matches
    nothing until a member joins).
    """
    summary_embedding = normalize(np.asarray(record.embedding, dtype=np.float32).reshape(-1))
    if members:
        centroid_sum = np.sum([normalize(o.embedding) for o in members], axis=0).astype(np.float64)
        weight = float(len(members))
    elif centroid_dim is not None:
        centroid_sum = np.zeros(centroid_dim, dtype=np.float64)
        weight = 0.0
    else:
        centroid_sum = summary_embedding.astype(np.float64)
        weight = 1.0
    return ClusterState(
        cluster_id=record.cluster_id,
        summary=record.summary,
        summary_embedding=summary_embedding,
        votes={k: dict(v) for k, v in record.attribute_votes.items()},
        centroid_sum=centroid_sum,
        centroid_weight=weight,
        member_count=max(record.member_count, len(members)),
        first_seen=record.first_seen,
        last_seen=record.last_seen,
        robots=set(record.robots) | {o.origin for o in members},
        recent=deque(_descriptions(members), maxlen=recent),
        revision=record.revision,
        notes=deque(record.merge_notes, maxlen=MERGE_NOTES_KEPT),
    )


def centroid_dim_for(
    engine: Host, members: Iterable[Observation]
) -> int | None:
    """The centroid size a cluster without members gets: ``None`` in text modes (the summary
    embedding stands in), else the index's visual size or the first member's.

    Raises:
        InputError: visual mode and no visual embedding seen yet to size it.
    """
    if engine.policy.text_centroids:
        return None
    if engine.table.index.centroid_dim:
        return engine.table.index.centroid_dim
    for obs in members:
        return int(np.asarray(obs.embedding).size)
    raise InputError("visual clustering: a cluster without member observations arrived before "
                     "any visual embedding fixed the size of the centroids")


def _add_members(
    engine: Host, state: ClusterState, members: Sequence[Observation]
) -> None:
    for obs in members:
        if engine.table.seen(obs.obs_id):
            continue
        engine.table.mark_seen(obs.obs_id, state.cluster_id)
        add_votes(state.votes, obs.attributes, obs.confidence, obs.slot_confidence)
        state.centroid_sum = state.centroid_sum + normalize(obs.embedding)
        state.centroid_weight += 1.0
        state.member_count += 1
        state.first_seen = min(state.first_seen, obs.t)
        state.last_seen = max(state.last_seen, obs.t)
        state.robots.add(obs.origin)
        state.recent.append(Description(obs.text, obs.attributes, obs.confidence, "observation",
                                        slot_confidence=obs.slot_confidence))
    state.revision += 1


def _note_frames(engine: Host, members: Sequence[Observation]) -> None:
    """Cannot-links from the peer's frames: tracks one robot saw in the same frame are different
    people, also when they arrive as different clusters (before any merge is decided)."""
    for obs in members:
        engine.table.tracks.note_frame(obs.origin, obs.frame, obs.track_id)
    engine.table.forget_evicted_tracks()


def _register_tracks(
    engine: Host, state: ClusterState, members: Sequence[Observation]
) -> None:
    table = engine.table
    for obs in members:
        table.attach_track((obs.origin, obs.track_id), state)
    table.forget_evicted_tracks()


def _best_local(
    engine: Host, remote: ClusterState, members: Sequence[Observation],
    fresh: Sequence[Observation],
) -> tuple[str | None, float | None, str]:
    """``(local cluster the remote one merges with or None, deciding score, why)``.

    A fresh member's track already held here links the clusters. Otherwise the best local
    cluster not cannot-linked to any member's track wins when its score reaches the policy's
    ``remote_threshold`` and leads the next best by ``remote_margin``: a swarm offers each
    cluster many candidates, and a near tie between two of them is no evidence for either.
    """
    table, index, policy = engine.table, engine.table.index, engine.policy
    for obs in fresh:
        local = table.live(table.tracks.cluster_of((obs.origin, obs.track_id)))
        if local is not None:
            return local.cluster_id, None, f"shares track {obs.origin}/{obs.track_id}"
    rows = index.live_rows()
    if rows.size == 0:
        return None, None, ""
    embedding = remote.centroid() if policy.matches_by_centroid else remote.summary_embedding
    encoded = engine.encode_votes(remote.votes)
    scores = policy.scores(index, rows, embedding, encoded)
    if policy.constrained:
        banned: set[str] = set()
        for key in {(obs.origin, obs.track_id) for obs in members}:
            banned |= table.tracks.linked_clusters(key)
        for cluster in banned:
            if cluster in index:
                scores[np.searchsorted(rows, index.row(cluster))] = -np.inf
    best = int(np.argmax(scores))  # O(n): this runs for every cluster a peer sends
    runner_up = -np.inf
    if policy.remote_margin > 0 and scores.size > 1:
        runner_up = float(np.max(np.delete(scores, best)))
    if scores[best] < policy.remote_threshold or scores[best] - runner_up < policy.remote_margin:
        return None, None, ""
    row = int(rows[best])
    why = threshold_text(policy.score_parts(index, row, embedding, encoded),
                         policy.remote_threshold)
    if policy.remote_margin > 0:
        lead = scores[best] - runner_up
        why += (f", lead {lead:.2f} >= {policy.remote_margin:.2f}" if np.isfinite(lead)
                else ", no other candidate")
    return index.ids[row], float(scores[best]), why


def fold_remote(
    engine: Host, cluster: ClusterRecord, members: Sequence[Observation], now: float
) -> Assignment:
    """See :meth:`ClusterEngine.merge_remote`."""
    table = engine.table
    if engine.policy.constrained:  # only constrained policies read cannot-links
        _note_frames(engine, members)
    held = table.live(cluster.cluster_id)
    if held is not None:
        _add_members(engine, held, members)
        held.robots |= set(cluster.robots)
        _register_tracks(engine, held, members)
        table.mark_dirty(held.cluster_id, now)
        table.reindex(held)
        return Assignment(held.cluster_id, False, "known", None, (held.record(),))
    fresh = [o for o in members if not table.seen(o.obs_id)]
    dim = None if fresh else centroid_dim_for(engine, members)
    remote = state_from_record(cluster, fresh, engine.config.recent_descriptions, dim)
    for obs in fresh:
        table.mark_seen(obs.obs_id)
    local_id, score, why = _best_local(engine, remote, members, fresh)
    merges: tuple[MergeRecord, ...] = ()
    reason: AssignmentReason
    if local_id is None:
        table.put(remote)
        survivor, created, reason = remote, True, "new"
    else:
        local = table[local_id]
        note = merge_note(f"swarm cluster {remote.cluster_id} and {local_id} merged",
                          *engine.space.explain(remote.votes, local.votes), why)
        if remote.cluster_id < local_id:  # the smaller id survives, on every robot
            merge = engine.absorb(remote, local, now, note)  # frees local's row first
            table.put(remote)
            survivor, created = remote, True
        else:  # absorbed on arrival: never held on its own
            merge = engine.absorb(local, remote, now, note)
            survivor, created = local, False
        merges = (merge,) if merge is not None else ()
        reason = "matched"
    _register_tracks(engine, survivor, fresh)
    for obs in fresh:
        table.mark_seen(obs.obs_id, survivor.cluster_id)
    table.mark_dirty(survivor.cluster_id, now)
    table.reindex(survivor)
    return Assignment(survivor.cluster_id, created, reason, score, (survivor.record(),), merges)


def apply_remote_merge(engine: Host, merge: MergeRecord, now: float) -> Update:
    """See :meth:`ClusterEngine.apply_merge`."""
    table = engine.table
    absorbed_root, into_root = table.resolve(merge.absorbed), table.resolve(merge.into)
    if absorbed_root == into_root:
        return Update()
    survivor_id, victim_id = merge_survivor(merge.absorbed, absorbed_root, into_root)
    victim = table.get(victim_id)
    survivor = table.get(survivor_id)
    if victim is None:
        table.alias(victim_id, survivor_id)
        return Update()
    decided = f"merge decided by {merge.origin} ({merge.absorbed} into {merge.into})"
    if survivor is not None and (why := _refusal(engine, victim, survivor)):
        logger.info("%s: kept apart here, %s", decided, why)
        return Update(kept_apart=(merge,))
    if survivor is None:  # the survivor is unknown here: the victim's state takes its id
        table.rename(victim, survivor_id)
        victim.note(f"{victim_id} renamed {survivor_id}: {decided}")
        return Update(changed=(victim.record(),))
    note = merge_note(f"{victim_id} merged", *engine.space.explain(victim.votes, survivor.votes),
                      decided)
    table.fold(survivor, victim, now, note)
    return Update(changed=(survivor.record(),))


def _refusal(engine: Host, victim: ClusterState, survivor: ClusterState) -> str:
    """Why this robot's own evidence refuses to merge two clusters it holds ("" if it does not):
    a peer's error would otherwise spread to every robot it meets. Only constrained policies
    (hybrid) check; the paper and visual rules apply every peer's merge."""
    policy = engine.policy
    if not policy.constrained:
        return ""
    if engine.table.tracks.linked(victim.tracks, survivor.tracks):
        return "a track of each was seen in one frame"
    index = engine.table.index
    parts = policy.pair_parts(index, index.row(victim.cluster_id), index.row(survivor.cluster_id))
    threshold = engine.config.peer_merge_threshold
    if parts.total < threshold:
        return f"{parts.text()} < {threshold:.2f}"
    return ""


def load_records(
    engine: Host,
    clusters: Sequence[ClusterRecord],
    members: Mapping[str, Sequence[Observation]],
) -> None:
    """See :meth:`ClusterEngine.load`."""
    table = engine.table
    pattern = re.compile(rf"^{re.escape(engine.robot_id)}:c(\d+)$")
    all_members = (obs for kept in members.values() for obs in kept)
    try:
        dim = centroid_dim_for(engine, all_members)
    except InputError:  # visual mode, no member held at all: a cluster is known by its members
        logger.warning("visual clustering: no member observations in the store, %d clusters "
                       "not loaded", len(clusters))
        return
    for record in sorted(clusters, key=lambda r: r.last_seen):
        kept = sorted(members.get(record.cluster_id, ()), key=lambda o: o.t)
        state = state_from_record(record, kept, engine.config.recent_descriptions,
                                  None if kept else dim)
        table.put(state)
        for obs in kept:
            table.attach_track((obs.origin, obs.track_id), state)
            table.mark_seen(obs.obs_id, state.cluster_id)
        match = pattern.match(record.cluster_id)
        if match:
            engine.cluster_seq = max(engine.cluster_seq, int(match.group(1)))
    table.forget_evicted_tracks()
