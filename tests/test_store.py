"""The SQLite cluster store: records round-trip, merges resolve, exchange support, migrations."""

from __future__ import annotations

import sqlite3
import threading
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from storage import codec
from storage.limits import StoreLimits
from storage.migrations import LATEST_VERSION
from storage.store import Store
from tdsp_core.errors import InputError, StoreError
from tdsp_core.types import MergeRecord
from tests.support.store_factory import make_cluster, make_observation, unit


@pytest.fixture
def store(tmp_path: Path) -> Store:
    opened = Store.open(tmp_path / "s.sqlite", StoreLimits(), "r1")
    yield opened
    opened.close()


def test_observation_round_trip(store: Store) -> None:
    obs = make_observation(store.next_seq(), thumbnail=b"\xff\xd8jpeg")
    store.add_observation(obs, "r1:c1")
    (back,) = store.members("r1:c1")
    assert (back.obs_id, back.origin, back.seq, back.track_id, back.frame) == (
        obs.obs_id,
        obs.origin,
        obs.seq,
        obs.track_id,
        obs.frame,
    )
    assert back.box == obs.box and back.text == obs.text and back.attributes == obs.attributes
    assert back.thumbnail == obs.thumbnail
    assert float(back.embedding @ obs.embedding) > 0.9999
    assert store.has_observation(obs.obs_id) and not store.has_observation("r1:999")
    assert back.slot_confidence == {}


def test_slot_confidences_round_trip_and_are_checked(store: Store) -> None:
    obs = replace(make_observation(store.next_seq()),
                  slot_confidence={"upper_color": 0.9123, "lower_type": 0.61})
    store.add_observation(obs, "r1:c1")
    (back,) = store.members("r1:c1")
    assert back.slot_confidence == {"upper_color": 0.912, "lower_type": 0.61}
    for bad in ({"upper_color": 1.5}, {"mood": 0.5}):
        with pytest.raises(InputError):
            store.add_observation(replace(obs, obs_id="r1:99", seq=99, slot_confidence=bad),
                                  "r1:c1")


@pytest.mark.parametrize("dtype", ["float16", "int8"])
def test_embedding_codec_is_compact_and_close(dtype: str) -> None:
    vector = unit(np.random.default_rng(3))
    blob, scale = codec.encode_embedding(vector, dtype)
    assert len(blob) == vector.size * (2 if dtype == "float16" else 1)
    back = codec.decode_embedding(blob, scale)
    assert float(back @ vector) > (0.9999 if dtype == "float16" else 0.999)
    assert abs(float(np.linalg.norm(back)) - 1.0) < 1e-5


@pytest.mark.parametrize("bad", [np.zeros((2, 3)), np.array([np.nan, 1.0]), np.array([])])
def test_bad_embeddings_are_input_errors(store: Store, bad: np.ndarray) -> None:
    obs = make_observation(1, embedding=bad)
    with pytest.raises(InputError, match="embedding"):
        store.add_observation(obs, "r1:c1")
    assert store.stats()["observations"] == 0


def test_unknown_cluster_is_created_then_replaced(store: Store) -> None:
    rng = np.random.default_rng(0)
    for _ in range(3):
        store.add_observation(make_observation(store.next_seq(), rng=rng), "r1:c1")
    provisional = store.get_cluster("r1:c1")
    assert provisional is not None and provisional.member_count == 3
    assert provisional.first_seen == 1.0 and provisional.last_seen == 3.0
    assert provisional.robots == frozenset({"r1"})
    record = make_cluster("r1:c1", rng=rng, t=3.0, members=3)
    store.put_cluster(record)
    stored = store.get_cluster("r1:c1")
    assert stored is not None and stored.summary == record.summary
    assert stored.revision > provisional.revision
    assert len(store.members("r1:c1")) == 3  # members untouched by put_cluster


def test_put_cluster_revision_increases(store: Store) -> None:
    rng = np.random.default_rng(0)
    store.put_cluster(make_cluster("r1:c1", rng=rng))
    first = store.get_cluster("r1:c1")
    store.put_cluster(make_cluster("r1:c1", rng=rng))
    second = store.get_cluster("r1:c1")
    assert first is not None and second is not None and second.revision == first.revision + 1
    assert [c.cluster_id for c in store.clusters()] == ["r1:c1"]


def test_duplicate_observation_is_ignored(store: Store) -> None:
    obs = make_observation(store.next_seq())
    store.add_observations([(obs, "r1:c1"), (obs, "r1:c1")])
    store.add_observation(obs, "r1:c1")
    assert store.stats()["observations"] == 1
    assert store.get_cluster("r1:c1").member_count == 1


