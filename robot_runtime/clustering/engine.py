"""The clustering engine: observations in, cluster decisions out. Pure (no SQLite inside).

The engine holds a bounded in-memory picture of the clusters (vectors in a row-pooled
:class:`ClusterIndex`, per-cluster votes/centroid/recent descriptions) and returns every decision
as records for the store to persist: :class:`Assignment` for one observation or one remote
cluster, :class:`Update` for a periodic :meth:`ClusterEngine.tick` (debounced summaries and
consolidation merges); both are defined in :mod:`robot_runtime.clustering.state`. The scoring
rule is a policy (paper, visual or hybrid) chosen by ``clustering.mode``.

Survivor rule for every merge (local consolidation or swarm exchange): the cluster with the
smaller id absorbs the other, so two robots deciding the same merge agree on its direction.
"""

from __future__ import annotations

import logging
from collections import deque
from collections.abc import Callable, Mapping, Sequence

import numpy as np

from robot_runtime.clustering.consolidation import consolidate
from robot_runtime.clustering.evidence import SlotEvidence
from robot_runtime.clustering.hybrid import HybridPolicy
from robot_runtime.clustering.notes import merge_note, threshold_text
from robot_runtime.clustering.paper import PaperPolicy
from robot_runtime.clustering.remote import apply_remote_merge, fold_remote, load_records
from robot_runtime.clustering.similarity import AttributeSpace, normalize
from robot_runtime.clustering.state import (
    Assignment,
    AssignmentReason,
    ClusterState,
    TrackKey,
    Update,
)
from robot_runtime.clustering.table import ClusterTable
from robot_runtime.clustering.visual import VisualPolicy
from robot_runtime.config.clustering import ClusteringConfig
from robot_runtime.ports import Summarizer
from tdsp_core.errors import InputError
from tdsp_core.types import ClusterRecord, Description, MergeRecord, Observation
from tdsp_core.votes import Votes, add_votes, votes_of

logger = logging.getLogger(__name__)

__all__ = ["Assignment", "ClusterEngine", "Update"]

Embed = Callable[[list[str]], np.ndarray]

#: Summaries regenerated per tick at most (bounds a tick's time with an LLM summarizer).
SUMMARIES_PER_TICK = 32


def _description(obs: Observation) -> Description:
    return Description(obs.text, obs.attributes, obs.confidence, source="observation",
                       slot_confidence=obs.slot_confidence)


