"""Hostile and broken input to a robot's exchange: dropped and counted, never a crash, store
unchanged, and the robot keeps perceiving and syncing with its honest peers."""

from __future__ import annotations

import hashlib
import hmac
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import msgpack
import numpy as np
import pytest

from robot_runtime.swarm import codec
from robot_runtime.swarm.auth import Envelope, _derive
from tdsp_core.types import MergeRecord
from tests.clustering_fakes import PEOPLE, observation
from tests.swarm_robots import KEY, QueueRadio, Robot, exchange_config, run, scripted


@pytest.fixture
def pair(tmp_path: Path) -> tuple[QueueRadio, Robot, Robot]:
    radio = QueueRadio()
    a = Robot("a", tmp_path, radio.attach("a"), exchange_config())
    b = Robot("b", tmp_path, radio.attach("b"), exchange_config())
    scripted(a, PEOPLE, ["green", "red"])
    scripted(b, PEOPLE, ["black"])
    run([a, b])
    return radio, a, b


def snapshot(robot: Robot) -> tuple:
    stats = {k: v for k, v in robot.store.stats().items() if "bytes" not in k}
    return robot.identities(), robot.store.version_vector(), stats


def chunk_for(to: str, origin: str, seqs: range, dim: int = 64) -> bytes:
    """A well-formed chunk body carrying observations ``origin:seq`` of one new cluster."""
    vector = np.ones(dim, dtype=np.float32) / np.sqrt(dim)
    observations = []
    for seq in seqs:
        obs = observation(seq, PEOPLE["pink"], track_id=1, origin=origin)
        if dim != obs.embedding.size:
            obs = replace(obs, embedding=vector)
        observations.append(codec.encode_observation(obs, f"{origin}:c1", False))
    cluster = {
        "id": f"{origin}:c1",
        "x": "a woman in a pink t-shirt",
        "e": codec.encode_embedding(vector),
        "v": {},
        "n": len(seqs),
        "t0": 1.0,
        "t1": 2.0,
        "r": [origin],
        "rev": 1,
    }
    return codec.encode_chunk_parts(to, {origin: (0, seqs[-1])}, observations, [cluster], [], True)


def wire_with_version(version: int, sender: str, body: bytes) -> bytes:
    """What a key holder speaking another protocol version would send (valid HMAC)."""
    header = ["TDSP", version, sender, 7, codec.ANNOUNCE, body]
    tag = hmac.new(
        _derive(KEY, "mac"), msgpack.packb(header, use_bin_type=True), hashlib.sha256
    ).digest()
    return msgpack.packb([*header, tag], use_bin_type=True)


def announce(envelope: Envelope, vector: dict[str, int]) -> bytes:
    return envelope.seal(
        codec.ANNOUNCE, codec.encode_announce(codec.Announce((0.0, 0.0, 0.0), vector))
    )


HOSTILE: dict[str, tuple[str, Callable[[], list[tuple[str, bytes]]]]] = {
    "forged announce (wrong key)": (
        "unauthenticated",
        lambda: [
            ("announce", announce(Envelope(b"x" * 32, "mallory", 0, 60_000), {"mallory": 99}))
        ],
    ),
    "forged chunk (wrong key)": (
        "unauthenticated",
        lambda: [
            (
                "sync",
                Envelope(b"x" * 32, "mallory", 0, 60_000).seal(
                    codec.SYNC_CHUNK, chunk_for("a", "mallory", range(1, 4))
                ),
            )
        ],
    ),
    "forged chunk claiming to be b": (
        "unauthenticated",
        lambda: [
            (
                "sync",
                Envelope(b"x" * 32, "b", 10**9, 60_000).seal(
                    codec.SYNC_CHUNK, chunk_for("a", "b", range(1, 9))
                ),
            )
        ],
    ),
    "oversized (100 MB)": ("oversized", lambda: [("sync", b"\x93" + bytes(100 * 1024 * 1024))]),
    "junk bytes": ("malformed", lambda: [("sync", b"\x00\x01garbage"), ("announce", b"")]),
    "junk body, valid envelope": (
        "malformed",
        lambda: [
            ("sync", Envelope(KEY, "eve", 0, 60_000).seal(codec.SYNC_CHUNK, b"\xc1\xc1not msgpack"))
        ],
    ),
    "chunk event outside its range": (
        "malformed",
        lambda: [
            (
                "sync",
                Envelope(KEY, "eve", 0, 60_000).seal(
                    codec.SYNC_CHUNK,
                    codec.encode_chunk_parts(
                        "a",
                        {"eve": (0, 1)},
                        [
                            codec.encode_observation(
                                observation(5, PEOPLE["pink"], track_id=1, origin="eve"),
                                "eve:c1",
                                False,
                            )
                        ],
                        [],
                        [],
                        True,
                    ),
                ),
            )
        ],
    ),
    "unknown kind": (
        "unknown_kind",
        lambda: [("sync", Envelope(KEY, "eve", 0, 60_000).seal(99, b"\x80"))],
    ),
    "other protocol version": (
        "version",
        lambda: [("announce", wire_with_version(2, "eve", b"\x80"))],
    ),
    "embedding of another size": (
        "rejected",
        lambda: [
            (
                "sync",
                Envelope(KEY, "eve", 0, 60_000).seal(
                    codec.SYNC_CHUNK, chunk_for("a", "eve", range(1, 4), dim=384)
                ),
            )
        ],
    ),
}


