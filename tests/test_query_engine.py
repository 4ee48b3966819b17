"""Query ranking over a real store: the right person first, explanations, bad input."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from robot_runtime.clock import ManualClock
from robot_runtime.perception.textparse import parse_attributes
from robot_runtime.query.engine import QueryEngine
from storage.reader import StoreReader
from tdsp_core.errors import InputError
from tests.clustering_fakes import PEOPLE, bag_embed, build_store


@pytest.fixture()
def store(tmp_path: Path) -> tuple[StoreReader, dict[str, str]]:
    clusters = build_store(tmp_path / "store.sqlite")
    reader = StoreReader.open_readonly(tmp_path / "store.sqlite")
    yield reader, clusters
    reader.close()


def make_engine(reader: StoreReader, clock: ManualClock | None = None) -> QueryEngine:
    clock = clock or ManualClock()
    return QueryEngine(reader, bag_embed, parse_attributes, clock=clock.now)


def test_clusters_are_one_per_person(store: tuple[StoreReader, dict[str, str]]) -> None:
    reader, clusters = store
    assert len(set(clusters.values())) == len(PEOPLE) == len(reader.clusters())


@pytest.mark.parametrize(
    ("text", "person"),
    [
        ("a lady with a green t-shirt", "green"),
        ("a person with red shirt and black skirt", "red"),
        ("a person with a black outfit", "black"),
        ("guy in a grey tee and jeans", "gray"),
    ],
)
def test_the_right_person_ranks_first(
    store: tuple[StoreReader, dict[str, str]], text: str, person: str
) -> None:
    reader, clusters = store
    hits = make_engine(reader).query(text, k=3)
    assert hits[0].cluster_id == clusters[person]
    assert hits[0].score > hits[1].score


def test_explanation_and_fields(store: tuple[StoreReader, dict[str, str]]) -> None:
    reader, clusters = store
    hits = make_engine(reader).query("a lady with a green t-shirt", k=5)
    best = hits[0].to_json()
    assert "upper_color=green" in best["explanation"]["matched"]  # type: ignore[index]
    assert best["members"] == 3 and best["robots"] == ["r1"]
    pink = next(h for h in hits if h.cluster_id == clusters["pink"])
    assert "upper_color: asked green, seen pink" in pink.explanation()["conflicted"]


@pytest.mark.parametrize(
    ("text", "k", "message"),
    [
        ("?!... ,;", 5, "no words"),
        ("   ", 5, "no words"),
        ("x" * 10_000, 5, "too long"),
        ("a man", 0, "k: expected"),
        ("a man", 1000, "k: expected"),
    ],
)
def test_bad_queries_are_input_errors(
    store: tuple[StoreReader, dict[str, str]], text: str, k: int, message: str
) -> None:
    with pytest.raises(InputError, match=message):
        make_engine(store[0]).query(text, k=k)


def test_snapshot_refreshes_after_refresh_s(tmp_path: Path) -> None:
    from storage.limits import StoreLimits
    from storage.store import Store
    from tests.clustering_fakes import observation

    path = tmp_path / "s.sqlite"
    clock = ManualClock()
    with Store.open(path, StoreLimits(), "r1") as writer:
        reader = StoreReader.open_readonly(path)
        engine = make_engine(reader, clock)
        assert engine.query("a man in black") == []
        writer.add_observation(observation(writer.next_seq(), PEOPLE["black"], track_id=1), "r1:c1")
        assert engine.query("a man in black") == []  # cached snapshot
        clock.advance(2.0)
        assert [h.cluster_id for h in engine.query("a man in black")] == ["r1:c1"]
        reader.close()


class CountingSource:
    """The real reader, counting full cluster loads."""

    def __init__(self, reader: StoreReader) -> None:
        self.reader = reader
        self.loads = 0

    def clusters(self):  # type: ignore[no-untyped-def]
        self.loads += 1
        return self.reader.clusters()

    def thumbnail(self, cluster_id: str) -> bytes | None:
        return self.reader.thumbnail(cluster_id)

    def stats(self) -> dict[str, int]:
        return self.reader.stats()


def test_an_unchanged_store_is_not_reloaded(store: tuple[StoreReader, dict[str, str]]) -> None:
    source = CountingSource(store[0])
    clock = ManualClock()
    engine = QueryEngine(source, bag_embed, parse_attributes, refresh_s=1.0, max_stale_s=60.0,
                         clock=clock.now)
    for _ in range(5):
        engine.query("a man in black")
        clock.advance(2.0)
    assert source.loads == 1
    clock.advance(60.0)
    engine.query("a man in black")
    assert source.loads == 2


def test_the_query_section_sets_what_a_colour_clash_costs(
        store: tuple[StoreReader, dict[str, str]]) -> None:
    """``[query] conflict_penalty`` (not the clustering's): a colour the query names and the
    cluster contradicts costs that much of the slot's share of the agreement."""
    from robot_runtime.config import DaemonConfig
    from robot_runtime.query.local import local_engine_for

    class Embedder:
        def embed(self, texts: list[str]) -> np.ndarray:
            return bag_embed(texts)

    reader, clusters = store
    agreement = {}
    for penalty in (2.0, 4.0):
        config = DaemonConfig.model_validate({"query": {"conflict_penalty": penalty},
                                              "clustering": {"conflict_penalty": 9.0}})
        engine = local_engine_for(reader, config, Embedder())  # type: ignore[arg-type]
        hits = engine.query("a lady with a pink t-shirt", k=len(clusters))
        agreement[penalty] = next(h.agreement for h in hits if h.cluster_id == clusters["green"])
    share = engine.space.slot_weight("upper_color") / engine.space.total_weight
    assert agreement[2.0] - agreement[4.0] == pytest.approx(2.0 * share, abs=1e-5)
    assert DaemonConfig().query.conflict_penalty == 2.0
