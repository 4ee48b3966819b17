"""``tdsp hil run``: the world in this process, one real daemon process per robot.

Each robot is ``tdsp run --config robot-R.toml`` with ``camera = "sim://..."``, ``base =
"pty://..."`` (a real pseudo-terminal with the reference firmware on the other end) and
``exchange.transport = "relay://..."`` (the simulated radio), in lock-step scheduling: the run is
the same on any machine for the same seed. Each robot's frames are stamped with its own clock
(``clock_offset_s``, ``clock_drift_ppm``; ``clock:`` faults step it). Ground truth goes to
``gt.jsonl`` for the evaluation; the daemons never see it.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hil.runner.fault_spec import parse_fault
from hil.runner.faults import FaultInjector
from hil.runner.methods import METHODS, parse_overrides, robot_config
from hil.wiring.clocks import robot_clocks
from hil.wiring.server import WorldServer
from hil.world.scenario import Scenario, load_scenario, with_overrides
from hil.world.simulation import World
from robot_runtime.config import DaemonConfig
from robot_runtime.config.detector import DEFAULT_INPUT_SIZE, DEFAULT_MODEL
from robot_runtime.daemon.memory import malloc_environment
from tdsp_core.errors import ConfigError, LinkError

logger = logging.getLogger(__name__)

STOP_TIMEOUT_S = 60.0


@dataclass(frozen=True)
class RunRequest:
    scenario: str
    method: str = "td-sp"
    seed: int | None = None
    minutes: float | None = None
    robots: int | None = None
    detector: str = DEFAULT_MODEL
    input_size: int = DEFAULT_INPUT_SIZE
    out: Path = Path("out/run")
    progress: bool = True
    overrides: tuple[str, ...] = ()  # robot configuration, SECTION.KEY=VALUE
    faults: tuple[str, ...] = ()  # --fault specs (hil/runner/fault_spec.py)
    clock_offset_s: float = 0.0  # robot R's clock is R * this ahead of robot 0's [s]
    clock_drift_ppm: float = 0.0  # each robot's clock drift, alternately + and - [ppm]


@dataclass
class RunResult:
    scenario: Scenario
    request: RunRequest
    seed: int
    sim_seconds: float
    wall_seconds: float
    robot_ids: list[int]
    out: Path
    peak_rss: RssPeaks = field(default_factory=lambda: RssPeaks())
    radio: dict[str, Any] = field(default_factory=dict)
    faults: list[dict[str, Any]] = field(default_factory=list)  # one record per --fault


@dataclass
class RssPeaks:
    """Peak resident memory [bytes] of each robot's daemon and of their sum, sampled in a run."""

    robots: dict[int, int] = field(default_factory=dict)
    total: int = 0

    def sample(self, processes: dict[int, subprocess.Popen[bytes]]) -> None:
        now = {rid: _rss(process.pid) for rid, process in processes.items()}
        for rid, value in now.items():
            self.robots[rid] = max(self.robots.get(rid, 0), value)
        self.total = max(self.total, sum(now.values()))


def resolve_scenario(request: RunRequest) -> tuple[Scenario, int, float]:
    scenario = load_scenario(request.scenario)
    if request.robots is not None:
        scenario = with_overrides(scenario, robots=request.robots, robot_poses=None)
    if request.method not in METHODS:
        raise ConfigError(f"--method: expected one of {', '.join(METHODS)}, got {request.method!r}")
    seed = scenario.seed if request.seed is None else request.seed
    duration = scenario.duration_s if request.minutes is None else request.minutes * 60.0
    return scenario, seed, duration


def swarm_key(seed: int) -> bytes:
    """A per-run test key (robots of one run share it; it protects nothing real)."""
    return hashlib.sha256(f"tdsp-hil-{seed}".encode()).hexdigest().encode()


def run_hil(request: RunRequest) -> RunResult:
    scenario, seed, duration = resolve_scenario(request)
    out = request.out
    out.mkdir(parents=True, exist_ok=True)
    runtime = Path(tempfile.mkdtemp(prefix="tdsp-hil-"))  # short paths for Unix sockets
    world = World(scenario, seed=seed)
    faults = [parse_fault(spec, tuple(world.robot_ids)) for spec in request.faults]
    socket_path = runtime / "world.sock"
    processes: dict[int, subprocess.Popen[bytes]] = {}
    peak = RssPeaks()
    injector = FaultInjector(faults, processes, lambda rid: _spawn(out / "robots" / f"r{rid}"),
                             lambda rid: out / "robots" / f"r{rid}" / DaemonConfig().store.path)
    progress = _progress(request, duration, processes, peak)

    def on_round(server: WorldServer) -> None:
        injector.on_round(server)
        progress(server)

    with (out / "gt.jsonl").open("w") as gt_log:
        clocks = robot_clocks(list(world.robot_ids), request.clock_offset_s,
                              request.clock_drift_ppm)
        server = WorldServer(world, socket_path, gt_log, duration, on_round=on_round,
                             clocks=clocks)
        try:
            for rid in world.robot_ids:
                processes[rid] = _start_daemon(request, scenario, seed, rid, out, runtime, server)
            started = time.perf_counter()
            server.serve()
            wall = time.perf_counter() - started
            _wait(processes, server)
        finally:
            for process in processes.values():
                if process.poll() is None:
                    process.kill()
            server.close()
            shutil.rmtree(runtime, ignore_errors=True)
    failed = {rid: p.returncode for rid, p in processes.items() if p.returncode}
    if failed:
        raise LinkError(f"robot daemons failed: {failed}; see {out}/robots/*/daemon.log")
    stats = server.radio.stats
    return RunResult(scenario, request, seed, world.t, wall, list(world.robot_ids), out, peak,
                     {"sent_bytes": stats.sent_bytes, "delivered_bytes": stats.delivered_bytes,
                      "lost": stats.lost, "dropped_queue": stats.dropped_queue},
                     injector.report())


