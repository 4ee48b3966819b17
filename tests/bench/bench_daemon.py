"""Daemon benchmarks: start to READY, RSS over a run, stage latencies from ``tdsp status``.

The real daemon (``tdsp run``) on a robot-like rig (:mod:`tests.support.daemon_rig`): vtest.avi
looped at 10 fps, fp32 detector at 320 px, reference firmware on a pty. The run lasts
``$TDSP_BENCH_DAEMON_MINUTES`` (default 2; the 300 MB goal is about a long run: use 10 or more);
``$TDSP_BENCH_DAEMON_DETECTOR=int8`` runs the deployed detector (needs ``tdsp models prepare``
for 320 px, found through ``$TDSP_MODELS_DIR``) instead of the packaged fp32 one.
``python -m tests.bench.bench_daemon`` prints the rows and writes the RSS samples as CSV when
``$TDSP_BENCH_DAEMON_CSV`` names a file. Timings on a shared machine are noisy.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

from tests.support.daemon_rig import REPO, DaemonRig

Row = tuple[str, float, str, str]
VIDEO = Path(os.environ.get("TDSP_TESTDATA", REPO / ".cache" / "testdata")) / "vtest.avi"
SAMPLE_PERIOD_S = 10.0


def run_daemon(minutes: float, detector: str = "fp32"
               ) -> tuple[float, list[tuple[float, int]], dict, int]:
    """(start-to-READY [s], [(t [s], RSS [bytes])], final daemon stats, exit status)."""
    with DaemonRig(VIDEO, {"detector": {"model": detector}}) as rig:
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
        status = rig.terminate()
    return ready_s, samples, stats, status


def run() -> list[Row]:
    minutes = float(os.environ.get("TDSP_BENCH_DAEMON_MINUTES", "2"))
    detector = os.environ.get("TDSP_BENCH_DAEMON_DETECTOR", "fp32")
    ready_s, samples, stats, status = run_daemon(minutes, detector)
    csv = os.environ.get("TDSP_BENCH_DAEMON_CSV")
    if csv:
        Path(csv).write_text("t_s,rss_mib\n" + "".join(
            f"{t:.1f},{rss / 2**20:.1f}\n" for t, rss in samples))
    peak = max(rss for _, rss in samples)
    rows: list[Row] = [
        ("daemon start to READY", round(ready_s, 2), "s", "< 30 (models warmed up)"),
        (f"daemon RSS after {minutes:g} min ({detector} detector)",
         round(samples[-1][1] / 2**20, 1), "MiB", "<= 300"),
        (f"daemon peak RSS over {minutes:g} min ({detector} detector)",
         round(peak / 2**20, 1), "MiB", "<= 300"),
        ("daemon frames processed", float(stats["counters"].get("frames_processed", 0)),
         "frames", f"{minutes * 600:.0f} offered at 10 fps"),
        ("daemon descriptions", float(stats["counters"].get("descriptions", 0)), "crops", "> 0"),
        ("daemon exit status after SIGTERM", float(status), "", "0"),
    ]
    for stage, latency in stats["latency"].items():
        if latency.get("n"):
            rows.append((f"daemon {stage} p50", latency["p50_ms"], "ms", "-"))
            rows.append((f"daemon {stage} p95", latency["p95_ms"], "ms", "-"))
    return rows


if __name__ == "__main__":
    for name, value, unit, goal in run():
        print(f"{name:40s} {value:10.2f} {unit:7s} goal {goal}")
