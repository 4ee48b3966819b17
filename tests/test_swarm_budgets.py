"""Per-peer budgets (robot_runtime/swarm/budgets.py): a key holder cannot starve the others.

Sync time is counted in exchange ticks (each tick is one ``pipeline.exchange_period_s`` on a
robot), which is deterministic; the CPU side is in ``make bench`` (area ``flood``).
"""

from __future__ import annotations

from pathlib import Path

import pytest

from robot_runtime.swarm import codec
from robot_runtime.swarm.auth import Envelope
from robot_runtime.swarm.budgets import PeerBuckets, TokenBucket
from tests.clustering_fakes import PEOPLE
from tests.swarm_flood import honest_sync
from tests.swarm_robots import KEY, QueueRadio, Robot, exchange_config, scripted


def test_a_flooding_peer_does_not_slow_an_honest_sync(tmp_path: Path) -> None:
    alone = honest_sync(tmp_path / "alone", flood=False, people=40)
    flooded = honest_sync(tmp_path / "flooded", flood=True, people=40)
    assert alone.ticks >= 10  # enough chunks for a share to matter
    assert flooded.chunks_to_flooder > 0  # the flooder is served too, within its budget
    assert flooded.ticks <= 1.5 * alone.ticks, (alone, flooded)


def test_chunks_are_shared_round_robin_within_the_per_peer_cap(tmp_path: Path) -> None:
    radio = QueueRadio()
    config = exchange_config(max_message_bytes=2048, chunks_per_tick=6, peer_chunks_per_tick=4)
    a = Robot("a", tmp_path, radio.attach("a"), config)
    for track in range(1, 31):
        a.observe(PEOPLE["green"], track_id=track, text=f"person {track} in green")
    chunks_to: dict[str, int] = {}
    radio.filter = lambda sender, receiver, channel, payload: True
    ports = {}
    for name in ("p", "q"):
        envelope = Envelope(KEY, name, 0, 2048)
        ports[name] = (envelope, radio.attach(name))
        radio.deliver(name, "sync", envelope.seal(
            codec.SYNC_REQUEST, codec.encode_sync_request(codec.SyncRequest("a", {}))))
    a.tick()
    envelope, port = ports["p"]
    for _, wire in port.poll(0):
        opened = envelope.open(wire)
        if opened.kind == codec.SYNC_CHUNK:
            to = codec.chunk_recipient(opened.body)
            chunks_to[to] = chunks_to.get(to, 0) + 1
    assert chunks_to == {"p": 3, "q": 3}  # 6 in all, shared; neither over its cap of 4
    a.close()


def flood_queries(radio: QueueRadio, sender: str, count: int, tick: int) -> None:
    envelope = Envelope(KEY, sender, tick * 1000, 60_000)
    for i in range(count):
        query = codec.encode_query(codec.Query(f"{sender}-{tick}-{i}", "a person in red", 3))
        radio.deliver(sender, "query", envelope.seal(codec.QUERY, query))


def answers_to(radio: QueueRadio, robot: str, inbox: str | None = None) -> int:
    """Answers addressed to ``robot`` waiting in ``inbox`` (default: its own); read, not taken."""
    reader = Envelope(KEY, f"reader-{robot}", 0, 60_000)
    count = 0
    for _, wire in radio.inboxes[inbox or robot]:
        opened = reader.open(wire)
        if opened.kind == codec.ANSWER and codec.decode_answer(opened.body).to == robot:
            count += 1
    return count


def test_queries_are_budgeted_per_peer(tmp_path: Path) -> None:
    radio = QueueRadio()
    config = exchange_config(queries_per_tick=4, peer_queries_per_s=1.0, peer_query_burst=2)
    a = Robot("a", tmp_path, radio.attach("a"), config)
    scripted(a, PEOPLE, ["red", "green"])
    for name in ("flooder", "station"):
        radio.attach(name)
    flood_queries(radio, "flooder", 50, 0)
    flood_queries(radio, "station", 1, 0)
    a.tick()
    assert answers_to(radio, "flooder") == 2  # its burst
    assert answers_to(radio, "station") == 1
    assert a.exchange.stats.dropped["query_budget"] == 48
    radio.inboxes["flooder"].clear()
    radio.inboxes["station"].clear()
    flood_queries(radio, "flooder", 50, 1)
    a.tick()  # 0.1 s later: the flooder's bucket holds 0.1 token, nothing to answer
    assert answers_to(radio, "flooder") == 0
    a.now += 2.0  # two seconds on: one token per second refilled, capped at the burst
    flood_queries(radio, "flooder", 50, 2)
    a.tick()
    assert answers_to(radio, "flooder") == 2
    a.close()


def test_the_tick_total_bounds_queries_from_many_ids(tmp_path: Path) -> None:
    radio = QueueRadio()
    a = Robot("a", tmp_path, radio.attach("a"), exchange_config(queries_per_tick=4))
    scripted(a, PEOPLE, ["red"])
    radio.attach("watcher")
    for sender in range(20):  # a Sybil flood: every id has a fresh bucket
        flood_queries(radio, f"id{sender}", 1, 0)
    a.tick()
    assert sum(answers_to(radio, f"id{sender}", "watcher") for sender in range(20)) == 4
    a.close()


@pytest.mark.parametrize(
    ("steps", "granted"),
    [
        ([0.0, 0.0, 0.0, 0.0], [True, True, True, False]),  # a burst of 3, then empty
        ([0.0, 0.0, 0.0, 0.25, 0.5], [True, True, True, False, True]),  # 2/s: one per 0.5 s
        ([0.0, 0.0, 0.0, 100.0, 100.0, 100.0, 100.0], [True] * 6 + [False]),  # capped at burst
        ([10.0, 10.0, 10.0, 5.0, 9.0], [True, True, True, False, False]),  # clock stepped back
    ],
)
def test_token_bucket(steps: list[float], granted: list[bool]) -> None:
    bucket = TokenBucket(rate=2.0, burst=3.0, tokens=3.0, updated=steps[0])
    assert [bucket.take(now) for now in steps] == granted


def test_peer_buckets_are_bounded_and_separate() -> None:
    buckets = PeerBuckets(rate=1.0, burst=1.0, max_peers=3)
    assert buckets.take("a", 0.0) and not buckets.take("a", 0.0)
    assert buckets.take("b", 0.0)  # another sender has its own bucket
    for sender in "cdefg":
        buckets.take(sender, 0.0)
    assert len(buckets) == 3
