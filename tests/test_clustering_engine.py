"""The clustering engine in both modes: tracks, thresholds, cannot-links, consolidation, swarm
folding, restart from records, bounds."""

from __future__ import annotations

import numpy as np
import pytest

from robot_runtime.clustering.engine import ClusterEngine, Update
from robot_runtime.config.clustering import ClusteringConfig
from robot_runtime.summaries import ConsensusSummarizer
from tdsp_core.attributes import PersonAttributes as PA
from tdsp_core.errors import InputError
from tests.clustering_fakes import bag_embed, observation

GREEN = PA(presentation="woman", upper_type="t-shirt", upper_color="green",
           lower_type="jeans", lower_color="blue")
RED = PA(presentation="woman", upper_type="t-shirt", upper_color="red",
         lower_type="jeans", lower_color="blue")


def engine(mode: str = "hybrid", robot: str = "r1", **overrides: object) -> ClusterEngine:
    config = ClusteringConfig(mode=mode, **overrides)  # type: ignore[arg-type]
    return ClusterEngine(config, robot, bag_embed, ConsensusSummarizer(), summary_debounce_s=2.0)


@pytest.mark.parametrize("mode", ["paper", "hybrid"])
def test_a_track_stays_in_its_cluster(mode: str) -> None:
    e = engine(mode)
    first = e.assign(observation(1, GREEN, track_id=7))
    second = e.assign(observation(2, GREEN, track_id=7, text="someone"))
    assert first.created and first.cluster_id == "r1:c1"
    assert second.cluster_id == "r1:c1" and second.reason == "track"
    assert second.changed[-1].member_count == 2


@pytest.mark.parametrize("mode", ["paper", "hybrid"])
def test_a_new_track_with_the_same_description_joins(mode: str) -> None:
    e = engine(mode)
    e.assign(observation(1, GREEN, track_id=1))
    result = e.assign(observation(2, GREEN, track_id=2, t=50.0, frame=50))
    assert (result.cluster_id, result.reason) == ("r1:c1", "matched")


def test_hybrid_separates_a_colour_conflict_that_cosine_would_merge() -> None:
    text_a = "a woman in a green t-shirt and blue jeans"
    text_b = "a woman in a red t-shirt and blue jeans"
    paper, hybrid = engine("paper", threshold=0.7), engine("hybrid")
    for e in (paper, hybrid):
        e.assign(observation(1, GREEN, track_id=1, text=text_a))
        e.assign(observation(2, RED, track_id=2, text=text_b, t=30.0, frame=30))
    assert len(paper) == 1  # bag-of-words cosine of the two sentences is high
    assert len(hybrid) == 2


def test_a_cluster_absorbed_into_itself_gives_no_merge_record() -> None:
    e = engine("hybrid")
    cluster_id = e.assign(observation(1, GREEN, track_id=1)).cluster_id
    state = e.table[cluster_id]
    assert e.absorb(state, state, 10.0, "twice the same") is None
    assert len(e) == 1 and e.record(cluster_id) is not None
    assert e.record(cluster_id).member_count == 1  # type: ignore[union-attr]


def test_co_visible_tracks_never_share_a_cluster() -> None:
    e = engine("hybrid")
    a = e.assign(observation(1, GREEN, track_id=1, frame=10), frozenset({2}))
    b = e.assign(observation(2, GREEN, track_id=2, frame=10), frozenset({1}))
    assert a.cluster_id != b.cluster_id
    assert e.consolidate(100.0).merges == ()  # and consolidation keeps them apart
    p = engine("paper")
    p.assign(observation(1, GREEN, track_id=1, frame=10), frozenset({2}))
    assert p.assign(observation(2, GREEN, track_id=2, frame=10), frozenset({1})).reason == "matched"


def test_a_track_the_tracker_says_continues_another_joins_it_on_weaker_evidence() -> None:
    weak = PA(upper_color="green")  # one slot of a short track: below hybrid_threshold
    hinted, plain, paper = engine("hybrid"), engine("hybrid"), engine("paper", threshold=0.99)
    for e in (hinted, plain, paper):
        e.assign(observation(1, GREEN, track_id=1))
    joined = hinted.assign(observation(2, weak, track_id=2, t=4.0, frame=4,
                                       text="someone in green", confidence=0.4), predecessor=1)
    assert (joined.cluster_id, joined.reason) == ("r1:c1", "continued")
    assert "track r1/2 continued track r1/1" in hinted.table["r1:c1"].notes[-1]
    alone = plain.assign(observation(2, weak, track_id=2, t=4.0, frame=4,
                                     text="someone in green", confidence=0.4))
    assert alone.created  # the same view without the hint starts its own cluster
    assert paper.assign(observation(2, weak, track_id=2, t=4.0, frame=4, text="someone in green",
                                    confidence=0.4), predecessor=1).created  # not the paper's rule


