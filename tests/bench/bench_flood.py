"""A flooding key holder against an honest pair: ``python -m tests.bench flood``.

The scenario of :mod:`tests.swarm_flood` (300 observations synced from ``a`` to ``b`` in 2 kB
chunks; the flooder re-asks ``a`` for a full sync whenever a session ends and sends 20 queries
per tick). Sync time is on robots ticking every 0.2 s (``pipeline.exchange_period_s``): a round
lasts the period, or longer when a tick's work on ``a`` or ``b`` takes longer. Goal (issue 14):
the flooded sync time within 1.5x of the quiet one.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

from tests.swarm_flood import honest_sync


def run() -> list[tuple[str, float, str, str]]:
    with tempfile.TemporaryDirectory() as tmp:
        alone = honest_sync(Path(tmp) / "alone", flood=False)
        flooded = honest_sync(Path(tmp) / "flooded", flood=True)
    return [
        ("honest sync, quiet: ticks", alone.ticks, "ticks", "-"),
        ("honest sync, flooded: ticks", flooded.ticks, "ticks", "-"),
        ("honest sync, quiet: time on robots", alone.robot_s, "s", "-"),
        ("honest sync, flooded: time on robots", flooded.robot_s, "s", "-"),
        ("flooded / quiet sync time", flooded.robot_s / alone.robot_s, "x", "<= 1.5"),
        ("server CPU in its ticks, flooded / quiet", flooded.server_cpu_s / alone.server_cpu_s,
         "x", "-"),
        ("server tick, flooded (mean)", 1000 * flooded.server_cpu_s / flooded.ticks, "ms",
         "< 200 (the period)"),
        ("chunks served to the flooder meanwhile", flooded.chunks_to_flooder, "chunks", "-"),
    ]


if __name__ == "__main__":
    for row in run():
        print(row)
