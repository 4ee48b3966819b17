"""The experiment grid without daemons: statistics, summary layout, resuming and its guards.

Finished runs are hand-made ``metrics.json`` files in the grid's layout, so the grid's resume path
is what runs: if it ran a cell again, its hand-made figures would be replaced by real ones.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from hil.runner.experiment import (
    ExperimentGrid,
    load_finished,
    mean_std,
    run_dir,
    run_grid,
    summarize,
    validate_grid,
)
from robot_runtime.config.detector import DEFAULT_INPUT_SIZE
from tdsp_core.errors import ConfigError
from tests.test_hil_report import make_run


@pytest.mark.parametrize(("values", "mean", "std", "n"), [
    ([], None, None, 0),
    ([None, None], None, None, 0),
    ([0.25], 0.25, None, 1),
    ([1, 2, 3], 2.0, 1.0, 3),
    ([None, 2.0, 4.0], 3.0, math.sqrt(2.0), 2),
    ([0.5, 0.5, 0.5], 0.5, 0.0, 3),
])
def test_mean_std(values: list, mean: float | None, std: float | None, n: int) -> None:
    stat = mean_std(values)
    assert stat["n"] == n
    assert stat["mean"] == pytest.approx(mean) if mean is not None else stat["mean"] is None
    assert stat["std"] == pytest.approx(std) if std is not None else stat["std"] is None


def finished_grid(out: Path, cells: dict[tuple[str, str, int], float], minutes: float | None,
                  detector: str = "int8") -> None:
    for (scenario, method, seed), purity in cells.items():
        directory = run_dir(out, scenario, method, seed)
        make_run(directory, scenario, method, seed, purity)
        (directory / "request.json").write_text(json.dumps({
            "scenario": scenario, "method": method, "seed": seed, "minutes": minutes,
            "detector": detector, "input_size": DEFAULT_INPUT_SIZE}))


CELLS = {("smoke", "td-sp", 0): 0.2, ("smoke", "td-sp", 1): 0.4, ("smoke", "td-sp", 2): 0.9,
         ("smoke", "paper", 0): 0.1, ("smoke", "paper", 1): 0.1, ("smoke", "paper", 2): 0.4}


def test_summary_layout_and_figures(tmp_path: Path) -> None:
    finished_grid(tmp_path, CELLS, minutes=0.5)
    runs = [load_finished(run_dir(tmp_path, *cell)) for cell in CELLS]
    dirs = [run_dir(tmp_path, *cell) for cell in CELLS]
    summary = summarize(runs, dirs, tmp_path)
    cell = summary["results"]["smoke"]["td-sp"]
    assert list(summary["results"]["smoke"]) == ["td-sp", "paper"]
    assert cell["seeds"] == [0, 1, 2]
    assert cell["runs"] == ["smoke/td-sp/seed-0", "smoke/td-sp/seed-1", "smoke/td-sp/seed-2"]
    assert cell["swarm"]["purity"]["mean"] == pytest.approx(0.5)
    assert cell["swarm"]["purity"]["std"] == pytest.approx(math.sqrt((0.09 + 0.01 + 0.16) / 2))
    assert cell["swarm"]["normalized_purity"]["mean"] == pytest.approx(0.4)
    assert set(cell["swarm"]["cmc_cross_track"]) == {"1", "5", "10", "20"}
    assert cell["swarm"]["cmc_within_track"]["1"]["mean"] == pytest.approx(1.0)
    cmc1 = cell["swarm"]["cmc_cross_track"]["1"]
    assert (cmc1["mean"], cmc1["std"], cmc1["n"]) == (pytest.approx(0.7), pytest.approx(0.0), 3)
    assert cell["realtime_factor"]["mean"] == pytest.approx((60 / 50 + 60 / 51 + 60 / 52) / 3)
    assert cell["peak_rss_total_bytes"]["mean"] == 800 * 2**20
    assert cell["peak_rss_robot_max_bytes"]["mean"] == 400 * 2**20
    assert summary["results"]["smoke"]["paper"]["swarm"]["purity"]["mean"] == pytest.approx(0.2)
    assert len(summary["runs"]) == 6 and summary["failed"] == []


def test_grid_reuses_finished_runs(tmp_path: Path) -> None:
    finished_grid(tmp_path, CELLS, minutes=0.5)
    before = {p: p.stat().st_mtime_ns for p in tmp_path.glob("*/*/*/metrics.json")}
    grid = ExperimentGrid(scenarios=("smoke",), methods=("td-sp", "paper"), seeds=(0, 1, 2),
                          out=tmp_path, minutes=0.5, progress=False)
    result = run_grid(grid)
    assert result.failed == []
    assert [m["swarm"]["purity"] for m in result.runs] == list(CELLS.values())  # not re-run
    assert {p: p.stat().st_mtime_ns for p in before} == before
    written = json.loads((tmp_path / "summary.json").read_text())
    assert written["results"]["smoke"]["paper"]["swarm"]["purity"]["mean"] == pytest.approx(0.2)
    assert written["settings"] == {"minutes": 0.5, "detector": "int8",
                                   "input_size": DEFAULT_INPUT_SIZE}
    assert "smoke / paper / seed 2" in (tmp_path / "report.html").read_text()


def test_grid_completes_from_the_committed_record(tmp_path: Path) -> None:
    """A fresh clone: out/ is empty, the record holds the finished cells, which are not re-run
    (a re-run would replace the hand-made figures); runs finished in out/ are recorded too."""
    from hil.runner.experiment import record_run

    record, out = tmp_path / "record", tmp_path / "out"
    finished_grid(record, dict(list(CELLS.items())[:3]), minutes=0.5)
    finished_grid(out, dict(list(CELLS.items())[3:]), minutes=0.5)
    grid = ExperimentGrid(scenarios=("smoke",), methods=("td-sp", "paper"), seeds=(0, 1, 2),
                          out=out, minutes=0.5, progress=False, record=record)
    result = run_grid(grid)
    assert result.failed == []
    assert [m["swarm"]["purity"] for m in result.runs] == list(CELLS.values())
    assert result.run_dirs[0] == run_dir(record, "smoke", "td-sp", 0)
    assert result.run_dirs[3] == run_dir(out, "smoke", "paper", 0)
    recorded = run_dir(record, "smoke", "paper", 2)  # backfilled from out/
    assert sorted(p.name for p in recorded.iterdir()) == ["metrics.json", "request.json"]
    assert load_finished(recorded)["swarm"]["purity"] == 0.4
    assert "smoke / td-sp / seed 0" in (out / "report.html").read_text()
    again = tmp_path / "again"
    record_run(run_dir(out, "smoke", "paper", 1), again)
    assert sorted(p.name for p in again.iterdir()) == ["metrics.json", "request.json"]


def test_resuming_with_other_settings_is_refused(tmp_path: Path) -> None:
    finished_grid(tmp_path, {("smoke", "td-sp", 0): 0.5}, minutes=0.5)
    grid = ExperimentGrid(scenarios=("smoke",), methods=("td-sp",), seeds=(0,), out=tmp_path,
                          minutes=2.0, progress=False)
    with pytest.raises(ConfigError, match="minutes: made with 0.5, asked 2.0"):
        run_grid(grid)
    other = ExperimentGrid(scenarios=("smoke",), methods=("td-sp",), seeds=(0,), out=tmp_path,
                           minutes=0.5, detector="fp32", progress=False)
    with pytest.raises(ConfigError, match="detector: made with 'int8', asked 'fp32'"):
        run_grid(other)


def test_unfinished_runs_are_not_finished(tmp_path: Path) -> None:
    target = run_dir(tmp_path, "smoke", "td-sp", 0)
    partial = target.with_name("seed-0.partial")
    make_run(partial, "smoke", "td-sp", 0, 0.5)  # interrupted before the rename
    assert load_finished(target) is None
    target.mkdir()
    (target / "metrics.json").write_text('{"scenario": "smo')  # torn write
    assert load_finished(target) is None


@pytest.mark.parametrize(("change", "message"), [
    ({"methods": ("td-sp", "nope")}, "--methods: expected some of"),
    ({"methods": ()}, "at least one of each"),
    ({"scenarios": ("no-such-scenario",)}, "unknown scenario 'no-such-scenario'"),
    ({"seeds": ()}, "--seeds: expected at least one seed"),
    ({"seeds": (-1, 0)}, "--seeds: expected at least one seed >= 0"),
])
def test_grid_is_validated_before_running(tmp_path: Path, change: dict, message: str) -> None:
    fields = {"scenarios": ("smoke",), "methods": ("td-sp",), "seeds": (0,), "out": tmp_path,
              **change}
    with pytest.raises(ConfigError, match=message):
        validate_grid(ExperimentGrid(**fields))
    assert list(tmp_path.iterdir()) == []


def test_command_summarizes_a_finished_grid(tmp_path: Path) -> None:
    cells = {k: v for k, v in CELLS.items() if k[2] < 2}
    finished_grid(tmp_path, cells, minutes=None)
    done = subprocess.run(
        [sys.executable, "-m", "robot_runtime.cli", "hil", "experiment", "--scenarios", "smoke",
         "--methods", "td-sp,paper", "--seeds", "2", "--out", str(tmp_path), "--no-progress"],
        capture_output=True, text=True, timeout=120, check=False)
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    header = lines[0].split()
    td_sp = next(line.split() for line in lines if line.split()[:2] == ["smoke", "td-sp"])
    assert td_sp[header.index("purity")] == "0.3±0.14"  # seeds 0 and 1: 0.2, 0.4
    assert td_sp[header.index("seeds")] == "2"
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["results"]["smoke"]["td-sp"]["seeds"] == [0, 1]


def test_configuration_overrides_parse_and_reach_the_robot_config(tmp_path: Path) -> None:
    from hil.runner.methods import parse_overrides, robot_config
    from robot_runtime.config import load_config
    from tdsp_core.errors import ConfigError

    overrides = parse_overrides(["clustering.hybrid_threshold=1.1", "describer.phrasing=canonical"])
    text = robot_config("td-sp", 0, 3, tmp_path, "sim:///x?robot=0", "pty:///dev/null",
                        "relay:///x?robot=0", tmp_path / "q.sock", "fp32", 320, 5.0, overrides)
    (tmp_path / "robot.toml").write_text(text)
    config = load_config(tmp_path / "robot.toml")
    assert config.clustering.hybrid_threshold == 1.1 and config.describer.phrasing == "canonical"
    assert config.clustering.mode == "hybrid"
    for bad in ("clustering", "clustering.hybrid_threshold", "=1", ".x=1"):
        with pytest.raises(ConfigError, match="SECTION.KEY=VALUE"):
            parse_overrides([bad])


@pytest.mark.parametrize("communication", [True, False])
def test_communication_off_means_no_swarm_exchange(tmp_path: Path, communication: bool) -> None:
    """``[communication] enabled = false``: the daemon never opens the exchange, so it sends
    nothing (before, it announced to a radio that dropped everything: ~27 kB per robot)."""
    from hil.runner.methods import robot_config
    from robot_runtime.config import load_config
    from robot_runtime.daemon.app import App

    text = robot_config("td-sp", 0, 3, tmp_path, "sim:///x?robot=0", "pty:///dev/null",
                        "relay:///x?robot=0", tmp_path / "q.sock", "fp32", 320, 5.0,
                        communication=communication)
    (tmp_path / "robot.toml").write_text(text)
    config = load_config(tmp_path / "robot.toml")
    assert config.exchange.enabled is communication
    assert config.exchange.range_m == 3.0  # the default: six-people's radio
    steps = [name for name, _, _ in App(config).steps()]
    assert ("swarm exchange" in steps) is communication
    assert steps[:5] == ["store", "models", "base", "camera", "query socket"]


def test_the_robots_sync_as_far_as_the_scenario_s_radio_reaches(tmp_path: Path) -> None:
    """rooms has a site-wide radio (60 m): with the daemon's own 3 m sync range its robots, one
    per room, never synced in 300 s (seed 0: 0 clusters received, the same metrics as
    rooms-nocomm)."""
    from hil.runner.methods import robot_config
    from hil.world.scenario import load_scenario
    from robot_runtime.config import load_config

    rooms = load_scenario("rooms")
    text = robot_config("td-sp", 0, 3, tmp_path, "sim:///x?robot=0", "pty:///dev/null",
                        "relay:///x?robot=0", tmp_path / "q.sock", "fp32", 320, 5.0,
                        range_m=rooms.communication.range_m)
    (tmp_path / "robot.toml").write_text(text)
    assert load_config(tmp_path / "robot.toml").exchange.range_m == rooms.communication.range_m
    assert rooms.communication.range_m >= rooms.venue.width_m


def test_minutes_compare_as_simulated_duration(tmp_path: Path) -> None:
    """A run made at the scenario's own length is reused by an explicit equal ``--minutes``."""
    finished_grid(tmp_path, {("smoke", "td-sp", 0): 0.5}, minutes=None)  # smoke lasts 20 s
    same = ExperimentGrid(scenarios=("smoke",), methods=("td-sp",), seeds=(0,), out=tmp_path,
                          minutes=20 / 60, progress=False)
    assert [m["swarm"]["purity"] for m in run_grid(same).runs] == [0.5]
    longer = ExperimentGrid(scenarios=("smoke",), methods=("td-sp",), seeds=(0,), out=tmp_path,
                            minutes=1.0, progress=False)
    with pytest.raises(ConfigError, match="minutes: made with 0.33"):
        run_grid(longer)


