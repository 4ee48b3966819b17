"""In-memory cluster state and the track registry of the clustering engine (pure, bounded), and
the decisions it returns (:class:`Assignment`, :class:`Update`).

Bounds: each cluster keeps at most ``recent`` member descriptions (for its summary) and
``MERGE_NOTES_KEPT`` merge explanations; the track
registry keeps at most ``max_tracks`` tracks (least recently seen dropped) with at most
``max_links`` cannot-link partners each.
"""

from __future__ import annotations

from collections import OrderedDict, deque
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from robot_runtime.clustering.similarity import normalize
from tdsp_core.types import (
    MERGE_NOTE_CHARS,
    MERGE_NOTES_KEPT,
    ClusterRecord,
    Description,
    MergeRecord,
)
from tdsp_core.votes import Votes, merge_votes

TrackKey = tuple[str, int]  # (origin robot, track id)
#: Why an observation went where it went (see :class:`Assignment`).
AssignmentReason = Literal["track", "matched", "continued", "new", "duplicate", "known"]


@dataclass(frozen=True, slots=True)
class Assignment:
    """Where one observation (or remote cluster) went, and the records to persist.

    ``reason``: ``"track"`` (its track's cluster), ``"matched"`` (best cluster above threshold),
    ``"new"``, ``"duplicate"`` (already seen: nothing changed, ``cluster_id`` is where it went,
    ``""`` if no longer known), ``"known"`` (remote cluster already held).
    """

    cluster_id: str
    created: bool
    reason: AssignmentReason
    score: float | None
    changed: tuple[ClusterRecord, ...]
    merges: tuple[MergeRecord, ...] = ()


@dataclass(frozen=True, slots=True)
class Update:
    """Records changed by a periodic pass (refreshed summaries, consolidation merges), or by a
    peer's merge record; ``kept_apart``: peers' merge records this robot's own evidence refused
    (recorded and passed on, not applied)."""

    changed: tuple[ClusterRecord, ...] = ()
    merges: tuple[MergeRecord, ...] = ()
    kept_apart: tuple[MergeRecord, ...] = ()


@dataclass(slots=True)
class ClusterState:
    """What the engine knows about one hypothesized person."""

    cluster_id: str
    summary: str
    summary_embedding: np.ndarray  # (D,) float32
    votes: Votes
    centroid_sum: np.ndarray  # (D,) float64, sum of member embeddings
    centroid_weight: float
    member_count: int
    first_seen: float
    last_seen: float
    robots: set[str]
    recent: deque[Description]
    revision: int = 0
    tracks: set[TrackKey] = field(default_factory=set)
    #: Why clusters and tracks were merged into it, oldest first (bounded).
    notes: deque[str] = field(default_factory=lambda: deque(maxlen=MERGE_NOTES_KEPT))

    def note(self, text: str) -> None:
        """Keep one merge explanation (cut to ``MERGE_NOTE_CHARS``; the oldest goes first)."""
        if text:
            self.notes.append(text[:MERGE_NOTE_CHARS])

    def centroid(self) -> np.ndarray:
        """``(D,)`` L2-normalized mean member embedding."""
        return normalize(self.centroid_sum.astype(np.float32))

    def record(self) -> ClusterRecord:
        return ClusterRecord(
            cluster_id=self.cluster_id,
            summary=self.summary,
            embedding=self.summary_embedding.astype(np.float32),
            attribute_votes={k: dict(v) for k, v in self.votes.items()},
            member_count=self.member_count,
            first_seen=self.first_seen,
            last_seen=self.last_seen,
            robots=frozenset(self.robots),
            revision=self.revision,
            merge_notes=tuple(self.notes),
        )

    def absorb(self, other: ClusterState, note: str = "") -> None:
        """Take over ``other``'s members (votes, centroid, counts, robots, descriptions) and its
        merge explanations, then keep ``note``, the explanation of this merge."""
        self.votes = merge_votes(self.votes, other.votes)
        self.centroid_sum = self.centroid_sum + other.centroid_sum
        self.centroid_weight += other.centroid_weight
        self.member_count += other.member_count
        self.first_seen = min(self.first_seen, other.first_seen)
        self.last_seen = max(self.last_seen, other.last_seen)
        self.robots |= other.robots
        self.recent.extend(other.recent)
        self.tracks |= other.tracks
        self.notes.extend(other.notes)
        self.note(note)
        self.revision += 1


@dataclass(slots=True)
class TrackEntry:
    cluster_id: str | None
    links: set[TrackKey] = field(default_factory=set)


