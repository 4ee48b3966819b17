"""Lock-step HIL with one robot: the real daemon explores, detects, tracks, describes, clusters,
its store answers ``tdsp query --db``, and the same seed twice gives the same run.

``tdsp hil run`` (world in-process, the daemon a subprocess on a real pty and the world's
sockets) on the ``smoke`` scenario with one robot in a 10 x 10 m room (the packaged 25 x 25 m
hall keeps people beyond the describer's crop floor for most of 18 s).
"""

from __future__ import annotations

import json
import math
import sqlite3
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from tests.support.daemon_rig import TDSP

ROOM = """name = "smoke-room-1"
summary = "1 robot, 8 people, 10 x 10 m room (tests)"
seed = 0
duration_s = 20.0
people = 8
robots = 1

[venue]
width_m = 10.0
depth_m = 10.0
"""
MINUTES = 0.3
VOLATILE = {"wall_seconds", "realtime_factor", "peak_rss_total_bytes", "peak_rss_bytes"}

pytestmark = [pytest.mark.slow, pytest.mark.timeout(600)]


def start_hil_run(scenario: Path, out: Path, log: Path) -> subprocess.Popen[bytes]:
    with log.open("wb") as stderr:
        return subprocess.Popen(
            [sys.executable, "-m", "robot_runtime.cli", "hil", "run", str(scenario), "--robots",
             "1", "--seed", "0", "--minutes", str(MINUTES), "--detector", "fp32", "--out",
             str(out), "--no-progress"], stdout=subprocess.DEVNULL, stderr=stderr)


def finish(run: subprocess.Popen[bytes], out: Path, log: Path) -> Path:
    try:
        code = run.wait(timeout=400)
    except subprocess.TimeoutExpired:
        run.kill()
        raise
    assert code == 0, log.read_text(errors="replace")[-3000:]
    return out


@pytest.fixture(scope="module")
def scenario(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("scenario") / "room.toml"
    path.write_text(ROOM)
    return path


@pytest.fixture(scope="module")
def runs(scenario: Path, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """The same seed twice, both at once: a lock-step run with one robot keeps about one core
    busy (the world waits for the daemon's reply to every frame), so two fit on two cores."""
    logs = tmp_path_factory.mktemp("logs")
    outs = [tmp_path_factory.mktemp(name) for name in ("first", "second")]
    started = [start_hil_run(scenario, out, logs / f"{out.name}.log") for out in outs]
    try:
        first, second = (finish(run, out, logs / f"{out.name}.log")
                         for run, out in zip(started, outs, strict=True))
    finally:
        for run in started:
            if run.poll() is None:
                run.kill()
    return first, second


@pytest.fixture(scope="module")
def first(runs: tuple[Path, Path]) -> Path:
    return runs[0]


@pytest.fixture(scope="module")
def second(runs: tuple[Path, Path]) -> Path:
    return runs[1]


def poses(run: Path) -> list[list[float]]:
    return [json.loads(line)["pose"] for line in (run / "gt.jsonl").read_text().splitlines()]


def test_robot_explores(first: Path) -> None:
    track = poses(first)
    (x0, y0, theta0), (x1, y1, theta1) = track[0], track[-1]
    travelled = sum(math.dist(a[:2], b[:2]) for a, b in zip(track, track[1:], strict=False))
    assert travelled > 1.0, f"the robot moved {travelled:.2f} m in {MINUTES * 60:.0f} s"
    assert math.dist((x0, y0), (x1, y1)) > 0.2 or abs(theta1 - theta0) > 0.1


def test_detects_tracks_describes_clusters_and_answers(first: Path) -> None:
    store = first / "robot-0.sqlite"
    db = sqlite3.connect(f"file:{store}?mode=ro", uri=True)
    try:
        assert db.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
        observations, tracks = db.execute(
            "SELECT COUNT(*), COUNT(DISTINCT track_id) FROM observations").fetchone()
        clusters = db.execute("SELECT COUNT(*) FROM clusters").fetchone()[0]
    finally:
        db.close()
    assert observations >= 2 and tracks >= 1 and clusters >= 1
    log = (first / "robots" / "r0" / "daemon.log").read_text()
    stopped = next(line for line in log.splitlines() if "stopping after" in line)
    counters = dict(item.split("=") for item in stopped.split("stopping after ")[1].split(", "))
    assert int(counters["detections"]) > 0 and int(counters["descriptions"]) == observations
    answer = subprocess.run([str(TDSP), "query", "a person in a shirt", "--db", str(store),
                             "--json"], capture_output=True, text=True, timeout=120)
    assert answer.returncode == 0, answer.stderr
    hits = json.loads(answer.stdout)
    assert hits and all(hit["cluster_id"] for hit in hits)


def differences(a: Any, b: Any, path: str = "") -> list[str]:
    if isinstance(a, dict) and isinstance(b, dict):
        return [d for key in sorted(set(a) | set(b)) if key not in VOLATILE
                for d in differences(a.get(key), b.get(key), f"{path}.{key}")]
    if isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
        return [d for k, (x, y) in enumerate(zip(a, b, strict=True))
                for d in differences(x, y, f"{path}[{k}]")]
    return [] if a == b else [f"{path}: {a!r} != {b!r}"]


def test_same_seed_same_run(first: Path, second: Path) -> None:
    trips = [line for run in (first, second)
             for line in (run / "robots" / "r0" / "daemon.log").read_text().splitlines()
             if "WATCHDOG" in line]
    a = json.loads((first / "metrics.json").read_text())
    b = json.loads((second / "metrics.json").read_text())
    assert differences(a, b) == [], f"base watchdog trips (wall clock) during the runs: {trips}"
    for name in ("gt.jsonl", "observations.jsonl"):
        assert (first / name).read_text() == (second / name).read_text(), name
