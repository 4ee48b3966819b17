"""The clustering state's one owner: every part stays consistent through put, fold, rename, drop
and the capacity bound."""

from __future__ import annotations

from collections import deque

import numpy as np

from robot_runtime.clustering.similarity import AttributeSpace
from robot_runtime.clustering.state import ClusterState
from robot_runtime.clustering.table import ClusterTable

SPACE = AttributeSpace()


def table(max_clusters: int = 10) -> ClusterTable:
    return ClusterTable(SPACE.dim, max_clusters, 64, 8, SPACE.encode)


def state(cluster_id: str, members: int = 1, last_seen: float = 0.0) -> ClusterState:
    vector = np.zeros(8, dtype=np.float32)
    vector[hash(cluster_id) % 8] = 1.0
    return ClusterState(cluster_id=cluster_id, summary="s", summary_embedding=vector,
                        votes={"upper_color": {"red": 1.0}}, centroid_sum=vector.astype(float),
                        centroid_weight=1.0, member_count=members, first_seen=0.0,
                        last_seen=last_seen, robots={"r1"}, recent=deque(maxlen=4))


def test_fold_moves_tracks_and_aliases_and_marks_the_survivor_due() -> None:
    t = table()
    a, b = state("r1:c1"), state("r1:c2")
    t.put(a)
    t.put(b)
    t.attach_track(("r1", 5), b)
    t.mark_dirty("r1:c2", 1.0)
    t.fold(a, b, now=3.0)
    assert "r1:c2" not in t and "r1:c2" not in t.index and len(t) == 1
    assert t.resolve("r1:c2") == "r1:c1" and t.live("r1:c2") is a
    assert t.tracks.cluster_of(("r1", 5)) == "r1:c1" and ("r1", 5) in a.tracks
    assert [s.cluster_id for s in t.take_due(3.0, 0.0, None)] == ["r1:c1"]
    assert a.member_count == 2


def test_rename_keeps_tracks_due_summary_and_an_alias() -> None:
    t = table()
    a = state("r2:c9")
    t.put(a)
    t.attach_track(("r2", 1), a)
    t.mark_dirty("r2:c9", 0.0)
    t.rename(a, "r0:c1")
    assert "r2:c9" not in t and t["r0:c1"] is a and t.resolve("r2:c9") == "r0:c1"
    assert t.tracks.cluster_of(("r2", 1)) == "r0:c1" and "r0:c1" in t.index
    assert [s.cluster_id for s in t.take_due(5.0, 1.0, None)] == ["r0:c1"]


def test_a_full_table_drops_the_stalest_small_cluster() -> None:
    t = table(max_clusters=2)
    t.put(state("r1:c1", members=5, last_seen=0.0))
    t.put(state("r1:c2", members=1, last_seen=9.0))
    t.attach_track(("r1", 2), t["r1:c2"])
    t.put(state("r1:c3", members=1, last_seen=10.0))
    assert sorted(s.cluster_id for s in t.states()) == ["r1:c1", "r1:c3"]  # small before big
    assert t.tracks.cluster_of(("r1", 2)) is None


def test_seen_observations_and_summaries_due_are_bounded_and_debounced() -> None:
    t = table()
    t.put(state("r1:c1"))
    t.mark_seen("r1:1", "r1:c1")
    assert t.seen("r1:1") and t.seen_in("r1:1") == "r1:c1" and not t.seen("r1:2")
    t.mark_dirty("r1:c1", 10.0)
    t.mark_dirty("r1:c1", 12.0)  # the first change counts
    assert t.take_due(11.0, 2.0, None) == []
    assert [s.cluster_id for s in t.take_due(12.0, 2.0, None)] == ["r1:c1"]
    assert t.take_due(20.0, 2.0, None) == []  # no longer due


def test_a_held_id_is_never_resolved_away_by_an_old_alias() -> None:
    # r1:c2 is absorbed into r1:c1 (alias c2 -> c1), then c1's state takes c2's id (a peer's
    # merge named c2 the survivor): alias c1 -> c2. The held id must resolve to itself, not
    # around the cycle to an id nobody holds (which let a cluster be matched against itself).
    t = table()
    a, b = state("r1:c1"), state("r1:c2")
    t.put(a)
    t.put(b)
    t.fold(a, b, now=1.0)
    t.rename(a, "r1:c2")
    assert t.resolve("r1:c2") == "r1:c2" and t.live("r1:c2") is a
    assert t.resolve("r1:c1") == "r1:c2" and t.live("r1:c1") is a
    t.put(state("r1:c1"))  # the old id held again: its alias no longer applies
    assert t.live("r1:c1") is t["r1:c1"] and t.live("r1:c1") is not a


def test_a_cluster_folded_into_itself_changes_nothing() -> None:
    t = table()
    a = state("r1:c1", members=2)
    t.put(a)
    t.fold(a, a, now=1.0)
    assert t["r1:c1"] is a and "r1:c1" in t.index and a.member_count == 2 and len(t) == 1
    assert t.resolve("r1:c1") == "r1:c1"