def test_a_continuing_track_that_clashes_or_was_seen_beside_it_stays_apart() -> None:
    e = engine("hybrid")
    e.assign(observation(1, GREEN, track_id=1, frame=1))
    clash = e.assign(observation(2, RED, track_id=2, t=4.0, frame=4), predecessor=1)
    assert clash.created  # a confident red against green: the hint does not outweigh it
    beside = e.assign(observation(3, GREEN, track_id=3, frame=6, text="someone in green",
                                  confidence=0.4), frozenset({1}), predecessor=1)
    assert beside.created  # a cannot-link (seen beside track 1) outweighs the hint


def test_consolidation_merges_fragments_and_follows_merges() -> None:
    # A high online threshold leaves fragments; consolidation (lower threshold) merges them.
    e = engine("hybrid", hybrid_threshold=5.0)
    for seq, track in ((1, 1), (2, 2), (3, 3)):
        e.assign(observation(seq, GREEN, track_id=track, t=seq * 10.0, frame=seq * 10))
    e.assign(observation(4, RED, track_id=4, t=40.0, frame=40))
    assert len(e) == 4
    update = e.consolidate(now=50.0)
    assert len(e) == 2
    assert sorted((m.absorbed, m.into) for m in update.merges) == [
        ("r1:c2", "r1:c1"), ("r1:c3", "r1:c1")
    ]
    assert [m.seq for m in update.merges] == [1, 2] and update.merges[0].origin == "r1"
    assert e.resolve("r1:c3") == "r1:c1"
    assert e.record("r1:c1").member_count == 3  # type: ignore[union-attr]
    later = e.assign(observation(5, GREEN, track_id=3, t=60.0, frame=60))
    assert later.cluster_id == "r1:c1" and later.reason == "track"


@pytest.mark.parametrize(("max_clash", "clusters"), [(1.0, 2), (10.0, 1)])
def test_a_fragment_is_not_attached_across_a_confident_clash(max_clash: float,
                                                             clusters: int) -> None:
    # One red view scores above attach_threshold against the only (green) group: the other
    # slots agree and a single view's score is small either way. The clash alone keeps it out.
    e = engine("hybrid", hybrid_threshold=5.0, attach_threshold=1.2, attach_max_clash=max_clash)
    for seq in (1, 2, 3):
        e.assign(observation(seq, GREEN, track_id=seq, t=seq * 10.0, frame=seq * 10))
    e.assign(observation(4, RED, track_id=4, t=40.0, frame=40))
    e.consolidate(now=50.0)
    assert len(e) == clusters


def test_tick_consolidates_on_its_period_and_refreshes_summaries() -> None:
    e = engine("hybrid", hybrid_threshold=5.0, consolidate_every_s=30)
    e.assign(observation(1, GREEN, track_id=1, t=0.0))
    e.assign(observation(2, GREEN, track_id=2, t=1.0))
    assert e.tick(5.0).merges == ()  # first tick starts the period
    assert e.tick(20.0).merges == ()
    update = e.tick(40.0)
    assert len(update.merges) == 1 and len(e) == 1


def test_summary_is_debounced_in_hybrid_and_immediate_in_paper() -> None:
    vague = PA(upper_color="green")
    for mode, expect_now in (("hybrid", False), ("paper", True)):
        e = engine(mode, threshold=0.0, hybrid_threshold=-5.0)
        e.assign(observation(1, vague, track_id=1, t=0.0))
        e.assign(observation(2, GREEN, track_id=1, t=0.5))
        e.assign(observation(3, GREEN, track_id=1, t=1.0))
        summary = e.record("r1:c1").summary  # type: ignore[union-attr]
        assert ("jeans" in summary) is expect_now, mode
        e.tick(10.0)
        assert "jeans" in e.record("r1:c1").summary  # type: ignore[union-attr]


def test_a_contradicting_view_breaks_the_track() -> None:
    e = engine("hybrid", track_break_score=0.0)
    other = PA(presentation="man", upper_type="hoodie", upper_color="red", lower_type="shorts",
               lower_color="white")
    e.assign(observation(1, GREEN, track_id=1, text="a woman in a green t-shirt"))
    moved = e.assign(observation(2, other, track_id=1, text="a man in a red hoodie"))
    assert moved.created and len(e) == 2


