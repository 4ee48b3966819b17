"""A short smoke run end to end: real daemons, world, ptys and radio; its outputs and determinism.

One grid run (``run_grid``: 1 scenario x td-sp x seed 0) is shared by the module, and one more run
of the same seed through ``tdsp hil run`` checks determinism: same seed, same ``metrics.json``
apart from wall time (and the real-time factor made from it) and memory.

The scenario is ``smoke`` (2 robots, 4 people, 0.3 simulated minutes) in a 10 x 10 m room with an
8 m radio range. Measured: the packaged ``smoke`` (25 x 25 m hall) at seed 0 stores no observation
at all in 18 s (every person stays 11 m or more away, under the describer's 80 px crop floor), so
its metrics would check nothing; in the room each robot describes people and receives the
other's.
"""

from __future__ import annotations

import json
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from hil.runner.experiment import ExperimentGrid, GridResult, run_dir, run_grid
from tests.test_hil_report import image_states

SMOKE_ROOM = """# smoke (hil/scenarios/smoke.toml) in a 10 x 10 m room: people come close in 18 s.
name = "smoke-room"
summary = "2 robots, 4 people, 10 x 10 m room, radio range 8 m (tests)"
seed = 0
duration_s = 20.0
people = 4
robots = 2

[venue]
width_m = 10.0
depth_m = 10.0

[communication]
range_m = 8.0
"""
MINUTES = 0.3
CMC_FIGURES = ("cmc_cross_track", "cmc_cross_robot", "cmc_within_track")
ROBOT_FIGURES = {"robot", *CMC_FIGURES, "map_cross_track", "map_cross_robot", "map_within_track",
                 "bcubed_precision", "bcubed_recall", "bcubed_f1", "purity", "normalized_purity",
                 "person_share", "clusters", "people_found", "fragmentation", "query_rank1",
                 "query_map", "bytes_sent", "bytes_received"}
UNIT_FIGURES = ("map_cross_track", "map_cross_robot", "map_within_track", "bcubed_precision",
                "bcubed_recall", "bcubed_f1", "purity", "normalized_purity", "person_share",
                "query_rank1", "query_map")
OBSERVATION_KEYS = {"robot", "obs_id", "origin", "cluster_id", "track_id", "t", "frame", "box",
                    "text", "gt_id"}
#: Figures that measure the machine, not the run: left out of the determinism comparison.
VOLATILE = {"wall_seconds", "realtime_factor", "peak_rss_total_bytes", "peak_rss_bytes"}


@pytest.fixture(scope="module")
def scenario_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("scenario") / "smoke-room.toml"
    path.write_text(SMOKE_ROOM)
    return path


@pytest.fixture(scope="module")
def rerun_started(scenario_file: Path, tmp_path_factory: pytest.TempPathFactory
                  ) -> Iterator[tuple[subprocess.Popen[bytes], Path, Path]]:
    """The same seed again, through the ``tdsp hil run`` command, started before the grid's run
    so that the two run at once (lock-step runs leave much of two cores idle)."""
    out = tmp_path_factory.mktemp("rerun")
    log = tmp_path_factory.mktemp("rerun-log") / "stderr.log"
    with log.open("wb") as stderr:
        run = subprocess.Popen(
            [sys.executable, "-m", "robot_runtime.cli", "hil", "run", str(scenario_file),
             "--seed", "0", "--minutes", str(MINUTES), "--out", str(out), "--no-progress"],
            stdout=subprocess.DEVNULL, stderr=stderr)
    yield run, out, log
    if run.poll() is None:
        run.kill()
        run.wait()


@pytest.fixture(scope="module")
def grid(scenario_file: Path, rerun_started: tuple[subprocess.Popen[bytes], Path, Path],
         tmp_path_factory: pytest.TempPathFactory) -> GridResult:
    out = tmp_path_factory.mktemp("grid")
    return run_grid(ExperimentGrid(scenarios=(str(scenario_file),), methods=("td-sp",),
                                   seeds=(0,), out=out, minutes=MINUTES,
                                   progress=False))


@pytest.fixture(scope="module")
def metrics(grid: GridResult) -> dict[str, Any]:
    assert grid.failed == [] and len(grid.runs) == 1
    return json.loads((grid.run_dirs[0] / "metrics.json").read_text())


@pytest.fixture(scope="module")
def rerun(rerun_started: tuple[subprocess.Popen[bytes], Path, Path]) -> Path:
    run, out, log = rerun_started
    assert run.wait(timeout=280) == 0, log.read_text(errors="replace")[-2000:]
    return out


