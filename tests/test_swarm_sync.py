"""Exchanges between real stores and engines over an in-process radio: convergence, idempotence,
merge propagation, chunking, resumption, loss and reordering."""

from __future__ import annotations

import random
from pathlib import Path

import pytest

from robot_runtime.config.clustering import ClusteringConfig
from robot_runtime.ports import PeerTransport
from robot_runtime.swarm import chunks, codec
from robot_runtime.swarm.auth import Envelope
from tdsp_core.attributes import PersonAttributes
from tdsp_core.types import MergeRecord
from tests.clustering_fakes import JPEG_1PX, PEOPLE
from tests.swarm_robots import KEY, QueueRadio, Robot, exchange_config, partition, run, scripted


@pytest.fixture
def radio() -> QueueRadio:
    return QueueRadio()


def robots(tmp_path: Path, radio: QueueRadio, names: str,
           clustering: ClusteringConfig | None = None, **config: object) -> list[Robot]:
    made = [Robot(n, tmp_path, radio.attach(n), exchange_config(**config), clustering=clustering)
            for n in names]
    return made


def assert_same_identities(fleet: list[Robot]) -> None:
    first = fleet[0].identities()
    for robot in fleet[1:]:
        other = robot.identities()
        assert set(other) == set(first), f"{robot.robot_id} holds other observations"
        assert partition(other) == partition(first), f"{robot.robot_id} groups differently"
        assert set(other.values()) == set(first.values()), f"{robot.robot_id}: other cluster ids"
        assert robot.store.version_vector() == fleet[0].store.version_vector()


def assert_no_holes(robot: Robot) -> None:
    """Every observation an origin's vector entry claims (nothing is evicted here) is held."""
    held = robot.identities()
    for origin, top in robot.store.version_vector().items():
        merges = {
            m.seq for m in robot.store.merges_after({origin: 0}, 10_000) if m.origin == origin
        }
        for seq in range(1, top + 1):
            assert f"{origin}:{seq}" in held or seq in merges, (
                f"{robot.robot_id}: hole at {origin}:{seq}"
            )


def scripted_three(fleet: list[Robot]) -> None:
    a, b, c = fleet
    scripted(a, PEOPLE, ["green", "red", "black"])
    scripted(b, PEOPLE, ["green", "gray"])
    scripted(c, PEOPLE, ["pink", "red"])


def test_three_robots_converge_to_the_same_identities(tmp_path: Path, radio: QueueRadio) -> None:
    fleet = robots(tmp_path, radio, "abc")
    scripted_three(fleet)
    run(fleet)
    assert_same_identities(fleet)
    groups = partition(fleet[0].identities())
    assert frozenset({"a:1", "a:2", "a:3", "b:1", "b:2", "b:3"}) in groups  # green, seen by a and b
    assert frozenset({"a:4", "a:5", "a:6", "c:4", "c:5", "c:6"}) in groups  # red, seen by a and c
    assert len(groups) == 5  # five people
    for robot in fleet:
        assert robot.store.stats()["observations"] == 21  # nothing duplicated
        assert_no_holes(robot)
        assert robot.store.integrity_errors() == []


def test_receiving_everything_again_changes_nothing(tmp_path: Path, radio: QueueRadio) -> None:
    a, b = robots(tmp_path, radio, "ab")
    scripted(a, PEOPLE, ["green", "red"])
    scripted(b, PEOPLE, ["green", "black"])
    run([a, b])
    before = (
        a.identities(),
        a.store.version_vector(),
        a.store.stats(),
        [(r.cluster_id, r.member_count) for r in a.store.clusters()],
    )
    # a asks b for everything from scratch: b re-serves all of it in fresh envelopes
    radio.inject(
        "b",
        "sync",
        a.exchange._envelope.seal(
            codec.SYNC_REQUEST, codec.encode_sync_request(codec.SyncRequest("b", {}))
        ),
    )
    received = a.exchange.stats.observations_received
    for _ in range(5):
        b.tick()
        a.tick()
    assert a.exchange.stats.chunks_applied >= 2
    assert a.exchange.stats.observations_received == received  # all already held
    after = (
        a.identities(),
        a.store.version_vector(),
        a.store.stats(),
        [(r.cluster_id, r.member_count) for r in a.store.clusters()],
    )
    assert {k: v for k, v in after[2].items() if "bytes" not in k} == {
        k: v for k, v in before[2].items() if "bytes" not in k
    }
    assert after[0] == before[0] and after[1] == before[1] and after[3] == before[3]


