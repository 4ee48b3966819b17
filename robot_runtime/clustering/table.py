"""The one owner of the clustering state: clusters, their index rows, tracks, aliases.

:class:`ClusterTable` holds what the engine knows about every hypothesized person and keeps its
parts consistent: a cluster's state, its row in the :class:`ClusterIndex`, the tracks that point
at it, the observations already seen, the aliases of absorbed clusters and the clusters whose
summary is due. Local assignment (:mod:`.engine`), remote merging and restore (:mod:`.remote`)
are its clients and change it only through these methods. Every part is bounded (see the
constants of :mod:`.engine` and the ``[clustering]`` limits).
"""

from __future__ import annotations

import logging
from collections import OrderedDict
from collections.abc import Callable, Iterator

import numpy as np

from robot_runtime.clustering.index import ClusterIndex
from robot_runtime.clustering.state import BoundedMap, ClusterState, TrackKey, TrackRegistry
from tdsp_core.types import ClusterRecord
from tdsp_core.votes import Votes

logger = logging.getLogger(__name__)

#: Recently seen observation ids (duplicates from the swarm are ignored).
SEEN_OBSERVATIONS = 20_000
#: Absorbed cluster ids remembered (``resolve`` follows them).
ALIASES = 20_000
#: Longest alias chain followed.
MAX_ALIAS_CHAIN = 64