@pytest.mark.timeout(400)
def test_metrics_has_every_field_in_range(metrics: dict[str, Any]) -> None:
    assert {"scenario", "method", "seed", "sim_seconds", "wall_seconds", "realtime_factor",
            "robots", "swarm"} <= set(metrics)
    assert (metrics["scenario"], metrics["method"], metrics["seed"]) == ("smoke-room", "td-sp", 0)
    assert abs(metrics["sim_seconds"] - MINUTES * 60) <= 2.0
    assert metrics["realtime_factor"] == pytest.approx(
        metrics["sim_seconds"] / metrics["wall_seconds"], rel=0.01)
    assert [r["robot"] for r in metrics["robots"]] == ["r0", "r1"]
    for row in [*metrics["robots"], {"robot": "swarm", **metrics["swarm"]}]:
        assert ROBOT_FIGURES <= set(row), ROBOT_FIGURES - set(row)
        for figure in CMC_FIGURES:  # None: no query of that protocol in this store
            cmc = [row[figure][rank] for rank in ("1", "5", "10", "20")] if row[figure] else []
            assert all(0.0 <= v <= 1.0 for v in cmc) and cmc == sorted(cmc)
        assert all(row[k] is None or 0.0 <= row[k] <= 1.0 for k in UNIT_FIGURES), row
        assert row["bcubed_f1"] is not None
        assert 0 <= row["people_found"] <= min(4, row["clusters"])
        assert row["fragmentation"] >= 1.0 if row["people_found"] else row["fragmentation"] == 0
    for row in metrics["robots"]:  # the run did something: people described and exchanged
        assert row["clusters"] >= 1 and row["people_found"] >= 1 and row["bytes_received"] > 0
    sent = [row["bytes_sent"] for row in metrics["robots"]]
    received = [row["bytes_received"] for row in metrics["robots"]]
    # Two robots on one radio: what one received the other sent (less what the radio lost).
    assert 0 < received[0] <= sent[1] and 0 < received[1] <= sent[0]
    assert metrics["swarm"]["bytes_sent"] == pytest.approx(sum(sent) / 2)
    mean_purity = sum(r["purity"] for r in metrics["robots"]) / 2
    assert metrics["swarm"]["purity"] == pytest.approx(mean_purity)


def test_run_outputs(grid: GridResult, metrics: dict[str, Any]) -> None:
    directory = grid.run_dirs[0]
    assert directory == run_dir(directory.parents[2], "smoke-room", "td-sp", 0)
    lines = (directory / "observations.jsonl").read_text().splitlines()
    rows = [json.loads(line) for line in lines]
    assert rows and all(set(row) == OBSERVATION_KEYS for row in rows)
    for robot in metrics["robots"]:
        assert sum(r["robot"] == robot["robot"] for r in rows) == robot["observations"]
    assert all(r["gt_id"] is None or 0 <= r["gt_id"] < 4 for r in rows)
    assert {r["origin"] for r in rows} == {"r0", "r1"}  # each store holds the other's too
    for rid in (0, 1):
        assert (directory / f"robot-{rid}.sqlite").stat().st_size > 0
    queries = json.loads((directory / "queries.json").read_text())
    assert set(queries) == {"r0", "r1"} and all(len(q) == 3 for q in queries.values())
    images = [a["answer"]["image"] for q in queries.values() for a in q if a["answer"]]
    assert images and all((directory / "queries" / name).stat().st_size > 0 for name in images)
    assert (directory / "report.html").exists()
    assert not list(directory.parent.glob("*.partial"))


def test_summary_of_the_grid(grid: GridResult, metrics: dict[str, Any]) -> None:
    out = grid.run_dirs[0].parents[2]
    summary = json.loads((out / "summary.json").read_text())
    cell = summary["results"]["smoke-room"]["td-sp"]
    assert cell["runs"] == ["smoke-room/td-sp/seed-0"] and cell["seeds"] == [0]
    assert cell["swarm"]["purity"] == {"mean": metrics["swarm"]["purity"], "std": None, "n": 1}
    assert cell["realtime_factor"]["mean"] == metrics["realtime_factor"]


def test_grid_report_images_load_in_chromium(grid: GridResult, tmp_path: Path) -> None:
    report = grid.run_dirs[0].parents[2] / "report.html"
    states = image_states(report, tmp_path)
    assert len(states) > 2, "no query thumbnails in the report"  # 2 plots + thumbnails
    assert [s for s in states if not (s["complete"] and s["width"] > 0)] == []


def test_finished_run_is_reused(grid: GridResult, scenario_file: Path) -> None:
    out = grid.run_dirs[0].parents[2]
    metrics_path = grid.run_dirs[0] / "metrics.json"
    stamp = metrics_path.stat().st_mtime_ns
    again = run_grid(ExperimentGrid(scenarios=(str(scenario_file),), methods=("td-sp",),
                                    seeds=(0,), out=out, minutes=MINUTES,
                                    progress=False))
    assert again.runs == grid.runs and metrics_path.stat().st_mtime_ns == stamp


def _differences(a: Any, b: Any, path: str = "") -> list[str]:
    if isinstance(a, dict) and isinstance(b, dict):
        return [d for key in sorted(set(a) | set(b)) if key not in VOLATILE
                for d in _differences(a.get(key), b.get(key), f"{path}.{key}")]
    if isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
        return [d for k, (x, y) in enumerate(zip(a, b, strict=True))
                for d in _differences(x, y, f"{path}[{k}]")]
    return [] if a == b else [f"{path}: {a!r} != {b!r}"]


@pytest.mark.timeout(400)
def test_same_seed_same_metrics(grid: GridResult, metrics: dict[str, Any], rerun: Path) -> None:
    """The two runs run at once but their processes import the working tree at different
    moments: edits to the describer or renderer meanwhile (a shared checkout) make them differ
    (seen: upper garment types and so the wording of a few descriptions, then CMC/mAP and
    bytes). The message names the observations."""
    again = json.loads((rerun / "metrics.json").read_text())
    first = grid.run_dirs[0]
    rows = [(first / "observations.jsonl").read_text().splitlines(),
            (rerun / "observations.jsonl").read_text().splitlines()]
    changed = [f"{json.loads(a)['obs_id']}@{json.loads(a)['robot']}: {json.loads(a)['text']!r}"
               f" != {json.loads(b)['text']!r}" for a, b in zip(*rows, strict=False) if a != b]
    assert _differences(metrics, again) == [], f"observations that differ: {changed}"
    for name in ("observations.jsonl", "queries.json", "gt.jsonl"):
        assert (first / name).read_text() == (rerun / name).read_text(), name
