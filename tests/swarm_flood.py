"""An honest pair syncing while a third robot, holding the swarm key, floods the server.

Robot ``a`` holds ``people x views`` observations; ``b`` starts empty and syncs them from ``a``
over the queue radio, in chunks of at most ``MAX_MESSAGE_BYTES``. The flooder ``f`` is not a
scripted :class:`~tests.swarm_robots.Robot`: it holds the key, asks ``a`` for a full sync
(empty vector) before ``b`` does and again as soon as a session ends (so it is always being
served), and every tick sends ``QUERIES_PER_TICK`` queries and an announce. Used by
``tests/test_swarm_budgets.py`` (ticks) and ``make bench`` (ticks and wall time).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

from robot_runtime.swarm import codec
from robot_runtime.swarm.auth import Envelope
from tests.clustering_fakes import PEOPLE
from tests.swarm_robots import KEY, QueueRadio, Robot, exchange_config

MAX_MESSAGE_BYTES = 2048
QUERIES_PER_TICK = 20
MAX_TICKS = 2_000


PERIOD_S = 0.2  # the daemon's exchange tick period in threads mode (pipeline.exchange_period_s)


@dataclass(frozen=True)
class SyncTime:
    ticks: int  # rounds until b holds everything a holds
    server_cpu_s: float  # wall time a spent in its ticks [s]
    client_cpu_s: float  # wall time b spent in its ticks [s]
    # The pair's sync time on two robots ticking every PERIOD_S: a round lasts the period, or
    # longer when a tick's work (on a or on b, each on its own CPU) takes longer [s].
    robot_s: float
    chunks_to_flooder: int  # chunks a sent while b synced that b did not ask for
    messages_sent_by_server: int


def _session_ended(radio: QueueRadio, envelope: Envelope) -> bool:
    """Read the flooder's inbox: did a chunk for it close a session (or none ever came)?"""
    ended = False
    inbox = radio.inboxes["f"]
    while inbox:
        _, wire = inbox.popleft()
        try:
            opened = envelope.open(wire)
        except codec.ProtocolError:
            continue
        if opened.kind == codec.SYNC_CHUNK and codec.chunk_recipient(opened.body) == "f":
            ended |= codec.decode_sync_chunk(opened.body).last
    return ended


def _flood(radio: QueueRadio, envelope: Envelope, tick: int) -> None:
    if tick < 0 or _session_ended(radio, envelope):
        request = codec.encode_sync_request(codec.SyncRequest("a", {}))
        radio.deliver("f", "sync", envelope.seal(codec.SYNC_REQUEST, request))
    for i in range(QUERIES_PER_TICK):
        query = codec.encode_query(codec.Query(f"q{tick}-{i}", "a woman in a green t-shirt", 50))
        radio.deliver("f", "query", envelope.seal(codec.QUERY, query))
    announce = codec.encode_announce(codec.Announce((0.0, 0.0, 0.0), {}))
    radio.deliver("f", "announce", envelope.seal(codec.ANNOUNCE, announce))


def honest_sync(tmp_path: Path, flood: bool, people: int = 100, views: int = 3) -> SyncTime:
    """Ticks and wall time for ``b`` to catch up with ``a``, with or without the flooder."""
    radio = QueueRadio()
    config = exchange_config(max_message_bytes=MAX_MESSAGE_BYTES)
    a = Robot("a", tmp_path, radio.attach("a"), config)
    b = Robot("b", tmp_path, radio.attach("b"), config)
    flooder = Envelope(KEY, "f", 0, MAX_MESSAGE_BYTES)
    radio.attach("f")
    names = list(PEOPLE)
    for track in range(1, people + 1):
        person = PEOPLE[names[track % len(names)]]
        for _ in range(views):
            a.observe(person, track_id=track, text=f"person {track} {person.upper_color}")
    try:
        if flood:  # the flooder is first in a's queue
            _flood(radio, flooder, -1)
            a.tick()
        target = a.store.version_vector()
        server_s = client_s = robot_s = 0.0
        chunks_before = a.exchange.stats.chunks_sent
        for tick in range(MAX_TICKS):
            if flood:
                _flood(radio, flooder, tick)
            started = time.perf_counter()
            a.tick()
            served = time.perf_counter()
            b.tick()
            done = time.perf_counter()
            server_s += served - started
            client_s += done - served
            robot_s += max(PERIOD_S, served - started, done - served)
            if b.store.version_vector() == target:
                break
        else:
            raise AssertionError(f"b did not catch up in {MAX_TICKS} ticks")
        applied = b.exchange.stats.chunks_applied
        return SyncTime(tick + 1, server_s, client_s, robot_s,
                        a.exchange.stats.chunks_sent - chunks_before - applied,
                        a.exchange.stats.messages_sent)
    finally:
        a.close()
        b.close()