class ClusterTable:
    """Clusters by id, their index rows and the track, seen and alias bookkeeping.

    Args:
        attribute_dim: columns of the encoded attribute votes (``AttributeSpace.dim``).
        max_clusters: clusters held (the stalest small one is dropped to make room).
        max_tracks: track entries remembered.
        max_links: cannot-link partners per track.
        encode: votes -> the index's attribute row (the policy's encoding).
    """

    def __init__(self, attribute_dim: int, max_clusters: int, max_tracks: int, max_links: int,
                 encode: Callable[[Votes], np.ndarray]) -> None:
        self.max_clusters = max_clusters
        self.index = ClusterIndex(attribute_dim, max_rows=max_clusters)
        self.tracks = TrackRegistry(max_tracks, max_links)
        self._encode = encode
        self._clusters: dict[str, ClusterState] = {}
        self._seen = BoundedMap(SEEN_OBSERVATIONS)
        self._aliases: OrderedDict[str, str] = OrderedDict()
        self._dirty: dict[str, float] = {}  # cluster id -> time of first unsummarized change

    # ---------------------------------------------------------------- reading
    def __len__(self) -> int:
        return len(self._clusters)

    def __contains__(self, cluster_id: object) -> bool:
        return cluster_id in self._clusters

    def __getitem__(self, cluster_id: str) -> ClusterState:
        return self._clusters[cluster_id]

    def get(self, cluster_id: str) -> ClusterState | None:
        return self._clusters.get(cluster_id)

    def states(self) -> Iterator[ClusterState]:
        return iter(list(self._clusters.values()))

    def records(self) -> list[ClusterRecord]:
        return [state.record() for state in self._clusters.values()]

    def resolve(self, cluster_id: str) -> str:
        """Follow absorbed-cluster aliases to the live id (bounded chain); a held id is its
        own live id, whatever alias it once had (an id absorbed, then held again by a rename)."""
        for _ in range(MAX_ALIAS_CHAIN):
            if cluster_id in self._clusters:
                return cluster_id
            nxt = self._aliases.get(cluster_id)
            if nxt is None:
                return cluster_id
            cluster_id = nxt
        return cluster_id

    def live(self, cluster_id: str | None) -> ClusterState | None:
        """The live state ``cluster_id`` (an alias followed) stands for, if held."""
        return None if cluster_id is None else self._clusters.get(self.resolve(cluster_id))

    def stats(self) -> dict[str, int]:
        return {"clusters": len(self._clusters), "tracks": len(self.tracks),
                "dirty_summaries": len(self._dirty), "aliases": len(self._aliases)}

    # ---------------------------------------------------------------- observations seen
    def seen(self, obs_id: str) -> bool:
        return obs_id in self._seen

    def seen_in(self, obs_id: str) -> str:
        """The cluster a seen observation went to ("" when unknown)."""
        return self._seen.get(obs_id)

    def mark_seen(self, obs_id: str, cluster_id: str = "") -> None:
        self._seen.add(obs_id, cluster_id)

    # ---------------------------------------------------------------- writing
    def put(self, state: ClusterState) -> None:
        """Hold ``state`` and index it; a new cluster in a full table first makes room by
        dropping the stalest one."""
        if state.cluster_id not in self._clusters and len(self._clusters) >= self.max_clusters:
            self.drop_stalest()
        self._clusters[state.cluster_id] = state
        self._aliases.pop(state.cluster_id, None)
        self.reindex(state)

    def reindex(self, state: ClusterState) -> None:
        """Refresh ``state``'s index row (after its votes, centroid or summary changed)."""
        self.index.put(state.cluster_id, state.summary_embedding, state.centroid(),
                       self._encode(state.votes))

    def attach_track(self, key: TrackKey, state: ClusterState) -> None:
        """Point track ``key`` at ``state``."""
        self.tracks.entry(key).cluster_id = state.cluster_id
        state.tracks.add(key)

    def detach_track(self, key: TrackKey, cluster_id: str) -> None:
        state = self._clusters.get(cluster_id)
        if state is not None:
            state.tracks.discard(key)

    def forget_evicted_tracks(self) -> None:
        """Drop tracks the registry evicted from their clusters' track sets."""
        for key, cluster in self.tracks.drain_evicted():
            state = self.live(cluster)
            if state is not None:
                state.tracks.discard(key)

    def drop(self, cluster_id: str) -> None:
        """Forget a cluster (tracks pointing at it become unassigned)."""
        state = self._clusters.pop(cluster_id, None)
        if state is None:
            return
        self.index.remove(cluster_id)
        self._dirty.pop(cluster_id, None)
        for key in state.tracks:
            entry = self.tracks.get(key)
            if entry is not None and entry.cluster_id == cluster_id:
                entry.cluster_id = None

    def drop_stalest(self) -> None:
        """Forget the stalest small cluster (in memory only: the store has its own policy)."""
        victim = min(self._clusters.values(), key=lambda s: (s.member_count >= 3, s.last_seen))
        self.drop(victim.cluster_id)

    def fold(self, survivor: ClusterState, absorbed: ClusterState, now: float,
             note: str = "") -> bool:
        """Merge ``absorbed`` into ``survivor``: members, tracks, alias; summary due; ``note``
        (why) kept with the survivor's merge explanations. A cluster folded into itself is
        left as it is (folding it would drop its state and keep its index row): False."""
        if survivor is absorbed or survivor.cluster_id == absorbed.cluster_id:
            logger.warning("cluster %s not folded into itself", survivor.cluster_id)
            return False
        survivor.absorb(absorbed, note)
        for key in absorbed.tracks:
            entry = self.tracks.get(key)
            if entry is not None:
                entry.cluster_id = survivor.cluster_id
        self._clusters.pop(absorbed.cluster_id, None)
        self.index.remove(absorbed.cluster_id)
        self._dirty.pop(absorbed.cluster_id, None)
        self.mark_dirty(survivor.cluster_id, now)
        self.alias(absorbed.cluster_id, survivor.cluster_id)
        self.reindex(survivor)
        return True

    def rename(self, state: ClusterState, new_id: str) -> None:
        """Give a held cluster another id (a peer's merge named a survivor unknown here)."""
        old_id = state.cluster_id
        if new_id == old_id:
            return
        self._clusters.pop(old_id)
        self.index.remove(old_id)
        state.cluster_id = new_id
        state.revision += 1
        self._clusters[new_id] = state
        self._aliases.pop(new_id, None)
        for key in state.tracks:
            entry = self.tracks.get(key)
            if entry is not None:
                entry.cluster_id = new_id
        if old_id in self._dirty:
            self._dirty[new_id] = self._dirty.pop(old_id)
        self.alias(old_id, new_id)
        self.reindex(state)

    def alias(self, absorbed: str, into: str) -> None:
        if absorbed == into:
            return
        self._aliases[absorbed] = into
        while len(self._aliases) > ALIASES:
            self._aliases.popitem(last=False)

    # ---------------------------------------------------------------- summaries due
    def mark_dirty(self, cluster_id: str, t: float) -> None:
        """``cluster_id``'s membership changed at ``t`` (kept: the first unsummarized change)."""
        self._dirty.setdefault(cluster_id, t)

    def take_due(self, now: float, debounce_s: float, limit: int | None) -> list[ClusterState]:
        """Clusters whose summary is due (changed ``debounce_s`` ago; all with ``limit`` None
        and ``debounce_s`` <= 0 forced by the caller), no longer marked dirty."""
        due = [c for c, since in self._dirty.items() if now - since >= debounce_s]
        if limit is not None:
            due = due[:limit]
        out = []
        for cluster_id in due:
            del self._dirty[cluster_id]
            state = self._clusters.get(cluster_id)
            if state is not None:
                out.append(state)
        return out

    def rebase(self, step_s: float) -> None:
        """Move every held time by ``step_s`` [s] (the shared clock stepped)."""
        for state in self._clusters.values():
            state.first_seen += step_s
            state.last_seen += step_s
        self._dirty = {cluster_id: t + step_s for cluster_id, t in self._dirty.items()}