def test_a_replayed_chunk_is_dropped(tmp_path: Path, radio: QueueRadio) -> None:
    a, b = robots(tmp_path, radio, "ab")
    scripted(b, PEOPLE, ["green"])
    chunks: list[bytes] = []
    radio.filter = lambda s, r, ch, p: (
        (chunks.append(p) if ch == "sync" and s == "b" else None) or True
    )
    run([a, b])
    assert chunks
    held = a.identities()
    for wire in chunks:
        radio.inject("a", "sync", wire)
    a.tick()
    assert a.exchange.stats.dropped.get("replayed", 0) == len(chunks)
    assert a.identities() == held


def test_merge_records_travel_a_to_b_to_c(tmp_path: Path, radio: QueueRadio) -> None:
    """A cluster absorbed at a (after c already holds it) is absorbed at c, via b only (robots
    that apply every peer's merge: a's merge of two unlike people is taken on trust)."""
    trusting = ClusteringConfig(peer_merge_threshold=-1000)
    a, b, c = fleet = robots(tmp_path, radio, "abc", clustering=trusting)
    radio.cut.add(frozenset("ac"))
    scripted(a, PEOPLE, ["green", "black"])
    run(fleet)
    assert len(partition(c.identities())) == 2
    green, black = a.engine.resolve("a:c1"), a.engine.resolve("a:c2")
    # a decides (as its consolidation pass would) that the two are one person
    merge = MergeRecord(black, green, a.now, "a", a.store.next_seq())
    update = a.engine.apply_merge(merge, a.now)
    a.store.commit(clusters=update.changed, merges=(merge, *update.merges))
    run(fleet)
    assert c.exchange.stats.merges_received >= 1
    assert len(partition(c.identities())) == 1
    assert set(c.identities().values()) == {green}
    assert c.engine.resolve(black) == green  # the engine follows too: new data lands there
    assert_same_identities(fleet)


def test_a_merge_that_peers_evidence_refutes_travels_but_folds_nothing(
    tmp_path: Path, radio: QueueRadio
) -> None:
    """a (which applies every merge) merges a green and a black top; b and c hold the record
    (and pass it on) but keep the two people apart, and a's own store stays merged."""
    trusting = ClusteringConfig(peer_merge_threshold=-1000)
    a, b, c = fleet = [Robot(n, tmp_path, radio.attach(n), exchange_config(),
                             clustering=trusting if n == "a" else None) for n in "abc"]
    radio.cut.add(frozenset("ac"))
    scripted(a, PEOPLE, ["green", "black"])
    run(fleet)
    green, black = a.engine.resolve("a:c1"), a.engine.resolve("a:c2")
    merge = MergeRecord(black, green, a.now, "a", a.store.next_seq())
    update = a.engine.apply_merge(merge, a.now)
    a.store.commit(clusters=update.changed, merges=(merge, *update.merges))
    run(fleet)
    assert len(partition(a.identities())) == 1
    for robot in (b, c):
        assert len(partition(robot.identities())) == 2, robot.robot_id
        assert robot.status.snapshot()["counters"]["remote_kept_apart"] >= 1
        assert robot.store.version_vector() == a.store.version_vector()  # held: not asked again
    counters = b.status.snapshot()["counters"]
    b.sink.apply_remote([], [merge])  # forwarded again by another peer: held, not re-judged
    assert b.status.snapshot()["counters"] == counters
    assert len(partition(b.identities())) == 2