def test_merge_remote_joins_the_same_person_and_is_idempotent() -> None:
    mine, peer = engine(robot="r1"), engine(robot="r0")
    mine.assign(observation(1, GREEN, track_id=1))
    members = [observation(1, GREEN, track_id=5, origin="r0", t=3.0)]
    remote = peer.assign(members[0]).changed[-1]  # "r0:c1" < "r1:c1": the remote id survives
    first = mine.merge_remote(remote, members, now=10.0)
    assert first.cluster_id == "r0:c1" and [(m.absorbed, m.into) for m in first.merges] == [
        ("r1:c1", "r0:c1")
    ]
    again = mine.merge_remote(remote, members, now=11.0)
    assert again.reason == "known" and again.merges == ()
    assert mine.record("r0:c1").member_count == 2  # type: ignore[union-attr]
    assert mine.record("r0:c1").robots == frozenset({"r0", "r1"})  # type: ignore[union-attr]


def test_merge_remote_keeps_a_different_person_apart() -> None:
    mine, peer = engine(robot="r1"), engine(robot="r2")
    mine.assign(observation(1, GREEN, track_id=1))
    members = [observation(1, RED, track_id=5, origin="r2", text="a man in red shorts")]
    result = mine.merge_remote(peer.assign(members[0]).changed[-1], members, now=5.0)
    assert result.created and result.cluster_id == "r2:c1" and len(mine) == 2


def test_a_peers_co_visible_tracks_stay_apart_though_they_arrive_as_two_clusters() -> None:
    # the peer saw two people in one frame and kept them apart; here both look like one person
    mine, peer = engine(robot="r1"), engine(robot="r2")
    first = [observation(1, GREEN, track_id=5, origin="r2", frame=40)]
    second = [observation(2, GREEN, track_id=6, origin="r2", frame=40)]
    a = mine.merge_remote(peer.assign(first[0], frozenset({6})).changed[-1], first, now=5.0)
    b = mine.merge_remote(peer.assign(second[0], frozenset({5})).changed[-1], second, now=5.0)
    assert a.cluster_id != b.cluster_id and len(mine) == 2
    assert mine.consolidate(100.0).merges == ()  # the link holds in consolidation too
    # the same two clusters without the shared frame here are one person
    other, peer = engine(robot="r1"), engine(robot="r2")
    apart = [observation(3, GREEN, track_id=6, origin="r2", frame=90)]
    other.merge_remote(peer.assign(first[0], frozenset({6})).changed[-1], first, now=5.0)
    joined = other.merge_remote(peer.assign(apart[0], frozenset({5})).changed[-1], apart,
                                now=5.0)
    assert joined.reason == "matched" and len(other) == 1


def test_a_peers_cluster_between_two_look_alikes_stays_on_its_own_under_a_margin() -> None:
    near = PA(presentation="woman", upper_type="t-shirt", upper_color="green", lower_type="jeans",
              lower_color="blue", hair_length="long")

    def fold(margin: float) -> str:
        mine, peer = engine(robot="r1", remote_margin=margin), engine(robot="r2")
        mine.assign(observation(1, GREEN, track_id=1, frame=1), frozenset({2}))
        mine.assign(observation(2, near, track_id=2, frame=1), frozenset({1}))
        members = [observation(1, GREEN, track_id=5, origin="r2", frame=7)]
        return mine.merge_remote(peer.assign(members[0]).changed[-1], members, now=5.0).reason

    assert fold(0.0) == "matched"  # the best of two near-equal candidates takes it
    assert fold(5.0) == "new"  # no clear lead: kept as its own cluster


@pytest.mark.parametrize("peer_robot", ["r0", "r2"])  # remote id smaller / larger than ours
def test_merge_remote_into_a_full_engine(peer_robot: str) -> None:
    mine, peer = engine(robot="r1", max_clusters=2), engine(robot=peer_robot)
    mine.assign(observation(1, GREEN, track_id=1))
    mine.assign(observation(2, RED, track_id=2, t=9.0, frame=9))
    members = [observation(1, GREEN, track_id=5, origin=peer_robot, t=12.0)]
    result = mine.merge_remote(peer.assign(members[0]).changed[-1], members, now=12.0)
    assert result.reason == "matched" and len(mine) == 2
    survivor = mine.record(result.cluster_id)
    assert survivor is not None and survivor.member_count == 2


def test_load_rebuilds_state_and_continues_ids() -> None:
    first = engine()
    obs = [observation(1, GREEN, track_id=1), observation(2, RED, track_id=2, t=9.0)]
    for o in obs:
        first.assign(o)
    records = first.records()
    members = {"r1:c1": [obs[0]], "r1:c2": [obs[1]]}
    second = engine()
    second.load(records, members)
    assert len(second) == 2
    assert second.assign(observation(3, RED, track_id=2, t=20.0)).cluster_id == "r1:c2"
    fresh = second.assign(observation(4, PA(upper_color="yellow", lower_type="shorts"),
                                      track_id=9, t=21.0, text="yellow shorts"))
    assert fresh.cluster_id == "r1:c3"
    assert second.assign(obs[0]).reason == "duplicate"