def test_merge_moves_members_and_redirects(store: Store) -> None:
    rng = np.random.default_rng(0)
    store.add_observations([(make_observation(store.next_seq(), rng=rng), "r1:c1")])
    store.add_observations(
        [(make_observation(store.next_seq(), rng=rng, origin="r1"), "r1:c2") for _ in range(2)]
    )
    store.add_observation(make_observation(1, origin="r2", rng=rng), "r1:c2")
    store.record_merge(MergeRecord("r1:c2", "r1:c1", 9.0, "r1", store.next_seq()))
    merged = store.get_cluster("r1:c2")
    assert merged is not None and merged.cluster_id == "r1:c1"
    assert merged.member_count == 4 and merged.robots == frozenset({"r1", "r2"})
    assert [c.cluster_id for c in store.clusters()] == ["r1:c1"]
    # anything later addressed to the absorbed id lands in the absorber
    store.add_observation(make_observation(store.next_seq(), rng=rng), "r1:c2")
    ids = [o.obs_id for o in store.members("r1:c1")]
    assert len(ids) == 5 and [o.obs_id for o in store.members("r1:c2")] == ids
    store.put_cluster(make_cluster("r1:c2", rng=rng))  # stale record of a merged cluster
    assert [c.cluster_id for c in store.clusters()] == ["r1:c1"]


def test_merge_chains_resolve_and_repeat_idempotently(store: Store) -> None:
    rng = np.random.default_rng(0)
    for i in range(1, 5):
        store.add_observation(make_observation(store.next_seq(), rng=rng), f"r1:c{i}")
    merges = [
        MergeRecord("r1:c1", "r1:c2", 1.0, "r1", store.next_seq()),
        MergeRecord("r1:c2", "r1:c3", 2.0, "r1", store.next_seq()),
        MergeRecord("r1:c3", "r1:c4", 3.0, "r1", store.next_seq()),
    ]
    for merge in merges + merges:  # every record twice
        store.record_merge(merge)
    assert {store.resolve(f"r1:c{i}") for i in range(1, 5)} == {"r1:c4"}
    assert store.get_cluster("r1:c1").member_count == 4
    assert store.stats()["merges"] == 3 and store.stats()["observations"] == 4


def test_conflicting_merges_converge_in_any_order(tmp_path: Path) -> None:
    # robot r1 merged b into a, robot r2 merged b into c: both orders end in the same clusters
    records = [MergeRecord("x:b", "x:a", 1.0, "r1", 1), MergeRecord("x:b", "x:c", 1.0, "r2", 1)]
    outcomes = []
    for name, order in (("one", records), ("two", records[::-1])):
        store = Store.open(tmp_path / f"{name}.sqlite", StoreLimits(), "r9")
        rng = np.random.default_rng(0)
        for seq, cid in enumerate(("x:a", "x:b", "x:c"), start=1):
            store.add_observation(make_observation(seq, origin="x", rng=rng), cid)
        for merge in order:
            store.record_merge(merge)
        outcomes.append(({store.resolve(c) for c in ("x:a", "x:b", "x:c")}, store.stats()))
        store.close()
    assert outcomes[0][0] == outcomes[1][0] == {"x:a"}
    assert outcomes[0][1]["observations"] == outcomes[1][1]["observations"] == 3


def test_merge_into_unknown_cluster_takes_over_the_record(store: Store) -> None:
    store.add_observation(make_observation(store.next_seq()), "r1:c1")
    store.record_merge(MergeRecord("r1:c1", "r2:c7", 5.0, "r2", 3))
    record = store.get_cluster("r1:c1")
    assert record is not None and record.cluster_id == "r2:c7" and record.member_count == 1
    with pytest.raises(InputError):
        store.record_merge(MergeRecord("r1:c1", "r1:c1", 5.0, "r1", store.next_seq()))


