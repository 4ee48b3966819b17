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
import time
from collections.abc import Callable, Sequence
from pathlib import Path

from robot_runtime.clustering.engine import ClusterEngine
from robot_runtime.config.exchange import ExchangeConfig
from robot_runtime.daemon.status import DaemonStatus
from robot_runtime.errors import ConfigError, InputError
from robot_runtime.swarm.auth import Envelope
from robot_runtime.swarm.sync import Exchange, QueryHandler, RemoteGroup
from robot_runtime.swarm.transports import open_transport
from robot_runtime.types import ClusterRecord, MergeRecord, Observation
from storage.store import Store

logger = logging.getLogger(__name__)


class SwarmSink:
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
            summary_dim, observation_dim = self._engine.embedding_dims()
            if summary_dim:
                self._summary_dim, self._observation_dim = summary_dim, observation_dim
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


def read_swarm_key(path: Path) -> bytes:
    """The shared swarm key (raw bytes of the key file, surrounding whitespace stripped)."""
    try:
        key = path.read_bytes().strip()
    except OSError as error:
        raise ConfigError(f"exchange.swarm_key_file: cannot read {path}: {error}") from None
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
