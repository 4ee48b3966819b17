"""Announce, encounter and delta sync: the exchange's state machine, one instance per robot.

Every event a robot originates (an observation or a merge decision) carries the next value of
that robot's sequence counter, so a robot's knowledge is summarized by a **version vector**
``{origin: highest sequence held}``. Robots announce their pose and vector periodically; a robot
that hears a peer within ``range_m`` holding events it lacks asks it (``sync_request`` with its
own vector, at most once per ``cooldown_s``), and the peer streams **chunks** of exactly the
missing events, each under ``max_message_bytes``. A chunk states, per origin, the sequence range
``(from, to]`` it covers completely; the receiver applies a range only if it already holds
everything up to ``from`` (so lost or reordered chunks are ignored, never leave holes) and then
records ``to``. An encounter that ends half-way resumes next time from the receiver's vector.
Applying data is idempotent: an observation already held is skipped, a merge already applied
changes nothing.

The engine does no I/O of its own: it reads the store through
:class:`~robot_runtime.swarm.chunks.ExchangeStore` (chunks are built in :mod:`.chunks`), hands new
data to a :class:`RemoteSink` (clustering + store writes, the daemon's job), and sends through a
:class:`~robot_runtime.ports.PeerTransport`.
"""

from __future__ import annotations

import logging
import math
from collections import OrderedDict
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

from robot_runtime.config.exchange import ExchangeConfig
from robot_runtime.ports import PeerTransport
from robot_runtime.swarm import codec
from robot_runtime.swarm.auth import DropReason, Envelope
from robot_runtime.swarm.budgets import PeerBuckets
from robot_runtime.swarm.chunks import CHUNK_MARGIN, ChunkBuilder, ExchangeStore
from robot_runtime.swarm.exchange_stats import ExchangeStats
from tdsp_core.errors import ProtocolError, TdspError

__all__ = [
    "Exchange",
    "ExchangeStats",
    "ExchangeStore",
    "QueryHandler",
    "RemoteGroup",
    "RemoteSink",
]
from tdsp_core.types import ClusterRecord, MergeRecord, Observation

logger = logging.getLogger(__name__)

CHANNEL_OF_KIND = {
    codec.ANNOUNCE: "announce",
    codec.SYNC_REQUEST: "sync",
    codec.SYNC_CHUNK: "sync",
    codec.QUERY: "query",
    codec.ANSWER: "query",
}
STREAM_GAP_S = 1.0  # no new request to a peer whose chunks arrived this recently [s]
REQUESTS_PER_TICK = 4  # sync requests sent per tick at most (an announce flood cannot amplify)


RemoteGroup = tuple[ClusterRecord, Sequence[Observation]]  # a peer's cluster, its new members


class RemoteSink(Protocol):
    """Where received data goes (clustering decides, the store persists)."""

    def apply_remote(
        self, groups: Sequence[RemoteGroup], merges: Sequence[MergeRecord]
    ) -> set[str]:
        """Fold one chunk's clusters and merge records in; the origins whose data was refused."""
        ...

    def note_version(self, origin: str, seq: int) -> None:
        """Every event of ``origin`` up to ``seq`` is held."""
        ...


QueryHandler = Callable[[str, int], list[dict[str, Any]]]


@dataclass
class _Peer:
    pose: tuple[float, float, float]
    vector: dict[str, int]
    heard_at: float
    last_request: float = -math.inf
    last_chunk: float = -math.inf  # a sync from this peer is streaming in while recent


@dataclass
class _Outbound:
    """A sync being served: what the requester holds, advanced chunk by chunk."""

    cursor: dict[str, int]
    started: float