@pytest.mark.parametrize("case", list(HOSTILE))
def test_hostile_message_is_dropped_counted_and_harmless(
    pair: tuple[QueueRadio, Robot, Robot], case: str
) -> None:
    radio, a, b = pair
    reason, make = HOSTILE[case]
    before = snapshot(a)
    messages = make()
    for channel, wire in messages:
        radio.inject("a", channel, wire)
    a.tick()
    assert a.exchange.stats.dropped.get(reason, 0) == len(messages), a.exchange.stats.dropped
    assert snapshot(a) == before
    # still perceiving, still exchanging with the honest peer
    a.observe(PEOPLE["gray"], track_id=50)
    run([a, b])
    assert len(b.identities()) == len(a.identities()) == 10


def test_announce_flood_is_bounded(pair: tuple[QueueRadio, Robot, Robot]) -> None:
    """Thousands of valid announces from a thousand senders claiming data: bounded peer table and
    bounded sync requests, nothing stored, honest sync still works."""
    radio, a, b = pair
    before = snapshot(a)
    sent_before = a.exchange.stats.messages_sent
    senders = [Envelope(KEY, f"flood{i}", 0, 60_000) for i in range(1000)]
    for round_ in range(5):
        for envelope in senders:
            radio.inject("a", "announce", announce(envelope, {envelope.sender: 100 + round_}))
        a.tick()
    assert len(a.exchange._peers) <= 64
    assert len(a.exchange._outbound) <= 64
    assert a.exchange.stats.messages_sent - sent_before <= 5 * (1 + a.exchange._requests_per_tick)
    assert snapshot(a) == before
    a.observe(PEOPLE["gray"], track_id=50)
    run([a, b])
    assert len(b.identities()) == 10


def test_sync_request_flood_serves_bounded_work(pair: tuple[QueueRadio, Robot, Robot]) -> None:
    radio, a, _ = pair
    for i in range(500):
        envelope = Envelope(KEY, f"leech{i}", 0, 60_000)
        radio.inject(
            "a",
            "sync",
            envelope.seal(
                codec.SYNC_REQUEST, codec.encode_sync_request(codec.SyncRequest("a", {}))
            ),
        )
    sent = a.exchange.stats.chunks_sent
    a.tick()
    assert a.exchange.stats.chunks_sent - sent <= a.exchange._chunks_per_tick
    assert len(a.exchange._outbound) <= 64


class BrokenLink:
    """A transport whose link is gone: every call raises."""

    def send(self, channel: str, payload: bytes) -> None:
        raise OSError("link down")

    def poll(self, timeout_s: float) -> list[tuple[str, bytes]]:
        raise OSError("link down")

    def close(self) -> None: ...


def test_a_broken_transport_never_stops_the_caller(tmp_path: Path) -> None:
    robot = Robot("a", tmp_path, BrokenLink(), exchange_config())
    robot.observe(PEOPLE["green"], track_id=1)
    for _ in range(3):
        robot.tick()
    assert robot.exchange.stats.receive_failures == 3
    assert robot.exchange.stats.send_failures == 3  # the announces
    robot.observe(PEOPLE["green"], track_id=1)
    assert len(robot.identities()) == 2


def test_self_merge_record_is_dropped_and_the_rest_of_its_chunk_taken(
    pair: tuple[QueueRadio, Robot, Robot],
) -> None:
    """A merge record naming one cluster twice is meaningless and the store refuses it; before the
    fix the whole chunk was refused, so its observations were asked for again forever."""
    radio, a, _ = pair
    body = codec.unpack(chunk_for("a", "eve", range(1, 4)))
    body["ranges"] = {"eve": [0, 4]}
    body["merges"] = [codec.encode_merge(MergeRecord("eve:c1", "eve:c1", 3.0, "eve", 4))]
    radio.inject("a", "sync", Envelope(KEY, "eve", 0, 60_000).seal(codec.SYNC_CHUNK,
                                                                    codec.pack(body)))
    a.tick()
    assert a.exchange.stats.dropped == {"self_merge": 1}
    assert a.store.version_vector()["eve"] == 4
    for seq in range(1, 4):
        obs_id = observation(seq, PEOPLE["pink"], track_id=1, origin="eve").obs_id
        assert a.store.has_observation(obs_id)
