"""``tdsp query``: against a running socket server, JSON and table output, bad input."""

from __future__ import annotations

import io
import json
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path

import pytest

from robot_runtime.cli import main
from robot_runtime.perception.textparse import parse_attributes
from robot_runtime.query.engine import QueryEngine
from robot_runtime.query.server import QueryServer
from robot_runtime.query.service import QueryService
from storage.reader import StoreReader
from tests.clustering_fakes import JPEG_1PX, bag_embed, build_store


@pytest.fixture()
def socket_path() -> Iterator[tuple[str, dict[str, str]]]:
    folder = Path(tempfile.mkdtemp(prefix="tdsp-c-", dir="/tmp"))
    clusters = build_store(folder / "store.sqlite")
    reader = StoreReader.open_readonly(folder / "store.sqlite")
    service = QueryService(reader, QueryEngine(reader, bag_embed, parse_attributes))
    with QueryServer(folder / "q.sock", service) as server:
        yield str(server.path), clusters
    reader.close()
    shutil.rmtree(folder, ignore_errors=True)


def test_json_output_and_image(
    socket_path: tuple[str, dict[str, str]], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path, clusters = socket_path
    image = tmp_path / "best.jpg"
    code = main(["query", "a lady with a green t-shirt", "--socket", path, "--k", "3", "--json",
                 "--image", str(image)])
    assert code == 0
    hits = json.loads(capsys.readouterr().out)
    assert len(hits) == 3
    assert set(hits[0]) == {"cluster_id", "score", "summary", "members", "robots",
                            "explanation", "merges", "thumbnail"}
    assert hits[0]["cluster_id"] == clusters["green"]
    assert hits[0]["thumbnail"] == {"bytes": len(JPEG_1PX), "path": str(image)}
    assert image.read_bytes() == JPEG_1PX


def test_table_output(socket_path: tuple[str, dict[str, str]],
                      capsys: pytest.CaptureFixture[str]) -> None:
    path, clusters = socket_path
    assert main(["query", "a person with red shirt and black skirt", "--socket", path]) == 0
    out = capsys.readouterr().out
    lines = out.splitlines()
    assert lines[0].split()[:3] == ["#", "score", "seen"]
    assert clusters["red"] in lines[1] and "matches:" in out


def test_merge_explanations_are_shown(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from robot_runtime.clustering.engine import ClusterEngine
    from robot_runtime.config.clustering import ClusteringConfig
    from robot_runtime.summaries import ConsensusSummarizer
    from storage.limits import StoreLimits
    from storage.store import Store
    from tests.clustering_fakes import PEOPLE, observation

    folder = Path(tempfile.mkdtemp(prefix="tdsp-m-", dir="/tmp"))
    with Store.open(folder / "store.sqlite", StoreLimits(), "r1") as store:
        engine = ClusterEngine(ClusteringConfig(), "r1", bag_embed, ConsensusSummarizer(),
                               next_seq=store.next_seq)
        for seq, track in enumerate((1, 1, 2), 1):  # the second track joins by similarity
            obs = observation(store.next_seq(), PEOPLE["green"], track_id=track, t=float(seq))
            step = engine.assign(obs)
            store.commit(observations=[(obs, step.cluster_id)], clusters=step.changed)
        store.commit(clusters=engine.flush(10.0))
    (note,) = engine.record("r1:c1").merge_notes  # type: ignore[union-attr]
    assert "upper_color=green" in note
    reader = StoreReader.open_readonly(folder / "store.sqlite")
    service = QueryService(reader, QueryEngine(reader, bag_embed, parse_attributes))
    try:
        assert service("cluster", {"id": "r1:c1"})["merges"] == [note]
        with QueryServer(folder / "q.sock", service) as server:
            assert main(["query", "a green t-shirt", "--socket", str(server.path), "--json"]) == 0
            assert json.loads(capsys.readouterr().out)[0]["merges"] == [note]
            assert main(["query", "a green t-shirt", "--socket", str(server.path)]) == 0
            assert f"merge: {note}" in capsys.readouterr().out
    finally:
        reader.close()
        shutil.rmtree(folder, ignore_errors=True)


@pytest.mark.parametrize(
    ("argv", "stdin", "message"),
    [
        (["query", "!!! ???"], "", "no words"),
        (["query", "-"], "x" * 10_000_000, "too long"),
        (["query", "a man", "--k", "0"], "", "--k"),
        (["query", "a man", "--socket", "/tmp/tdsp-none/q.sock"], "", "no query server"),
        (["query", "a man", "--db", "/tmp/tdsp-none/store.sqlite"], "", "no such store file"),
    ],
)
def test_bad_input_is_a_clear_error(
    argv: list[str], stdin: str, message: str, capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setattr("sys.stdin", io.StringIO(stdin))
    assert main(argv) == 1
    assert message in capsys.readouterr().err


def test_db_mode_reads_a_foreign_file_as_an_error(tmp_path: Path,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    junk = tmp_path / "junk.sqlite"
    junk.write_bytes(b"not a database at all" * 100)
    assert main(["query", "a man", "--db", str(junk)]) == 1
    assert "junk.sqlite" in capsys.readouterr().err


def test_db_mode_ranks_a_store_file_with_minilm(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from robot_runtime.config import EmbedderConfig
    from robot_runtime.query.local import load_embedder

    embedder = load_embedder(EmbedderConfig())
    db = tmp_path / "copied.sqlite"
    clusters = build_store(db, embed=embedder.embed)
    before = db.read_bytes()
    assert main(["query", "a person with red shirt and black skirt", "--db", str(db), "--json",
                 "--k", "2"]) == 0
    hits = json.loads(capsys.readouterr().out)
    assert hits[0]["cluster_id"] == clusters["red"] and len(hits) == 2
    assert db.read_bytes() == before  # read-only


def test_db_mode_with_another_embedding_size_is_a_clear_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    db = tmp_path / "bag.sqlite"
    build_store(db)  # 64-dimensional bag-of-words vectors
    assert main(["query", "a man", "--db", str(db)]) == 1
    assert "dimensions" in capsys.readouterr().err
