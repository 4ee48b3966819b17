"""Merge explanations in the store: round trip, bounded, combined by the store's own fold, and
a store file from before them (schema 2) still opens, read-only and as the writer."""

from __future__ import annotations

import sqlite3
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from storage import codec, migrations
from storage.limits import StoreLimits
from storage.store import Store
from tdsp_core.types import MERGE_NOTE_CHARS, MERGE_NOTES_KEPT, MergeRecord
from tests.support.store_factory import make_cluster, make_observation


def test_notes_round_trip_through_a_reopen(tmp_path: Path) -> None:
    path = tmp_path / "s.sqlite"
    record = replace(make_cluster("r1:c1", rng=np.random.default_rng(0)),
                     merge_notes=("r1:c2 merged: same upper_color=red; cosine 0.90 >= 0.75",))
    with Store.open(path, StoreLimits(), "r1") as store:
        store.put_cluster(record)
    with Store.open(path, StoreLimits(), "r1") as store:
        assert store.get_cluster("r1:c1").merge_notes == record.merge_notes  # type: ignore[union-attr]


def test_the_codec_keeps_the_latest_notes_and_cuts_long_ones() -> None:
    notes = [f"note {i}" for i in range(3 * MERGE_NOTES_KEPT)] + ["x" * 5_000]
    back = codec.decode_notes(codec.encode_notes(notes))
    assert len(back) == MERGE_NOTES_KEPT
    assert back[-2] == f"note {3 * MERGE_NOTES_KEPT - 1}" and len(back[-1]) == MERGE_NOTE_CHARS
    with pytest.raises(ValueError):
        codec.decode_notes('{"not": "a list"}')


def test_the_stores_own_fold_keeps_both_sides_notes(tmp_path: Path) -> None:
    rng = np.random.default_rng(1)
    with Store.open(tmp_path / "s.sqlite", StoreLimits(), "r1") as store:
        store.put_cluster(replace(make_cluster("r1:a", rng=rng), merge_notes=("a1",)))
        store.put_cluster(replace(make_cluster("r1:b", rng=rng), merge_notes=("b1", "b2")))
        store.record_merge(MergeRecord("r1:b", "r1:a", 3.0, "r2", 5))  # no core record after it
        assert store.get_cluster("r1:b").merge_notes == ("a1", "b1", "b2")  # type: ignore[union-attr]


def _schema_2_store(path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A store as the software before merge explanations wrote it (migrations 1 and 2)."""
    with monkeypatch.context() as patch:
        patch.setattr(migrations, "MIGRATIONS", migrations.MIGRATIONS[:2])
        patch.setattr(migrations, "LATEST_VERSION", 2)
        with Store.open(path, StoreLimits(), "r1") as store:
            store.add_observation(make_observation(store.next_seq()), "r1:c1")


def test_a_store_from_before_the_notes_still_opens(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    path = tmp_path / "old.sqlite"
    _schema_2_store(path, monkeypatch)
    conn = sqlite3.connect(path)
    columns = {r[0] for r in conn.execute("SELECT name FROM pragma_table_info('clusters')")}
    conn.close()
    assert "merge_notes" not in columns
    with Store.open_readonly(path) as reader:  # read-only: not migrated, read as it is
        (cluster,) = reader.clusters()
        assert cluster.cluster_id == "r1:c1" and cluster.merge_notes == ()
        assert reader.get_cluster("r1:c1").merge_notes == ()  # type: ignore[union-attr]
    with Store.open(path, StoreLimits(), "r1") as store:  # the writer migrates it
        assert store.get_cluster("r1:c1").merge_notes == ()  # type: ignore[union-attr]
        store.put_cluster(replace(store.get_cluster("r1:c1"), merge_notes=("n",)))  # type: ignore[type-var]
        assert store.get_cluster("r1:c1").merge_notes == ("n",)  # type: ignore[union-attr]