def test_markdown_table_has_one_row_per_cell(tmp_path: Path) -> None:
    from hil.commands.experiment import summary_table

    finished_grid(tmp_path, CELLS, minutes=0.5)
    cells = list(CELLS)
    summary = summarize([load_finished(run_dir(tmp_path, *c)) for c in cells],
                        [run_dir(tmp_path, *c) for c in cells], tmp_path)
    lines = summary_table(summary, markdown=True).splitlines()
    header = [c.strip() for c in lines[0].strip("|").split("|")]
    assert set(lines[1].replace("|", "").split()) == {"---"}
    rows = [[c.strip() for c in line.strip("|").split("|")] for line in lines[2:]]
    assert [row[:2] for row in rows] == [["smoke", "td-sp"], ["smoke", "paper"]]
    assert all(len(row) == len(header) for row in rows)
    assert rows[1][header.index("purity")] == "0.2 ± 0.17"  # 0.1, 0.1, 0.4


def test_a_run_records_the_commit_that_made_it(tmp_path: Path) -> None:
    import subprocess

    from hil.runner.provenance import code_version

    assert code_version(tmp_path) == "unknown"  # not a checkout
    git = ["git", "-C", str(tmp_path), "-c", "user.name=t", "-c", "user.email=t@t"]
    subprocess.run([*git, "init", "-q"], check=True)
    (tmp_path / "f.txt").write_text("a")
    subprocess.run([*git, "add", "f.txt"], check=True)
    subprocess.run([*git, "commit", "-q", "-m", "one"], check=True)
    head = subprocess.run([*git, "rev-parse", "--short=12", "HEAD"], check=True,
                          capture_output=True, text=True).stdout.strip()
    assert code_version(tmp_path) == head
    (tmp_path / "untracked.txt").write_text("b")  # untracked files do not make it dirty
    assert code_version(tmp_path) == head
    (tmp_path / "docs").mkdir()
    (tmp_path / "docs" / "cell.json").write_text("{}")
    subprocess.run([*git, "add", "docs/cell.json"], check=True)
    subprocess.run([*git, "commit", "-q", "-m", "two"], check=True)
    head = subprocess.run([*git, "rev-parse", "--short=12", "HEAD"], check=True,
                          capture_output=True, text=True).stdout.strip()
    (tmp_path / "docs" / "cell.json").write_text('{"recorded": 1}')  # a grid's record
    assert code_version(tmp_path) == head
    (tmp_path / "f.txt").write_text("changed")
    assert code_version(tmp_path) == f"{head}+dirty"