class ClusterEngine:
    """Online clustering of one robot's (and its peers') observations.

    Args:
        config: the ``[clustering]`` section.
        robot_id: this robot; cluster ids are ``"<robot_id>:c<seq>"``.
        embed: sentence embedder, ``list[str] -> (n, D)`` float32 L2-normalized.
        summarizer: member descriptions -> representative sentence.
        summary_debounce_s: wait after a membership change before regenerating a summary [s]
            (paper mode always regenerates at once).
        next_seq: per-origin event counter shared with the store (``Store.next_seq``) for
            merge records; an internal counter when ``None``.
    """

    def __init__(
        self,
        config: ClusteringConfig,
        robot_id: str,
        embed: Embed,
        summarizer: Summarizer,
        summary_debounce_s: float = 2.0,
        next_seq: Callable[[], int] | None = None,
    ) -> None:
        self.config = config
        self.robot_id = robot_id
        self._embed = embed
        self._summarizer = summarizer
        self.space = AttributeSpace(conflict_penalty=config.conflict_penalty)
        #: Learned slot evidence (hybrid mode with ``evidence = "learned"``), else None.
        self.evidence = (
            SlotEvidence(self.space, config.evidence_prior, max_tracks=config.max_tracks)
            if config.mode == "hybrid" and config.evidence == "learned" else None
        )
        self.policy: PaperPolicy | HybridPolicy | VisualPolicy = (
            PaperPolicy(config) if config.mode == "paper"
            else VisualPolicy(config) if config.mode == "visual"
            else HybridPolicy(config, self.space, self.evidence)
        )
        debounce = self.policy.summary_debounce_s
        self.summary_debounce_s = summary_debounce_s if debounce is None else debounce
        #: The one owner of the clusters, their index rows, tracks, aliases (local assignment here,
        #: remote merging and restore in :mod:`.remote` are its clients).
        self.table = ClusterTable(self.space.dim, config.max_clusters, config.max_tracks,
                                  config.max_links_per_track, self.encode_votes)
        self.cluster_seq = 0
        self._event_seq = 0
        self._next_seq = next_seq
        self._last_consolidation: float | None = None

    # ---------------------------------------------------------------- queries of the state
    def __len__(self) -> int:
        return len(self.table)

    def records(self) -> list[ClusterRecord]:
        """Every live cluster's record."""
        return self.table.records()

    def record(self, cluster_id: str) -> ClusterRecord | None:
        state = self.table.live(cluster_id)
        return state.record() if state else None

    def resolve(self, cluster_id: str) -> str:
        """Follow absorbed-cluster aliases to the live id (bounded chain)."""
        return self.table.resolve(cluster_id)

    def embedding_dims(self) -> tuple[int, int]:
        """``(summary embedding size, observation embedding size)``, 0 before any cluster.

        Equal in the text modes; visual mode pairs 384-D summaries with 128-D crop embeddings.
        """
        index = self.table.index
        return int(index.representative.shape[1]), index.centroid_dim

    def stats(self) -> dict[str, int]:
        return {**self.table.stats(),
                **(self.evidence.stats() if self.evidence is not None else {})}

    # ---------------------------------------------------------------- observations
    def assign(
        self, obs: Observation, co_visible_tracks: frozenset[int] = frozenset(),
        predecessor: int | None = None,
    ) -> Assignment:
        """Put one observation in a cluster.

        Debounced summaries are regenerated in :meth:`tick`, not here, so a slow LLM summarizer
        never delays an assignment (paper mode regenerates the joined cluster's at once).

        Args:
            obs: the new observation (embedding ``(D,)`` L2-normalized).
            co_visible_tracks: other track ids of the same robot seen in the same frame; they
                are different people (cannot-link), used in hybrid mode.
            predecessor: the track of the same robot that this one probably continues (the
                tracker's hint): a new track joins its cluster above ``continue_threshold``
                when no cluster reaches the matching threshold (hybrid mode).
        """
        embedding = self._check_embedding(obs.embedding)
        table = self.table
        if table.seen(obs.obs_id):
            cluster = table.seen_in(obs.obs_id) or table.tracks.cluster_of(
                (obs.origin, obs.track_id)
            )
            return Assignment(self.resolve(cluster or ""), False, "duplicate", None, ())
        key: TrackKey = (obs.origin, obs.track_id)
        for other in co_visible_tracks:
            if other != obs.track_id:
                table.tracks.link(key, (obs.origin, other))
        attributes = self.encode_votes(votes_of(obs.attributes, obs.confidence,
                                                obs.slot_confidence))
        if self.evidence is not None:
            self.evidence.observe(key, attributes,
                                  [(obs.origin, t) for t in co_visible_tracks if t != obs.track_id])
        changed: list[ClusterRecord] = []
        entry = table.tracks.entry(key)
        before = None if predecessor is None else table.tracks.cluster_of((obs.origin, predecessor))
        cluster_id, reason, score = self._choose(key, entry.cluster_id, embedding, attributes,
                                                 before)
        created = cluster_id is None
        if cluster_id is None:
            cluster_id = self._create(obs, embedding)
        else:
            if reason in ("matched", "continued"):  # a new track joins another: explain why
                table[cluster_id].note(self._join_note(key, obs, cluster_id, embedding, attributes,
                                                       predecessor if reason == "continued"
                                                       else None))
            self._join(table[cluster_id], obs, embedding)
        state = table[cluster_id]
        table.attach_track(key, state)
        table.mark_seen(obs.obs_id, cluster_id)
        table.forget_evicted_tracks()
        if self.summary_debounce_s <= 0:
            changed.extend(self._refresh_due(obs.t))
        changed = [r for r in changed if r.cluster_id != cluster_id]
        changed.append(state.record())
        return Assignment(
            cluster_id, created, reason if not created else "new", score, tuple(changed)
        )

    def _check_embedding(self, embedding: np.ndarray) -> np.ndarray:
        vector = np.asarray(embedding, dtype=np.float32).reshape(-1)
        if vector.size == 0 or not np.all(np.isfinite(vector)):
            raise InputError(
                f"observation embedding must be finite and non-empty, got {vector.shape}"
            )
        return normalize(vector)

    def _choose(
        self,
        key: TrackKey,
        track_cluster: str | None,
        embedding: np.ndarray,
        attributes: np.ndarray,
        predecessor_cluster: str | None = None,
    ) -> tuple[str | None, AssignmentReason, float | None]:
        """``(cluster id or None for a new one, reason, deciding score)``; a new track whose
        ``predecessor_cluster`` holds the track it continues joins it at the lower
        ``continue_threshold`` when no cluster reaches the matching threshold."""
        index = self.table.index
        if track_cluster is not None:
            track_cluster = self.resolve(track_cluster)
        if track_cluster is not None and track_cluster in self.table:
            row = np.array([index.row(track_cluster)])
            score = float(self.policy.scores(index, row, embedding, attributes)[0])
            if self.policy.keeps_track(score):
                return track_cluster, "track", score
            logger.debug("track %s leaves %s (score %.2f)", key, track_cluster, score)
            self.table.detach_track(key, track_cluster)
        rows = index.live_rows()
        if rows.size == 0:
            return None, "new", None
        scores = self.policy.scores(index, rows, embedding, attributes)
        if self.policy.constrained:
            for cluster in self.table.tracks.linked_clusters(key):
                if cluster in index:
                    scores[np.searchsorted(rows, index.row(cluster))] = -np.inf
        best = int(np.argmax(scores))
        if scores[best] >= self.policy.threshold:
            return index.ids[int(rows[best])], "matched", float(scores[best])
        if predecessor_cluster is not None and track_cluster is None:
            before = self.resolve(predecessor_cluster)
            if before in index:
                at = index.row(before)
                score = float(scores[np.searchsorted(rows, at)])
                if self.policy.continues(index, at, score, attributes):
                    return before, "continued", score
        return None, "new", float(scores[best]) if np.isfinite(scores[best]) else None

    def _join_note(self, key: TrackKey, obs: Observation, cluster_id: str, embedding: np.ndarray,
                   attributes: np.ndarray, continued: int | None = None) -> str:
        votes = votes_of(obs.attributes, obs.confidence, obs.slot_confidence)
        parts = self.policy.score_parts(self.table.index, self.table.index.row(cluster_id),
                                        embedding, attributes)
        what, threshold = f"track {key[0]}/{key[1]} joined", self.policy.threshold
        if continued is not None:  # the tracker's hint, on weaker description evidence
            what = f"track {key[0]}/{key[1]} continued track {key[0]}/{continued}"
            threshold = self.config.continue_threshold
        return merge_note(what, *self.space.explain(votes, self.table[cluster_id].votes),
                          threshold_text(parts, threshold))

    def _create(self, obs: Observation, embedding: np.ndarray) -> str:
        self.cluster_seq += 1
        cluster_id = f"{self.robot_id}:c{self.cluster_seq}"
        recent: deque[Description] = deque(
            [_description(obs)], maxlen=self.config.recent_descriptions
        )
        summary = self._summarizer.summarize(list(recent))
        state = ClusterState(
            cluster_id=cluster_id,
            summary=summary,
            summary_embedding=self._embed_one(summary),
            votes=votes_of(obs.attributes, obs.confidence, obs.slot_confidence),
            centroid_sum=embedding.astype(np.float64),
            centroid_weight=1.0,
            member_count=1,
            first_seen=obs.t,
            last_seen=obs.t,
            robots={obs.origin},
            recent=recent,
        )
        self.table.put(state)
        return cluster_id

    def _join(self, state: ClusterState, obs: Observation, embedding: np.ndarray) -> None:
        add_votes(state.votes, obs.attributes, obs.confidence, obs.slot_confidence)
        state.centroid_sum = state.centroid_sum + embedding
        state.centroid_weight += 1.0
        state.member_count += 1
        state.first_seen = min(state.first_seen, obs.t)
        state.last_seen = max(state.last_seen, obs.t)
        state.robots.add(obs.origin)
        state.recent.append(_description(obs))
        state.revision += 1
        self.table.mark_dirty(state.cluster_id, obs.t)
        self.table.reindex(state)

    def encode_votes(self, votes: Votes) -> np.ndarray:
        """Votes as the policy compares them (slots scaled by their vote mass when the
        evidence is learned, so an unsure slot of one view weighs less)."""
        return self.space.encode(votes, weighted=self.evidence is not None)

    def _embed_one(self, text: str) -> np.ndarray:
        vectors = np.asarray(self._embed([text]), dtype=np.float32)
        return normalize(vectors.reshape(-1))

    def rebase(self, step_s: float) -> None:
        """Move every time held by ``step_s`` [s] (the shared clock stepped; see
        :meth:`storage.store.Store.rebase`): first/last seen, pending summaries, consolidation."""
        self.table.rebase(step_s)
        if self._last_consolidation is not None:
            self._last_consolidation += step_s

    def drop(self, cluster_id: str) -> None:
        """Forget a cluster (e.g. evicted by the store)."""
        self.table.drop(cluster_id)

    # ---------------------------------------------------------------- summaries
    def _refresh_due(self, now: float, force: bool = False) -> list[ClusterRecord]:
        due = self.table.take_due(now, -np.inf if force else self.summary_debounce_s,
                                  None if force else SUMMARIES_PER_TICK)
        out = []
        for state in due:
            summary = self._summarizer.summarize(list(state.recent))
            if summary != state.summary:
                state.summary = summary
                state.summary_embedding = self._embed_one(summary)
                state.revision += 1
                self.table.reindex(state)
            out.append(state.record())
        return out

    def flush(self, now: float) -> list[ClusterRecord]:
        """Regenerate every pending summary now (e.g. before shutdown)."""
        return self._refresh_due(now, force=True)

    def tick(self, now: float) -> Update:
        """Periodic work: debounced summaries, and consolidation every ``consolidate_every_s``."""
        changed = self._refresh_due(now)
        merges: list[MergeRecord] = []
        period = self.config.consolidate_every_s
        if self.policy.consolidates and period > 0:
            if self._last_consolidation is None:
                self._last_consolidation = now
            elif now - self._last_consolidation >= period:
                self._last_consolidation = now
                update = self.consolidate(now)
                merges.extend(update.merges)
                ids = {r.cluster_id for r in update.changed}
                changed = [r for r in changed if r.cluster_id not in ids] + list(update.changed)
        return Update(tuple(changed), tuple(merges))

    # ---------------------------------------------------------------- merges
    def consolidate(self, now: float) -> Update:
        """Merge fragments whose combined score exceeds ``consolidate_threshold``.

        Cannot-link constraints hold across the merge. Returns the merge records (absorbed ->
        survivor, survivor = smaller id) and the survivors' records, each merge explained in
        the survivor's ``merge_notes``. Paper mode: no-op.
        """
        return consolidate(self, now)

    def absorb(self, survivor: ClusterState, absorbed: ClusterState, now: float,
               note: str = "") -> MergeRecord | None:
        """Fold ``absorbed`` into ``survivor`` (``note``: why, kept with the survivor) and
        return this robot's merge record of it; None when they are one cluster already."""
        if not self.table.fold(survivor, absorbed, now, note):
            return None
        return MergeRecord(absorbed.cluster_id, survivor.cluster_id, now, self.robot_id,
                           self._seq())

    def _seq(self) -> int:
        if self._next_seq is not None:
            return self._next_seq()
        self._event_seq += 1
        return self._event_seq

    # ---------------------------------------------------------------- swarm and restart
    def merge_remote(
        self, cluster: ClusterRecord, members: Sequence[Observation], now: float
    ) -> Assignment:
        """Fold a peer's cluster (and its member observations not yet held) into local state.

        Same similarity and cannot-link rules as :meth:`assign`: a member track already in a
        local cluster links it there; otherwise the best local cluster above the threshold
        absorbs it (or is absorbed, when the remote id is smaller); otherwise it is kept as a
        cluster of its own under its remote id. Idempotent for already-seen observations.
        """
        return fold_remote(self, cluster, members, now)

    def apply_merge(self, merge: MergeRecord, now: float) -> Update:
        """Apply a peer's merge record to the in-memory state, as the store applies it.

        Survivor choice mirrors ``storage.merging.apply_merge``: ``into``'s live cluster, unless
        ``absorbed`` was already merged elsewhere, in which case the smaller live id survives
        (so robots converge on the same id). Returns the survivor's record to persist (after the
        merge record itself); nothing when both already are one cluster here.
        """
        return apply_remote_merge(self, merge, now)

    def load(
        self, clusters: Sequence[ClusterRecord], members: Mapping[str, Sequence[Observation]]
    ) -> None:
        """Rebuild state from the store at start (records plus their kept observations)."""
        load_records(self, clusters, members)
