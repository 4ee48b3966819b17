"""``tdsp hil chaos``: one HIL run with a fixed set of faults, and their table (``make chaos``).

The ``chaos`` scenario (2 robots, 4 people, 45 simulated seconds) with, in order: robot 1's
serial line cut for 3 s, robot 0's camera frozen for 4 s, the radio between them cut for 8 s,
and robot 1's daemon killed with SIGKILL (restarted after systemd's RestartSec). The robots'
``exchange.cooldown_s`` is 5 s instead of 30 s: a pair syncs at most once per cooldown, so with
the default a partition's catch-up waits up to 30 s for the next sync, longer than this run.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

CHAOS_FAULTS = ("unplug:1@5+3", "stall:0@10+4", "partition:0,1@14+8", "kill:1@34")
CHAOS_OVERRIDES = ("exchange.cooldown_s=5",)
COLUMNS = (
    ("fault", "fault"), ("sim t", "sim_t"), ("survived", "survived"),
    ("committed lost", "committed_missing_after_restart"), ("ready [s]", "ready_after_restart_s"),
    ("store", "store_integrity"), ("motors stop [ms]", "motors_stopped"),
    ("link back [s]", "commands_again_after_replug_s"), ("frames frozen", "frames_frozen"),
    ("catch-up [sim s]", "catch_up_sim_s"), ("catch-up [B]", "catch_up_bytes"),
)


def fault_rows(faults: list[dict[str, Any]]) -> list[list[str]]:
    """The table's rows: one per fault, ``-`` where a figure does not apply."""
    rows = []
    for record in faults:
        record = dict(record)
        record["motors_stopped"] = record.get("motors_stopped_after_kill_ms",
                                              record.get("motors_stopped_after_unplug_ms"))
        alive = record.get("daemon_alive")
        if record["kind"] == "kill":
            alive = record.get("committed_missing_after_restart") == 0
        elif record["kind"] == "partition":
            alive = "catch_up_sim_s" in record
        elif record["kind"] == "clock" and "order_kept" in record:
            alive = record["committed_missing_after_step"] == 0 and record["order_kept"]
        record["survived"] = {True: "yes", False: "NO", None: "?"}[alive]
        rows.append(["-" if record.get(key) is None else str(record[key]) for _, key in COLUMNS])
    return rows


def format_table(faults: list[dict[str, Any]]) -> str:
    header = [title for title, _ in COLUMNS]
    rows = fault_rows(faults)
    widths = [max(len(row[i]) for row in [header, *rows]) for i in range(len(header))]
    lines = [" | ".join(c.ljust(w) for c, w in zip(header, widths, strict=True)),
             "-+-".join("-" * w for w in widths)]
    lines += [" | ".join(c.ljust(w) for c, w in zip(row, widths, strict=True)) for row in rows]
    return "\n".join(lines)


def run_chaos(out: Path, detector: str = "fp32", progress: bool = True) -> dict[str, Any]:
    """Run the chaos scenario with :data:`CHAOS_FAULTS`; its metrics (with ``faults``)."""
    from hil.runner.evaluate import evaluate_run
    from hil.runner.run import RunRequest, run_hil

    request = RunRequest(scenario="chaos", out=out, detector=detector, progress=progress,
                         faults=CHAOS_FAULTS, overrides=CHAOS_OVERRIDES)
    return evaluate_run(run_hil(request))