class Exchange:
    """One robot's side of the swarm exchange; call :meth:`tick` from one thread."""

    def __init__(
        self,
        config: ExchangeConfig,
        envelope: Envelope,
        transport: PeerTransport,
        store: ExchangeStore,
        sink: RemoteSink,
        pose: Callable[[], tuple[float, float, float]],
        query_handler: QueryHandler | None = None,
        max_peers: int = 64,
        requests_per_tick: int = REQUESTS_PER_TICK,
    ) -> None:
        self._config = config
        self._envelope = envelope
        self._transport = transport
        self._store = store
        self._sink = sink
        self._pose = pose
        self._query_handler = query_handler
        self._peers: OrderedDict[str, _Peer] = OrderedDict()
        self._outbound: OrderedDict[str, _Outbound] = OrderedDict()
        self._max_peers = max_peers
        self._chunks_per_tick = config.chunks_per_tick
        self._query_buckets = PeerBuckets(config.peer_queries_per_s, config.peer_query_burst,
                                          max_peers)
        self._queries_left = config.queries_per_tick
        self._chunks = ChunkBuilder(store, config.max_message_bytes, config.share_images)
        self._requests_per_tick = requests_per_tick
        self._requests_left = requests_per_tick
        self._vector: dict[str, int] | None = None  # this tick's version vector (cached)
        self._last_announce = -math.inf
        self.stats = ExchangeStats()

    @property
    def robot_id(self) -> str:
        return self._envelope.sender

    # --- the loop -------------------------------------------------------------------------

    def close(self) -> None:
        """Close the transport (the daemon's stop step)."""
        self._transport.close()

    def tick(self, now: float, timeout_s: float = 0.0) -> None:
        """Receive and handle messages, announce when due, stream pending chunks.

        Args:
            now: monotonic time [s] (frame time in lock-step runs).
            timeout_s: wait this long for the first message [s].
        """
        self._vector = None
        self._requests_left = self._requests_per_tick
        self._queries_left = self._config.queries_per_tick
        try:
            messages = self._transport.poll(timeout_s)
        except Exception as error:  # a broken link must never stop the caller
            self.stats.receive_failures += 1
            logger.warning("swarm receive failed: %s", error)
            messages = []
        for channel, wire in messages:
            self._receive(channel, wire, now)
        if now - self._last_announce >= self._config.announce_period_s:
            self._last_announce = now
            vector = self._version_vector()
            self._send(codec.ANNOUNCE, codec.encode_announce(codec.Announce(self._pose(), vector)))
        self._serve(now)

    def _version_vector(self) -> dict[str, int]:
        """The store's version vector, read once per tick (and again after applying a chunk)."""
        if self._vector is None:
            self._vector = self._store.version_vector()
        return self._vector

    def _send(self, kind: int, body: bytes) -> bool:
        try:
            wire = self._envelope.seal(kind, body)
            self._transport.send(CHANNEL_OF_KIND[kind], wire)
        except Exception as error:  # a broken link must never stop the caller
            self.stats.send_failures += 1
            logger.warning("swarm send (%s) failed: %s", codec.KINDS[kind], error)
            return False
        self.stats.bytes_sent += len(wire)
        self.stats.messages_sent += 1
        return True

    def _receive(self, channel: str, wire: bytes, now: float) -> None:
        self.stats.bytes_received += len(wire)
        try:
            opened = self._envelope.open(wire)
        except DropReason as drop:
            if drop.reason != "own":
                self.stats.drop(drop.reason)
            return
        self.stats.messages_received += 1
        try:
            if opened.kind == codec.ANNOUNCE:
                self._on_announce(opened.sender, codec.decode_announce(opened.body), now)
            elif opened.kind == codec.SYNC_REQUEST:
                self._on_sync_request(opened.sender, codec.decode_sync_request(opened.body), now)
            elif opened.kind == codec.SYNC_CHUNK:
                if codec.chunk_recipient(opened.body) == self.robot_id:  # others': skip decoding
                    self._on_chunk(opened.sender, codec.decode_sync_chunk(opened.body), now)
            elif opened.kind == codec.QUERY:
                self._on_query(opened.sender, codec.decode_query(opened.body), now)
            elif opened.kind == codec.ANSWER:
                pass  # answers are for base stations
            else:
                self.stats.drop("unknown_kind")
        except ProtocolError as error:
            self.stats.drop("malformed")
            logger.debug(
                "malformed %s from %s: %s", codec.KINDS.get(opened.kind), opened.sender, error
            )
        except (TdspError, ValueError) as error:  # well-formed but unusable here: never crash
            self.stats.drop("rejected")
            logger.warning(
                "rejected %s from %s: %s", codec.KINDS.get(opened.kind), opened.sender, error
            )

    # --- announce and encounter -----------------------------------------------------------

    def _on_announce(self, sender: str, announce: codec.Announce, now: float) -> None:
        peer = self._peers.pop(sender, None)
        if peer is None:
            peer = _Peer(announce.pose, announce.vector, now)
        peer.pose, peer.vector, peer.heard_at = announce.pose, announce.vector, now
        self._peers[sender] = peer
        while len(self._peers) > self._max_peers:
            self._peers.popitem(last=False)
        x, y, _ = self._pose()
        if math.hypot(announce.pose[0] - x, announce.pose[1] - y) > self._config.range_m:
            return
        mine = self._version_vector()
        lacking = any(seq > mine.get(origin, 0) for origin, seq in announce.vector.items())
        streaming = now - peer.last_chunk < max(2 * self._config.announce_period_s, STREAM_GAP_S)
        ready = now - peer.last_request >= self._config.cooldown_s and not streaming
        if lacking and ready and self._requests_left > 0:
            self._requests_left -= 1
            peer.last_request = now
            if self._send(
                codec.SYNC_REQUEST, codec.encode_sync_request(codec.SyncRequest(sender, mine))
            ):
                self.stats.syncs_requested += 1

    def in_range(self) -> list[str]:
        """Peers heard recently whose announced pose is within range."""
        x, y, _ = self._pose()
        return [
            p
            for p, s in self._peers.items()
            if math.hypot(s.pose[0] - x, s.pose[1] - y) <= self._config.range_m
        ]

    # --- serving a sync -------------------------------------------------------------------

    def _on_sync_request(self, sender: str, request: codec.SyncRequest, now: float) -> None:
        if request.to != self.robot_id:
            return
        session = self._outbound.get(sender)
        if session is not None:  # asked again: resume from what it now holds, same turn
            session.cursor = dict(request.vector)
            return
        self._outbound[sender] = _Outbound(cursor=dict(request.vector), started=now)
        while len(self._outbound) > self._max_peers:
            self._outbound.popitem(last=False)
        self.stats.syncs_served += 1

    def _serve(self, now: float) -> None:
        """Stream chunks round-robin over the sync sessions, at most ``peer_chunks_per_tick``
        per peer and ``chunks_per_tick`` in all; peers served go to the back of the queue."""
        budget = self._chunks_per_tick
        served: dict[str, int] = {}
        progress = True
        while budget > 0 and progress:
            progress = False
            for peer in list(self._outbound):
                if budget <= 0:
                    break
                if served.get(peer, 0) >= self._config.peer_chunks_per_tick:
                    continue
                body, last = self._chunks.next_chunk(peer, self._outbound[peer].cursor)
                budget -= 1
                served[peer] = served.get(peer, 0) + 1
                progress = True
                if body is not None and self._send(codec.SYNC_CHUNK, body):
                    self.stats.chunks_sent += 1
                if last or body is None:
                    del self._outbound[peer]
        for peer in served:
            if peer in self._outbound:
                self._outbound.move_to_end(peer)

    # --- receiving a sync -----------------------------------------------------------------

    def _on_chunk(self, sender: str, chunk: codec.SyncChunk, now: float) -> None:
        """Apply the usable ranges of a chunk, then record them as held.

        A range is usable when this store already holds its origin up to ``from``. An origin
        whose data the sink refuses (for example an embedding of another size) is not recorded,
        so nothing is marked held that was not stored. A merge record whose cluster absorbs
        itself says nothing: it is dropped (counted ``self_merge``) and the rest is taken, so
        one such record does not make the whole chunk be asked for again and again.
        """
        if chunk.to != self.robot_id:
            return
        peer = self._peers.get(sender)
        if peer is not None:
            peer.last_chunk = -math.inf if chunk.last else now
        mine = self._store.version_vector()
        usable = {o for o, (start, _) in chunk.ranges.items() if mine.get(o, 0) >= start}
        self.stats.ranges_skipped += len(chunk.ranges) - len(usable)
        groups, failed = self._new_groups(chunk, usable)
        merges = []
        for merge in chunk.merges:
            if merge.origin not in usable or merge.origin in failed:
                continue
            if merge.absorbed == merge.into:  # meaningless, and the store refuses it
                self.stats.drop("self_merge")
                logger.warning("merge %s:%d from %s names one cluster twice (%s): dropped",
                               merge.origin, merge.seq, sender, merge.into)
                continue
            merges.append(merge)
        if groups or merges:
            try:
                failed |= self._sink.apply_remote(groups, merges)
            except (TdspError, ValueError) as error:
                failed |= usable
                logger.warning("swarm chunk from %s refused: %s", sender, error)
        self.stats.observations_received += sum(
            len(members) for _, members in groups if members[0].origin not in failed
        )
        self.stats.merges_received += sum(m.origin not in failed for m in merges)
        for origin in sorted(usable - failed):
            self._sink.note_version(origin, chunk.ranges[origin][1])
        self._vector = None
        if failed:
            self.stats.drop("rejected")
        self.stats.chunks_applied += 1

    def _new_groups(
        self, chunk: codec.SyncChunk, usable: set[str]
    ) -> tuple[list[RemoteGroup], set[str]]:
        """Observations not held yet grouped by (cluster, origin), and the origins of
        observations that came without their cluster record."""
        clusters = {c.cluster_id: c for c in chunk.clusters}
        by_key: dict[tuple[str, str], list[Observation]] = {}
        for obs, cluster_id in chunk.observations:
            if obs.origin in usable and not self._store.has_observation(obs.obs_id):
                by_key.setdefault((cluster_id, obs.origin), []).append(obs)
        groups: list[RemoteGroup] = []
        failed: set[str] = set()
        for (cluster_id, origin), members in by_key.items():
            record = clusters.get(cluster_id)
            if record is None:
                self.stats.drop("chunk_without_cluster")
                failed.add(origin)
            else:
                groups.append((record, members))
        return groups, failed

    # --- queries from a base station ------------------------------------------------------

    def _on_query(self, sender: str, query: codec.Query, now: float) -> None:
        """Answer a base station; thumbnails only when shared and when they fit a message.

        Within the sender's query budget and the tick's total (see :mod:`.budgets`); a query
        over either is dropped and counted (``dropped["query_budget"]``).
        """
        if self._query_handler is None:
            return
        if self._queries_left <= 0 or not self._query_buckets.take(sender, now):
            self.stats.drop("query_budget")
            return
        self._queries_left -= 1
        try:
            results = self._query_handler(query.text, query.k)
        except Exception as error:  # a failing query must never stop the exchange
            self.stats.drop("query_failed")
            logger.warning("swarm query %r failed: %s", query.text[:80], error)
            return
        if not self._config.share_images:
            results = [{**r, "thumbnail": None} for r in results]
        body = codec.encode_answer(codec.Answer(qid=query.qid, to=sender, results=results))
        if len(body) > self._config.max_message_bytes - CHUNK_MARGIN:  # answer without images
            results = [{**r, "thumbnail": None} for r in results]
            body = codec.encode_answer(codec.Answer(qid=query.qid, to=sender, results=results))
        self._send(codec.ANSWER, body)