def test_version_vector_and_deltas(store: Store) -> None:
    rng = np.random.default_rng(0)
    mine = [make_observation(store.next_seq(), rng=rng) for _ in range(5)]
    theirs = [make_observation(s, origin="r2", rng=rng) for s in (1, 2, 3)]
    store.add_observations([(o, "r1:c1") for o in mine] + [(o, "r2:c1") for o in theirs])
    store.record_merge(MergeRecord("r2:c1", "r1:c1", 9.0, "r1", store.next_seq()))
    assert store.version_vector() == {"r1": 6, "r2": 3}
    delta = store.observations_after({"r1": 3, "r2": 3}, limit=100)
    assert [o.obs_id for o, _ in delta] == ["r1:4", "r1:5"]
    assert {cid for _, cid in delta} == {"r1:c1"}
    assert [o.obs_id for o, _ in store.observations_after({}, limit=4)] == [
        "r1:1",
        "r1:2",
        "r1:3",
        "r1:4",
    ]
    assert [m.seq for m in store.merges_after({"r1": 5}, 10)] == [6]
    assert store.merges_after({"r1": 6}, 10) == []


def test_sequence_survives_reopen(tmp_path: Path) -> None:
    path = tmp_path / "s.sqlite"
    store = Store.open(path, StoreLimits(), "r1")
    for _ in range(3):
        store.add_observation(make_observation(store.next_seq()), "r1:c1")
    store.next_seq()  # handed out but never stored
    store.close()
    again = Store.open(path, StoreLimits(), "r1")
    assert again.next_seq() >= 4
    again.close()


def test_schema_is_migrated_and_recorded(store: Store) -> None:
    conn = sqlite3.connect(store.path)
    versions = [r[0] for r in conn.execute("SELECT version FROM schema_migrations")]
    assert versions == list(range(1, LATEST_VERSION + 1))
    assert conn.execute("PRAGMA user_version").fetchone()[0] == LATEST_VERSION
    assert conn.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    conn.close()


def test_readonly_reader_sees_commits_and_cannot_write(store: Store) -> None:
    reader = Store.open_readonly(store.path)
    assert reader.stats()["observations"] == 0
    store.add_observation(make_observation(store.next_seq()), "r1:c1")
    assert reader.stats()["observations"] == 1 and reader.get_cluster("r1:c1") is not None
    with pytest.raises(sqlite3.OperationalError, match="readonly"):
        reader._conn.execute("DELETE FROM observations")
    assert not hasattr(reader, "add_observation")
    reader.close()


def test_reader_never_blocks_the_writer(store: Store) -> None:
    # a reader holding an open read transaction while the writer keeps committing
    reader = Store.open_readonly(store.path)
    reader._conn.execute("BEGIN")
    reader._conn.execute("SELECT count(*) FROM observations").fetchone()
    errors: list[BaseException] = []

    def write() -> None:
        try:
            for _ in range(50):
                store.add_observation(make_observation(store.next_seq()), "r1:c1")
        except BaseException as error:  # surfaced below
            errors.append(error)

    writer = threading.Thread(target=write)
    writer.start()
    writer.join(timeout=30)
    assert not writer.is_alive() and errors == []
    reader._conn.execute("COMMIT")
    assert reader.stats()["observations"] == 50
    reader.close()


def test_int8_store_round_trip(tmp_path: Path) -> None:
    store = Store.open(tmp_path / "s.sqlite", StoreLimits(embedding_dtype="int8"), "r1")
    obs = make_observation(store.next_seq())
    store.add_observation(obs, "r1:c1")
    (back,) = store.members("r1:c1")
    assert float(back.embedding @ obs.embedding) > 0.999
    store.close()


def test_commit_is_one_step_and_the_core_has_the_last_word(store: Store) -> None:
    rng = np.random.default_rng(0)
    obs = [make_observation(store.next_seq(), rng=rng) for _ in range(3)]
    record = make_cluster("r1:c1", rng=rng, t=3.0, members=3)  # the core counted these 3
    store.commit(observations=[(o, "r1:c1") for o in obs], clusters=[record])
    stored = store.get_cluster("r1:c1")
    assert stored is not None and stored.member_count == 3 and stored.summary == record.summary
    bad = make_observation(store.next_seq(), embedding=np.array([np.inf, 0.0]))
    with pytest.raises(InputError):
        store.commit(observations=[(make_observation(store.next_seq()), "r1:c2"), (bad, "r1:c2")])
    assert store.get_cluster("r1:c2") is None  # all or nothing


def test_commit_applies_merges_before_the_cores_records(store: Store) -> None:
    rng = np.random.default_rng(0)
    for cid in ("r1:a", "r1:a", "r1:b"):
        store.add_observation(make_observation(store.next_seq(), rng=rng), cid)
    survivor = make_cluster("r1:a", rng=rng, t=3.0, members=3)  # the core's count after merging
    store.commit(
        merges=[MergeRecord("r1:b", "r1:a", 3.0, "r1", store.next_seq())],
        clusters=[survivor, make_cluster("r1:b", rng=rng)],  # a record of the absorbed: ignored
    )
    assert [(c.cluster_id, c.member_count) for c in store.clusters()] == [("r1:a", 3)]
    assert len(store.members("r1:b")) == 3