class TrackRegistry:
    """Track -> cluster and cannot-link partners, least recently used dropped beyond ``max_tracks``.

    Args:
        max_tracks: tracks remembered.
        max_links: cannot-link partners remembered per track.
    """

    def __init__(self, max_tracks: int, max_links: int = 256) -> None:
        self.max_tracks = max_tracks
        self.max_links = max_links
        self._tracks: OrderedDict[TrackKey, TrackEntry] = OrderedDict()
        # (origin, frame) -> tracks a peer's observations showed in it, most recent frames kept
        self._frames: OrderedDict[tuple[str, int], set[int]] = OrderedDict()
        self.evicted: list[tuple[TrackKey, str]] = []  # (key, cluster) dropped since last drain

    def __len__(self) -> int:
        return len(self._tracks)

    def entry(self, key: TrackKey) -> TrackEntry:
        """The entry of ``key`` (created if new), marked most recently used."""
        entry = self._tracks.get(key)
        if entry is None:
            entry = TrackEntry(None)
            self._tracks[key] = entry
            self._evict()
        else:
            self._tracks.move_to_end(key)
        return entry

    def get(self, key: TrackKey) -> TrackEntry | None:
        return self._tracks.get(key)

    def cluster_of(self, key: TrackKey) -> str | None:
        entry = self._tracks.get(key)
        return entry.cluster_id if entry else None

    def link(self, a: TrackKey, b: TrackKey) -> None:
        """Record that ``a`` and ``b`` are different people (seen together)."""
        if a == b:
            return
        for x, y in ((a, b), (b, a)):
            links = self.entry(x).links
            if y not in links and len(links) < self.max_links:
                links.add(y)

    def note_frame(self, origin: str, frame: int, track: int) -> None:
        """A received observation showed ``track`` in ``frame`` of robot ``origin``: link it
        with the other tracks seen in that frame, whichever clusters brought them (the peer's
        co-visible tracks arrive as separate clusters). At most ``max_tracks`` frames are kept."""
        tracks = self._frames.get((origin, frame))
        if tracks is None:
            tracks = self._frames[(origin, frame)] = set()
            while len(self._frames) > self.max_tracks:
                self._frames.popitem(last=False)
        if track in tracks:
            return
        for other in tracks:
            self.link((origin, track), (origin, other))
        if len(tracks) < self.max_links:
            tracks.add(track)

    def linked(self, a: set[TrackKey], b: set[TrackKey]) -> bool:
        """Whether a track of ``a`` and one of ``b`` cannot be the same person."""
        small, large = (a, b) if len(a) <= len(b) else (b, a)
        for key in small:
            entry = self._tracks.get(key)
            if entry is not None and not entry.links.isdisjoint(large):
                return True
        return False

    def linked_clusters(self, key: TrackKey) -> set[str]:
        """Clusters holding a track that cannot be the same person as ``key``."""
        entry = self._tracks.get(key)
        if entry is None:
            return set()
        out = set()
        for other in entry.links:
            cluster = self.cluster_of(other)
            if cluster is not None:
                out.add(cluster)
        return out

    def cluster_links(self) -> set[tuple[str, str]]:
        """All pairs of clusters (sorted ids) joined by a cannot-link."""
        out: set[tuple[str, str]] = set()
        for entry in self._tracks.values():
            if entry.cluster_id is None:
                continue
            for other in entry.links:
                cluster = self.cluster_of(other)
                if cluster is not None and cluster != entry.cluster_id:
                    a, b = sorted((entry.cluster_id, cluster))
                    out.add((a, b))
        return out

    def _evict(self) -> None:
        while len(self._tracks) > self.max_tracks:
            key, entry = self._tracks.popitem(last=False)
            for other in entry.links:
                partner = self._tracks.get(other)
                if partner is not None:
                    partner.links.discard(key)
            if entry.cluster_id is not None:
                self.evicted.append((key, entry.cluster_id))

    def drain_evicted(self) -> list[tuple[TrackKey, str]]:
        out, self.evicted = self.evicted, []
        return out


class BoundedMap:
    """Maps at most ``maxlen`` most recently added keys to a value each (e.g. the cluster an
    observation went to); adding past the bound forgets the oldest key."""

    def __init__(self, maxlen: int) -> None:
        self.maxlen = maxlen
        self._items: OrderedDict[str, str] = OrderedDict()

    def __contains__(self, item: object) -> bool:
        return item in self._items

    def __len__(self) -> int:
        return len(self._items)

    def add(self, item: str, value: str = "") -> None:
        self._items[item] = value
        self._items.move_to_end(item)
        while len(self._items) > self.maxlen:
            self._items.popitem(last=False)

    def get(self, item: str) -> str:
        """The value stored with ``item`` ("" when none or unknown)."""
        return self._items.get(item, "")
