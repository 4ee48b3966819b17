"""Every merge the engine decides leaves an explanation with the surviving cluster: the slots
that matched, the score and the threshold that decided; bounded, persisted, restored."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from robot_runtime.clustering.engine import ClusterEngine
from robot_runtime.config.clustering import ClusteringConfig
from robot_runtime.summaries import ConsensusSummarizer
from storage.limits import StoreLimits
from storage.store import Store
from tdsp_core.types import MERGE_NOTES_KEPT, MergeRecord
from tests.clustering_fakes import PEOPLE, bag_embed, observation


def engine(robot: str = "r1", **overrides: object) -> ClusterEngine:
    config = ClusteringConfig(**overrides)  # type: ignore[arg-type]
    return ClusterEngine(config, robot, bag_embed, ConsensusSummarizer())


def test_a_new_track_joining_by_similarity_names_its_slots_and_score() -> None:
    e = engine()
    e.assign(observation(1, PEOPLE["green"], track_id=1, t=1.0))
    e.assign(observation(2, PEOPLE["green"], track_id=1, t=2.0))
    joined = e.assign(observation(3, PEOPLE["green"], track_id=2, t=3.0))
    assert joined.reason == "matched" and joined.score is not None
    (note,) = e.record(joined.cluster_id).merge_notes  # type: ignore[union-attr]
    assert note.startswith("track r1/2 joined: same ")
    assert "upper_color=green" in note and "lower_type=jeans" in note
    assert f"= {joined.score:.2f} >= {e.config.hybrid_threshold:.2f}" in note
    assert "x evidence" in note
    # a track's own later views are not merges
    e.assign(observation(4, PEOPLE["green"], track_id=2, t=4.0))
    assert len(e.record(joined.cluster_id).merge_notes) == 1  # type: ignore[union-attr]


def test_a_conflicting_slot_is_named() -> None:
    e = engine(hybrid_threshold=0.5)
    e.assign(observation(1, PEOPLE["green"], track_id=1))
    other = replace(PEOPLE["green"], shoes_color="white")
    e.assign(observation(2, replace(PEOPLE["green"], shoes_color="black"), track_id=1))
    joined = e.assign(observation(3, other, track_id=2))
    assert joined.reason == "matched"
    (note,) = e.record(joined.cluster_id).merge_notes  # type: ignore[union-attr]
    assert "differ shoes_color white/black" in note


def test_consolidation_merges_are_explained_with_their_linkage() -> None:
    e = engine(hybrid_threshold=5.0)  # fragments online, merged by consolidation
    for i, name in enumerate(["green", "green", "green", "red"]):
        e.assign(observation(i + 1, PEOPLE[name], track_id=i + 1, t=float(i)))
    update = e.consolidate(now=10.0)
    assert {(m.absorbed, m.into) for m in update.merges} == {("r1:c2", "r1:c1"),
                                                           ("r1:c3", "r1:c1")}
    notes = e.record("r1:c1").merge_notes  # type: ignore[union-attr]
    assert [n.split(":")[0:2] for n in notes] == [["r1", "c2 merged"], ["r1", "c3 merged"]]
    for note in notes:
        assert "upper_color=green" in note
        assert "consolidation: mean score to its group of 3" in note
        assert note.endswith(f">= {e.config.consolidate_threshold:.2f}")
    assert e.record("r1:c4").merge_notes == ()  # type: ignore[union-attr]


def test_an_attachment_is_explained_with_its_score_and_lead() -> None:
    e = engine(hybrid_threshold=5.0, consolidate_threshold=4.9, attach_threshold=1.0)
    for seq in range(1, 4):  # one track, three views: a larger cluster
        e.assign(observation(seq, PEOPLE["green"], track_id=1, t=float(seq)))
    e.assign(observation(4, PEOPLE["green"], track_id=2, t=4.0))  # a one-view fragment
    update = e.consolidate(now=10.0)
    assert [(m.absorbed, m.into) for m in update.merges] == [("r1:c2", "r1:c1")]
    (note,) = e.record("r1:c1").merge_notes  # type: ignore[union-attr]
    assert note.startswith("r1:c2 merged: same ")
    assert "fragment r1:c2 attached: best score" in note
    assert note.endswith(">= 1.00, no other candidate")


def test_a_peer_cluster_merged_on_arrival_is_explained() -> None:
    mine, peer = engine("r1"), engine("r0")
    mine.assign(observation(1, PEOPLE["red"], track_id=1))
    remote_obs = observation(1, PEOPLE["red"], track_id=4, origin="r0", t=5.0)
    remote = peer.assign(remote_obs).changed[-1]
    result = mine.merge_remote(remote, [remote_obs], now=6.0)
    assert result.reason == "matched" and result.cluster_id == "r0:c1"
    (note,) = mine.record("r0:c1").merge_notes  # type: ignore[union-attr]
    assert note.startswith("swarm cluster r0:c1 and r1:c1 merged: same ")
    assert "upper_color=red" in note and f">= {mine.config.remote_threshold:.2f}" in note


def test_a_peers_merge_record_is_explained_as_its_decision() -> None:
    e = engine(hybrid_threshold=5.0)
    for i in range(2):
        e.assign(observation(i + 1, PEOPLE["gray"], track_id=i + 1))
    e.apply_merge(MergeRecord("r1:c2", "r1:c1", 9.0, "r3", 7), now=9.0)
    (note,) = e.record("r1:c1").merge_notes  # type: ignore[union-attr]
    assert note.startswith("r1:c2 merged: same ")
    assert note.endswith("merge decided by r3 (r1:c2 into r1:c1)")


def test_the_explanations_are_bounded_and_keep_the_latest() -> None:
    e = engine(hybrid_threshold=5.0, attach_max_views=0)
    for i in range(3 * MERGE_NOTES_KEPT):
        e.assign(observation(i + 1, PEOPLE["green"], track_id=i + 1, t=float(i)))
    for i in range(2, 3 * MERGE_NOTES_KEPT + 1):  # one merge at a time, each explained
        e.apply_merge(MergeRecord(f"r1:c{i}", "r1:c1", 50.0 + i, "r2", i), now=50.0 + i)
    notes = e.record("r1:c1").merge_notes  # type: ignore[union-attr]
    assert len(notes) == MERGE_NOTES_KEPT
    assert notes[-1].startswith(f"r1:c{3 * MERGE_NOTES_KEPT} merged")


def test_explanations_survive_a_store_reopen_and_a_restart(tmp_path: Path) -> None:
    path = tmp_path / "store.sqlite"
    with Store.open(path, StoreLimits(), "r1") as store:
        e = ClusterEngine(ClusteringConfig(hybrid_threshold=5.0), "r1", bag_embed,
                          ConsensusSummarizer(), next_seq=store.next_seq)
        for i, name in enumerate(["green", "green", "red"]):
            obs = observation(store.next_seq(), PEOPLE[name], track_id=i + 1, t=float(i))
            step = e.assign(obs)
            store.commit(observations=[(obs, step.cluster_id)], clusters=step.changed)
        update = e.consolidate(now=10.0)
        store.commit(clusters=update.changed, merges=update.merges)
        expected = e.record("r1:c1").merge_notes  # type: ignore[union-attr]
        assert len(expected) == 1
    with Store.open_readonly(path) as reader:
        assert reader.get_cluster("r1:c2").merge_notes == expected  # type: ignore[union-attr]
    with Store.open(path, StoreLimits(), "r1") as store:
        restarted = engine(hybrid_threshold=5.0)
        clusters = store.clusters()
        restarted.load(clusters, {c.cluster_id: store.members(c.cluster_id) for c in clusters})
        assert restarted.record("r1:c1").merge_notes == expected  # type: ignore[union-attr]
