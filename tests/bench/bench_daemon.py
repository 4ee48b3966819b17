"""Daemon benchmarks: start to READY, RSS over a run, stage latencies from ``tdsp status``.

The real daemon (``tdsp run``) on a robot-like rig (:mod:`tests.support.daemon_rig`): vtest.avi
looped at 10 fps, fp32 detector at 320 px, reference firmware on a pty. The run lasts
``$TDSP_BENCH_DAEMON_MINUTES`` (default 2; the 300 MB goal is about a long run: use 10 or more);
``$TDSP_BENCH_DAEMON_DETECTOR=int8`` runs the deployed detector (needs ``tdsp models prepare``
for its input size, found through ``$TDSP_MODELS_DIR``) instead of the packaged fp32 one,
``$TDSP_BENCH_DAEMON_INPUT_SIZE`` sets ``detector.input_size`` (default 320; robots run 480) and
``$TDSP_BENCH_DAEMON_POSE=blazepose`` the describer's pose model (default ``none``).
A second run then measures the robot's own setup, :data:`DEPLOYED` (int8 detector at 480 px,
BlazePose), for its RSS rows (the goal: <= 300 MB, i.e. 286 MiB); it is skipped when the first
run was that setup, or when ``$TDSP_BENCH_DAEMON_DEPLOYED=0``.
``python -m tests.bench.bench_daemon`` prints the rows and writes the RSS samples as CSV when
``$TDSP_BENCH_DAEMON_CSV`` names a file. Timings on a shared machine are noisy.
"""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Any

from tests.support.daemon_rig import REPO, DaemonRig

Row = tuple[str, float, str, str]
VIDEO = Path(os.environ.get("TDSP_TESTDATA", REPO / ".cache" / "testdata")) / "vtest.avi"
SAMPLE_PERIOD_S = 10.0
DEPLOYED = ("int8", 480, "blazepose")  # deploy/robot.example.toml: detector, input size, pose
RSS_GOAL_BYTES = 300 * 10**6


def run_daemon(minutes: float, detector: str = "fp32", input_size: int = 320,
               pose: str = "none") -> tuple[float, list[tuple[float, int]], dict, int]:
    """(start-to-READY [s], [(t [s], RSS [bytes])], final daemon stats, exit status)."""
    overrides: dict[str, dict[str, Any]] = {
        "detector": {"model": detector, "input_size": input_size},
        "describer": {"pose": pose}}
    with DaemonRig(VIDEO, overrides) as rig:
        rig.start()
        ready_s = rig.wait_for("READY=1", 180.0)
        samples: list[tuple[float, int]] = []
        started = time.monotonic()
        end = started + minutes * 60.0
        while True:
            rig.assert_running()
            samples.append((time.monotonic() - started, rig.rss_bytes()))
            if time.monotonic() >= end:
                break
            time.sleep(min(SAMPLE_PERIOD_S, max(0.0, end - time.monotonic())))
        stats = rig.daemon_stats()
        stats["peak_rss_bytes"] = rig.rss_bytes("VmHWM")
        status = rig.terminate()
    return ready_s, samples, stats, status


def run() -> list[Row]:
    minutes = float(os.environ.get("TDSP_BENCH_DAEMON_MINUTES", "2"))
    detector = os.environ.get("TDSP_BENCH_DAEMON_DETECTOR", "fp32")
    input_size = int(os.environ.get("TDSP_BENCH_DAEMON_INPUT_SIZE", "320"))
    pose = os.environ.get("TDSP_BENCH_DAEMON_POSE", "none")
    ready_s, samples, stats, status = run_daemon(minutes, detector, input_size, pose)
    csv = os.environ.get("TDSP_BENCH_DAEMON_CSV")
    if csv:
        Path(csv).write_text("t_s,rss_mib\n" + "".join(
            f"{t:.1f},{rss / 2**20:.1f}\n" for t, rss in samples))
    rows: list[Row] = [
        ("daemon start to READY", round(ready_s, 2), "s", "< 30 (models warmed up)"),
        *rss_rows(minutes, (detector, input_size, pose), samples, stats),
        ("daemon frames processed", float(stats["counters"].get("frames_processed", 0)),
         "frames", f"{minutes * 600:.0f} offered at 10 fps"),
        ("daemon descriptions", float(stats["counters"].get("descriptions", 0)), "crops", "> 0"),
        ("daemon exit status after SIGTERM", float(status), "", "0"),
    ]
    for stage, latency in stats["latency"].items():
        if latency.get("n"):
            rows.append((f"daemon {stage} p50", latency["p50_ms"], "ms", "-"))
            rows.append((f"daemon {stage} p95", latency["p95_ms"], "ms", "-"))
    if (detector, input_size, pose) != DEPLOYED and \
            os.environ.get("TDSP_BENCH_DAEMON_DEPLOYED", "1") != "0":
        _, samples, stats, _ = run_daemon(minutes, *DEPLOYED)
        rows.extend(rss_rows(minutes, DEPLOYED, samples, stats))
    return rows


def rss_rows(minutes: float, setup: tuple[str, int, str], samples: list[tuple[float, int]],
             stats: dict) -> list[Row]:
    """Last and peak RSS of a run; the peak is the kernel's high-water mark (VmHWM)."""
    peak = max(stats["peak_rss_bytes"], *(rss for _, rss in samples))
    name = f"{setup[0]} detector at {setup[1]}, pose {setup[2]}"
    goal_mib = f"<= {RSS_GOAL_BYTES / 2**20:.0f} (300 MB)"
    return [
        (f"daemon RSS after {minutes:g} min ({name})", round(samples[-1][1] / 2**20, 1), "MiB",
         goal_mib),
        (f"daemon peak RSS over {minutes:g} min ({name})", round(peak / 2**20, 1), "MiB",
         goal_mib),
        (f"daemon peak RSS over {minutes:g} min ({name})", round(peak / 1e6, 1), "MB",
         "<= 300"),
    ]


if __name__ == "__main__":
    for name, value, unit, goal in run():
        print(f"{name:40s} {value:10.2f} {unit:7s} goal {goal}")