def test_state_stays_bounded() -> None:
    e = engine(max_clusters=40, max_tracks=64, max_links_per_track=4, recent_descriptions=3)
    rng = np.random.default_rng(0)
    colors = ("red", "green", "blue", "yellow", "white", "black", "orange", "pink")
    for seq in range(3000):
        attrs = PA(upper_color=colors[int(rng.integers(8))],
                   lower_color=colors[int(rng.integers(8))])
        co = frozenset(int(x) for x in rng.integers(0, 5000, size=6))
        e.assign(observation(seq, attrs, track_id=seq, text=f"person {seq}"), co)
        if seq % 500 == 0:
            e.consolidate(float(seq))
    stats = e.stats()
    assert stats["clusters"] <= 40 and stats["tracks"] <= 64
    assert all(len(s.recent) <= 3 for s in e.table.states())
    assert all(len(s.tracks) <= 64 for s in e.table.states())


def test_bad_embedding_is_input_error() -> None:
    e = engine()
    bad = observation(1, GREEN, track_id=1, embedding=np.array([np.nan, 1.0], np.float32))
    with pytest.raises(InputError, match="finite"):
        e.assign(bad)


def test_apply_merge_of_a_peer() -> None:
    from tdsp_core.types import MergeRecord

    e = engine("hybrid", hybrid_threshold=5.0)  # every observation its own cluster
    for seq in (1, 2, 3):
        e.assign(observation(seq, GREEN, track_id=seq))
    both_known = e.apply_merge(MergeRecord("r1:c2", "r1:c1", 5.0, "r9", 1), now=5.0)
    assert [r.cluster_id for r in both_known.changed] == ["r1:c1"] and len(e) == 2
    assert e.record("r1:c1").member_count == 2  # type: ignore[union-attr]
    assert e.apply_merge(MergeRecord("r1:c2", "r1:c1", 5.0, "r9", 1), now=6.0) == Update()
    renamed = e.apply_merge(MergeRecord("r1:c3", "r0:c7", 7.0, "r9", 2), now=7.0)
    assert [r.cluster_id for r in renamed.changed] == ["r0:c7"]
    assert e.resolve("r1:c3") == "r0:c7" and e.record("r0:c7").member_count == 1  # type: ignore[union-attr]
    later = e.assign(observation(4, GREEN, track_id=3, t=10.0))
    assert later.cluster_id == "r0:c7" and later.reason == "track"


def test_a_peers_merge_that_local_evidence_refutes_is_kept_apart() -> None:
    from tdsp_core.types import MergeRecord

    e = engine("hybrid", hybrid_threshold=5.0)  # every observation its own cluster
    e.assign(observation(1, GREEN, track_id=1, frame=3), frozenset({2}))
    e.assign(observation(2, GREEN, track_id=2, frame=3), frozenset({1}))  # seen together
    e.assign(observation(3, RED, track_id=3, frame=9))
    e.assign(observation(4, GREEN, track_id=4, frame=20))
    linked = MergeRecord("r1:c2", "r1:c1", 5.0, "r9", 1)
    assert e.apply_merge(linked, now=5.0) == Update(kept_apart=(linked,)) and len(e) == 4
    unlike = MergeRecord("r1:c3", "r1:c4", 5.0, "r9", 2)  # a red top and a green one
    assert e.apply_merge(unlike, now=5.0).kept_apart == (unlike,)
    alike = e.apply_merge(MergeRecord("r1:c4", "r1:c1", 5.0, "r9", 3), now=5.0)
    assert alike.kept_apart == () and [r.cluster_id for r in alike.changed] == ["r1:c1"]
    assert len(e) == 3
    trusting = engine("hybrid", hybrid_threshold=5.0, peer_merge_threshold=-1000)
    trusting.assign(observation(3, RED, track_id=3, frame=9))
    trusting.assign(observation(4, GREEN, track_id=4, frame=20))
    assert trusting.apply_merge(MergeRecord("r1:c1", "r1:c2", 5.0, "r9", 2), now=5.0).changed


def test_a_duplicate_observation_changes_nothing_and_names_its_cluster() -> None:
    e = engine("hybrid")
    first = observation(1, GREEN, track_id=1)
    e.assign(first)
    e.assign(observation(2, RED, track_id=2, text="a man in red", t=5.0))
    again = e.assign(first)
    assert (again.cluster_id, again.reason, again.changed) == ("r1:c1", "duplicate", ())
    assert e.record("r1:c1").member_count == 1  # type: ignore[union-attr]