def _start_daemon(request: RunRequest, scenario: Scenario, seed: int, rid: int, out: Path,
                  runtime: Path, server: WorldServer) -> subprocess.Popen[bytes]:
    data_dir = out / "robots" / f"r{rid}"
    if data_dir.exists():
        shutil.rmtree(data_dir)
    data_dir.mkdir(parents=True)
    key_path = data_dir / "swarm.key"
    key_path.write_bytes(swarm_key(seed))
    key_path.chmod(0o600)  # the daemon refuses a key that group or others can read
    config = robot_config(
        method=request.method, robot=rid, seed=seed, data_dir=data_dir,
        camera_url=f"sim://{server.socket_path}?robot={rid}",
        base_url=f"pty://{server.pty_path(rid)}",
        transport=f"relay://{server.socket_path}?robot={rid}",
        query_socket=runtime / f"r{rid}.sock", detector=request.detector,
        input_size=request.input_size, fps=scenario.camera.fps,
        hfov_deg=scenario.camera.hfov_deg,
        overrides=parse_overrides(request.overrides),
        communication=scenario.communication.enabled, range_m=scenario.communication.range_m)
    (data_dir / "robot.toml").write_text(config)
    return _spawn(data_dir)


def _spawn(data_dir: Path) -> subprocess.Popen[bytes]:
    """Start (or, after a kill fault, restart) the daemon of ``data_dir``; its log appends."""
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONHASHSEED": "0", **malloc_environment()}
    log = (data_dir / "daemon.log").open("ab")
    return subprocess.Popen([sys.executable, "-m", "robot_runtime.cli", "--log-level", "INFO",
                             "run", "--config", str(data_dir / "robot.toml")],
                            stdout=log, stderr=log, env=env)


def _wait(processes: dict[int, subprocess.Popen[bytes]], server: WorldServer) -> None:
    """Let the daemons stop on their own (the world keeps answering them), then SIGTERM the
    ones left, then SIGKILL: a daemon that does not stop is reported by its exit status."""
    server.serve_stopping(lambda: any(p.poll() is None for p in processes.values()),
                          STOP_TIMEOUT_S)
    for process in processes.values():
        if process.poll() is None:
            logger.warning("daemon pid %d did not stop in %.0f s: SIGTERM", process.pid,
                           STOP_TIMEOUT_S)
            process.terminate()
            try:
                process.wait(timeout=10)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()


def _rss(pid: int) -> int:
    """Current resident set size of a process [bytes] (sampled while the run goes on, so the
    peak reported is the running daemon's, after its models loaded and start-up memory was
    returned; ``VmHWM`` would include the start-up transient)."""
    try:
        with open(f"/proc/{pid}/status") as handle:
            for line in handle:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return 0


def _progress(request: RunRequest, duration: float, processes: dict[int, subprocess.Popen[bytes]],
              peak: RssPeaks) -> Any:
    bar = None
    if request.progress:
        from tqdm import tqdm

        tty = sys.stderr.isatty()  # a log file gets a line every 15 s, a terminal a live bar
        bar = tqdm(total=round(duration, 1), unit="sim s", file=sys.stderr, dynamic_ncols=True,
                   mininterval=0.5 if tty else 15.0)

    def on_round(server: WorldServer) -> None:
        if server.round % 20 == 0:
            peak.sample(processes)
        if bar is not None:
            radio = server.radio.stats
            bar.set_postfix_str(f"frames {server.round * len(processes)}, radio "
                                f"{sum(radio.delivered_bytes.values()) // 1024} KiB",
                                refresh=False)
            bar.update(round(min(server.world.t, duration), 1) - bar.n)  # tqdm throttles output
            if server.world.t >= duration - 1e-9:
                bar.close()

    return on_round


def write_json(path: Path, data: Any) -> None:
    path.write_text(json.dumps(data, indent=2, sort_keys=True) + "\n")