def test_chunks_stay_under_the_bound_and_a_cut_sync_resumes(
    tmp_path: Path, radio: QueueRadio
) -> None:
    a, b = robots(tmp_path, radio, "ab", max_message_bytes=2048)
    for track in range(1, 13):  # 12 people x 3 views: many chunks at 2 kB
        person = list(PEOPLE)[track % len(PEOPLE)]
        for _ in range(3):
            b.observe(
                PEOPLE[person],
                track_id=track,
                text=f"person number {track} {PEOPLE[person].upper_color}",
            )
    sizes: list[int] = []
    radio.filter = lambda s, r, ch, p: sizes.append(len(p)) is None
    for _ in range(50):  # until a has applied a few chunks, then the encounter ends
        a.tick()
        b.tick()
        if a.exchange.stats.chunks_applied >= 2:
            break
    radio.cut.add(frozenset("ab"))
    for _ in range(5):
        a.tick()
        b.tick()
    partial = len(a.identities())
    assert 0 < partial < 36
    assert_no_holes(a)
    radio.cut.clear()
    run([a, b])
    assert len(a.identities()) == 36
    assert max(sizes) <= 2048
    assert a.exchange.stats.chunks_applied >= 8
    assert_same_identities([a, b])


def test_lost_and_reordered_chunks_never_leave_holes(tmp_path: Path, radio: QueueRadio) -> None:
    a, b, c = fleet = robots(tmp_path, radio, "abc", max_message_bytes=2048)
    for robot, base in ((b, 0), (c, 100)):
        for track in range(1, 9):
            for _ in range(3):
                robot.observe(
                    PEOPLE[list(PEOPLE)[track % 5]],
                    track_id=base + track,
                    text=f"{robot.robot_id} person {track}",
                )
    rng = random.Random(7)
    held: list[tuple[str, str, bytes]] = []

    def lossy(sender: str, robot: str, channel: str, payload: bytes) -> bool:
        if channel != "sync":
            return True
        if rng.random() < 0.3:
            return False  # lost
        held.append((robot, channel, payload))  # delivered later, shuffled
        return False

    radio.filter = lossy
    for _ in range(40):
        for robot in fleet:
            robot.tick()
        rng.shuffle(held)
        for robot_id, channel, payload in held[: len(held) // 2 + 1]:
            radio.inject(robot_id, channel, payload)
        del held[: len(held) // 2 + 1]
        for robot in fleet:
            assert_no_holes(robot)
    assert sum(r.exchange.stats.ranges_skipped for r in fleet) > 0  # the rule was exercised
    radio.filter = None
    run(fleet, ticks=400)
    for robot in fleet:
        assert_no_holes(robot)
        assert robot.store.stats()["observations"] == 48
    assert_same_identities(fleet)


def test_robots_out_of_range_do_not_sync(tmp_path: Path, radio: QueueRadio) -> None:
    a, b = robots(tmp_path, radio, "ab")
    b.pose = (10.0, 0.0, 0.0)
    scripted(a, PEOPLE, ["green"])
    run([a, b], ticks=10, until_quiet=False)
    assert b.identities() == {} and b.exchange.stats.syncs_requested == 0
    assert b.exchange.in_range() == []
    b.pose = (2.0, 0.0, 0.0)
    run([a, b])
    assert len(b.identities()) == 3


def test_cooldown_limits_syncs_per_pair(tmp_path: Path, radio: QueueRadio) -> None:
    a, b = robots(tmp_path, radio, "ab", cooldown_s=30.0)
    scripted(a, PEOPLE, ["green"])
    run([a, b], ticks=5, until_quiet=False)
    assert b.exchange.stats.syncs_requested == 1
    a.observe(PEOPLE["red"], track_id=9)
    run([a, b], ticks=20, until_quiet=False)  # 2 s later: still cooling down
    assert b.exchange.stats.syncs_requested == 1 and len(b.identities()) == 3
    b.now += 30.0
    run([a, b], ticks=5, until_quiet=False)
    assert b.exchange.stats.syncs_requested == 2 and len(b.identities()) == 4


@pytest.mark.parametrize("share", [False, True])
def test_thumbnails_travel_only_when_shared(tmp_path: Path, radio: QueueRadio, share: bool) -> None:
    a, b = robots(tmp_path, radio, "ab", share_images=share, max_message_bytes=8192)
    for _ in range(2):
        a.observe(PEOPLE["green"], track_id=1, thumbnail=JPEG_1PX)
    big = JPEG_1PX + bytes(10_000)  # stored (< 12 kB), but larger than a message here
    a.observe(PEOPLE["red"], track_id=2, thumbnail=big)
    assert a.store.thumbnail(a.identities()["a:3"]) == big
    run([a, b])
    assert len(b.identities()) == 3  # the big one's observation travels without its image
    assert b.store.thumbnail(b.identities()["a:1"]) == (JPEG_1PX if share else None)
    assert b.store.thumbnail(b.identities()["a:3"]) is None
    assert a.exchange.stats.send_failures == 0


def station(radio: QueueRadio) -> tuple[Envelope, PeerTransport]:
    """A base station with a fresh id (a reused id with a reused counter would be a replay)."""
    name = f"station-{len(radio.inboxes)}-{radio.delivered}"
    return Envelope(KEY, name, 0, 60_000), radio.attach(name)


def ask(radio: QueueRadio, robot: Robot, text: str, k: int = 2) -> list[dict]:
    envelope, port = station(radio)
    port.send("query", envelope.seal(codec.QUERY, codec.encode_query(codec.Query("q1", text, k))))
    robot.tick()
    answers = []
    for _, wire in port.poll(0):
        opened = envelope.open(wire)
        if opened.kind == codec.ANSWER:
            answers.append(codec.decode_answer(opened.body))
    port.close()
    assert len(answers) == 1 and answers[0].qid == "q1" and answers[0].to == envelope.sender
    return answers[0].results


@pytest.mark.parametrize("share", [False, True])
def test_query_answers_carry_thumbnails_only_when_shared(
    tmp_path: Path, radio: QueueRadio, share: bool
) -> None:
    (a,) = robots(tmp_path, radio, "a", share_images=share)
    a.observe(PEOPLE["green"], track_id=1, thumbnail=JPEG_1PX)
    a.observe(PEOPLE["red"], track_id=2)
    results = ask(radio, a, "a woman with long hair in a green t-shirt and blue jeans")
    assert results[0]["cluster_id"] == a.identities()["a:1"] and len(results) == 2
    assert results[0]["thumbnail"] == (JPEG_1PX if share else None)


def test_an_answer_too_big_for_a_message_goes_without_images(
    tmp_path: Path, radio: QueueRadio
) -> None:
    (a,) = robots(tmp_path, radio, "a", share_images=True)
    for track, name in enumerate(PEOPLE, 1):  # 5 x 11 kB of thumbnails > 60 kB with the rest
        a.observe(PEOPLE[name], track_id=track, thumbnail=JPEG_1PX + bytes(11_500))
    a.observe(  # a sixth person, unlike the five
        PersonAttributes(presentation="man", upper_type="jacket", upper_color="yellow",
                         lower_type="shorts", lower_color="white"),
        track_id=9,
        text="someone else entirely",
        thumbnail=JPEG_1PX + bytes(11_500),
    )
    results = ask(radio, a, "green t-shirt", k=6)
    assert len(results) == 6 and all(r["thumbnail"] is None for r in results)
    assert a.exchange.stats.send_failures == 0
    assert ask(radio, a, "green t-shirt", k=1)[0]["thumbnail"] is not None


def test_a_failing_query_handler_is_counted(tmp_path: Path, radio: QueueRadio) -> None:
    (a,) = robots(tmp_path, radio, "a")

    def broken(text: str, k: int) -> list[dict]:
        raise RuntimeError("index is being rebuilt")

    a.exchange._query_handler = broken
    envelope, port = station(radio)
    port.send("query", envelope.seal(codec.QUERY, codec.encode_query(codec.Query("q", "x", 1))))
    a.tick()
    assert a.exchange.stats.dropped == {"query_failed": 1}
    a.observe(PEOPLE["green"], track_id=1)  # still perceiving


def test_store_reads_truncated_per_chunk_still_cover_everything(
    tmp_path: Path, radio: QueueRadio, monkeypatch: pytest.MonkeyPatch
) -> None:
    """With the store read in slices of 4 events, ranges only claim what was read."""
    monkeypatch.setattr(chunks, "FETCH_LIMIT", 4)
    a, b = robots(tmp_path, radio, "ab")
    for track in range(1, 11):
        for _ in range(3):
            b.observe(PEOPLE[list(PEOPLE)[track % 5]], track_id=track, text=f"visitor {track}")
    run([a, b])
    assert len(a.identities()) == 30
    assert_no_holes(a)
    assert_same_identities([a, b])
