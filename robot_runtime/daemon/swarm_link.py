"""The daemon's side of the swarm exchange: what received data does to clusters and store.

:class:`SwarmSink` is the exchange's :class:`~robot_runtime.swarm.sync.RemoteSink`: a received
cluster goes through the clustering engine's ``merge_remote`` (the same similarity and
cannot-link rules as local clustering), a received merge record through ``apply_merge``, and
every decision is persisted in one store transaction. It runs on the identity thread, the one
that owns the engine and writes the store.

Received data whose embeddings do not have the size of this robot's (a peer with another
embedder) is refused with :class:`InputError` before the engine sees it; the exchange counts it
and does not mark its range as held.
"""

from __future__ import annotations

import logging
import os
import stat
import time
from collections.abc import Callable, Sequence
from pathlib import Path

from robot_runtime.clustering.engine import ClusterEngine
from robot_runtime.config.exchange import ExchangeConfig
from robot_runtime.daemon.status import DaemonStatus
from robot_runtime.swarm.auth import Envelope
from robot_runtime.swarm.sync import Exchange, QueryHandler, RemoteGroup
from robot_runtime.swarm.transports import open_transport
from storage.store import Store
from tdsp_core.errors import ConfigError, InputError
from tdsp_core.types import ClusterRecord, MergeRecord, Observation

logger = logging.getLogger(__name__)


class SwarmSink:
    """Args: ``now`` is the shared clock [s] (received times are in that base already)."""

    def __init__(
        self, store: Store, engine: ClusterEngine, now: Callable[[], float], status: DaemonStatus
    ) -> None:
        self._store = store
        self._engine = engine
        self._now = now
        self._status = status
        # Embedding sizes [floats] of cluster summaries and of observations, learned from the
        # engine (equal in text modes; visual mode pairs 384-D summaries with 128-D crops).
        self._summary_dim: int | None = None
        self._observation_dim: int | None = None

    def _check_dims(self, cluster: ClusterRecord, observations: Sequence[Observation]) -> None:
        """Refuse embeddings of another size than this robot's (a peer with another embedder)."""
        if self._summary_dim is None:
            held_summary, held_observation = self._engine.embedding_dims()
            if held_summary:
                self._summary_dim, self._observation_dim = held_summary, held_observation
        summary_dim = self._summary_dim or cluster.embedding.size
        sizes = {o.embedding.size for o in observations}
        observation_dim = self._observation_dim or next(iter(sizes), None)
        if cluster.embedding.size != summary_dim or sizes - {observation_dim}:
            raise InputError(
                f"remote cluster {cluster.cluster_id}: summary embedding size "
                f"{cluster.embedding.size}, observation embedding sizes {sorted(sizes)}; this "
                f"robot uses {summary_dim} and {observation_dim}"
            )
        self._summary_dim = summary_dim
        self._observation_dim = observation_dim

    def apply_remote(
        self, groups: Sequence[RemoteGroup], merges: Sequence[MergeRecord]
    ) -> set[str]:
        """Fold one chunk's clusters (with their new members) and merge records into the engine,
        and persist every decision in one store transaction. A merge record the store already
        holds (two peers forwarded it) is skipped: it was judged when it first came, and judging
        it again could fold here what the store keeps apart.

        Returns:
            Origins whose data was refused (embeddings of another size): nothing of theirs is
            applied, so the exchange does not mark their range as held.
        """
        now = self._now()
        refused: set[str] = set()
        observations: list[tuple[Observation, str]] = []
        records: dict[str, ClusterRecord] = {}
        decided: list[MergeRecord] = []
        kept_apart: list[MergeRecord] = []
        for cluster, members in groups:
            try:
                self._check_dims(cluster, members)
                assignment = self._engine.merge_remote(cluster, members, now)
            except InputError as error:
                refused |= {o.origin for o in members}
                logger.warning("swarm: %s", error)
                continue
            observations += [(o, assignment.cluster_id) for o in members]
            records.update((r.cluster_id, r) for r in assignment.changed)
            decided += assignment.merges
        fresh = [m for m in merges if m.origin not in refused
                 and not self._store.has_merge(m.origin, m.seq)]
        for merge in fresh:
            update = self._engine.apply_merge(merge, now)
            records.update((r.cluster_id, r) for r in update.changed)
            if update.kept_apart:
                kept_apart += update.kept_apart
            else:
                decided += (merge, *update.merges)
        self._store.commit(
            observations=observations, clusters=list(records.values()), merges=decided,
            kept_apart=kept_apart,
        )
        self._status.count("remote_observations", len(observations))
        self._status.count("remote_merges", len(fresh))
        self._status.count("remote_kept_apart", len(kept_apart))
        return refused

    def note_version(self, origin: str, seq: int) -> None:
        """Record that ``origin``'s events up to ``seq`` are held."""
        self._store.advance_origin(origin, seq)


def read_swarm_key(path: Path) -> bytes:
    """The shared swarm key (raw bytes of the key file, surrounding whitespace stripped).

    Like ssh with a private key, a key file that its group or others may read (or write) is
    refused: whoever can read it can forge the swarm's messages.

    Raises:
        ConfigError: the file is missing, unreadable, too open or too short; the message says
            how to fix it.
    """
    try:
        with path.open("rb") as handle:
            mode = os.fstat(handle.fileno()).st_mode
            key = handle.read().strip()
    except OSError as error:
        raise ConfigError(f"exchange.swarm_key_file: cannot read {path}: {error}") from None
    if stat.S_IMODE(mode) & 0o077:
        raise ConfigError(
            f"exchange.swarm_key_file: {path} has permissions {stat.S_IMODE(mode):04o}, readable "
            f"or writable by group or others; the swarm key must be private to the daemon's "
            f"user: run 'chmod 600 {path}'"
        )
    if len(key) < 16:
        raise ConfigError(f"exchange.swarm_key_file: {path} holds {len(key)} bytes, need >= 16")
    return key


def build_exchange(
    config: ExchangeConfig,
    robot_id: str,
    data_dir: Path,
    store: Store,
    sink: SwarmSink,
    pose: Callable[[], tuple[float, float, float]],
    query_handler: QueryHandler | None,
    counter_start: int | None = None,
) -> Exchange:
    key = read_swarm_key(data_dir / config.swarm_key_file)
    start = counter_start if counter_start is not None else time.time_ns() // 1000
    envelope = Envelope(key, robot_id, start, config.max_message_bytes)
    transport = open_transport(config.transport, robot_id, config.max_message_bytes)
    return Exchange(config, envelope, transport, store, sink, pose, query_handler)