def test_a_merge_kept_apart_is_held_and_passed_on_but_folds_nothing(store: Store) -> None:
    rng = np.random.default_rng(0)
    for cid in ("r1:a", "r1:b"):
        store.add_observation(make_observation(store.next_seq(), rng=rng), cid)
    refused = MergeRecord("r1:b", "r1:a", 3.0, "r9", 4)
    store.commit(kept_apart=[refused])
    assert sorted(c.cluster_id for c in store.clusters()) == ["r1:a", "r1:b"]
    assert store.get_cluster("r1:b").cluster_id == "r1:b"  # type: ignore[union-attr]
    assert store.version_vector()["r9"] == 4  # held: not asked for again
    assert store.has_merge("r9", 4) and not store.has_merge("r9", 5)
    assert store.merges_after({}, 10) == [refused]  # and offered to other peers
    store.commit(merges=[refused])  # the same record later: already held, still not applied
    assert len(store.clusters()) == 2
    with pytest.raises(InputError):
        store.commit(kept_apart=[MergeRecord("r1:a", "r1:a", 3.0, "r9", 5)])


def test_pending_migrations_are_applied_at_open_in_order(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from storage import migrations

    path = tmp_path / "s.sqlite"
    Store.open(path, StoreLimits(), "r1").close()
    extra = migrations.Migration(
        LATEST_VERSION + 1, "test: an index", ("CREATE INDEX observations_by_t ON observations(t)",)
    )
    monkeypatch.setattr(migrations, "MIGRATIONS", (*migrations.MIGRATIONS, extra))
    monkeypatch.setattr(migrations, "LATEST_VERSION", extra.version)
    Store.open(path, StoreLimits(), "r1").close()
    conn = sqlite3.connect(path)
    names = [r[0] for r in conn.execute("SELECT name FROM schema_migrations ORDER BY version")]
    indexes = {r[0] for r in conn.execute("SELECT name FROM sqlite_master WHERE type='index'")}
    conn.close()
    assert names[-1] == "test: an index" and len(names) == extra.version
    assert "observations_by_t" in indexes
    broken = migrations.Migration(extra.version + 2, "gap", ())
    monkeypatch.setattr(migrations, "MIGRATIONS", (*migrations.MIGRATIONS, broken))
    with pytest.raises(StoreError, match="numbered"):
        Store.open(path, StoreLimits(), "r1")


def test_advance_origin_moves_the_vector_forward_only(store: Store) -> None:
    store.add_observation(make_observation(4, origin="r2"), "r2:c1")
    store.advance_origin("r2", 9)
    store.advance_origin("r2", 2)
    assert store.version_vector() == {"r2": 9}
    store.advance_origin("r1", 50)  # our own origin: the counter jumps past it
    assert store.next_seq() == 51
    with pytest.raises(InputError):
        store.advance_origin("", 3)


def test_every_table_and_column_is_documented(store: Store) -> None:
    doc = (Path(__file__).resolve().parents[1] / "docs" / "store.md").read_text()
    conn = sqlite3.connect(store.path)
    tables = [r[0] for r in conn.execute("SELECT name FROM sqlite_master WHERE type='table'")]
    missing = [
        f"{table}.{column}"
        for table in tables
        for (column,) in conn.execute(f"SELECT name FROM pragma_table_info('{table}')")
        if f"`{column}`" not in doc and column not in doc.split(f"**`{table}`**")[-1][:600]
    ]
    missing += [t for t in tables if f"**`{t}`**" not in doc]
    conn.close()
    assert missing == []


def test_integrity_check_sees_broken_bookkeeping(store: Store) -> None:
    store.add_observation(make_observation(store.next_seq()), "r1:c1")
    store.record_merge(MergeRecord("r1:c0", "r1:c1", 1.0, "r1", store.next_seq()))
    assert store.integrity_errors() == []
    conn = sqlite3.connect(store.path)
    conn.execute("UPDATE clusters SET kept_count = 7")
    conn.execute("INSERT INTO cluster_aliases VALUES ('r1:c1', 'r1:c9')")  # alias of an alias
    conn.commit()
    conn.close()
    problems = store.integrity_errors()
    assert any("kept totals" in p for p in problems)
    assert any("r1:c0" in p and "alias" in p for p in problems)
