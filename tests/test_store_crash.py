"""Kill the writer process with SIGKILL in the middle of transactions: nothing committed is lost,
nothing half-written appears, and the file passes SQLite's integrity check."""

from __future__ import annotations

import os
import select
import signal
import subprocess
import sys
import time
from pathlib import Path

from robot_runtime.config.store import StoreConfig
from storage.reader import StoreReader
from storage.store import Store

REPO = Path(__file__).resolve().parents[1]
BATCH = 3_000

WRITER = """
import sys
import time
import numpy as np
from robot_runtime.config.store import StoreConfig
from robot_runtime.types import MergeRecord
from storage.store import Store
from tests.support.store_factory import make_observation

config = StoreConfig(max_observations_per_cluster=10_000, enforce_every=1_000_000)
store = Store.open(sys.argv[1], config, "r1")
rng = np.random.default_rng(int(sys.argv[2]))
batch = int(sys.argv[3])
while True:
    first = store.next_seq()
    seqs = [first] + [store.next_seq() for _ in range(batch - 1)]
    items = [
        (make_observation(s, rng=rng, track_id=first, thumbnail=b"j" * 400), f"r1:b{first}")
        for s in seqs
    ]
    print("begin", first, flush=True)
    start = time.perf_counter()
    store.add_observations(items)
    took = time.perf_counter() - start
    store.record_merge(MergeRecord(f"r1:b{first}", "r1:main", 0.0, "r1", store.next_seq()))
    print("committed", first, took, flush=True)
"""


def _readline(proc: subprocess.Popen[str], timeout: float) -> str:
    ready, _, _ = select.select([proc.stdout], [], [], timeout)
    assert ready, "the writer process went silent"
    assert proc.stdout is not None
    return proc.stdout.readline().strip()


def _run_and_kill(path: Path, seed: int, fraction: float) -> tuple[list[int], int]:
    """Start a writer, let it commit two batches, SIGKILL it inside the third transaction.

    The kill comes ``fraction`` of the previous batch's ``add_observations`` time after the
    batch starts (encoding comes first, the SQL transaction takes the later part).

    Returns:
        The first seq of every committed batch, and of the batch that was killed.
    """
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONPATH": str(REPO)}
    proc = subprocess.Popen(
        [sys.executable, "-c", WRITER, str(path), str(seed), str(BATCH)],
        cwd=REPO,
        env=env,
        stdout=subprocess.PIPE,
        text=True,
    )
    committed: list[int] = []
    took = 0.0
    try:
        while True:
            line = _readline(proc, 60)
            kind, *fields = line.split()
            if kind == "committed":
                committed.append(int(fields[0]))
                took = float(fields[1])
            elif kind == "begin" and len(committed) >= 2:
                time.sleep(took * fraction)
                os.kill(proc.pid, signal.SIGKILL)
                killed = int(fields[0])
                break
            elif kind != "begin":
                raise AssertionError(f"unexpected writer output {line!r}")
    finally:
        proc.wait(timeout=30)
        assert proc.stdout is not None
        proc.stdout.close()
    assert proc.returncode == -signal.SIGKILL
    return committed, killed


def test_sigkill_mid_transaction_loses_nothing_committed(tmp_path: Path) -> None:
    path = tmp_path / "store.sqlite"
    committed: list[int] = []
    lost_in_flight = 0
    for round_index, fraction in enumerate((0.55, 0.7, 0.85)):
        done, killed = _run_and_kill(path, round_index, fraction)
        committed += done
        reader = StoreReader.open_readonly(path)
        assert reader.integrity_errors() == []
        vector = reader.version_vector()
        rows = reader.observations_after({}, limit=1_000_000)
        merged = {m.absorbed for m in reader.merges_after({}, limit=1_000_000)}
        reader.close()
        batches: dict[int, set[int]] = {}
        for obs, _ in rows:
            batches.setdefault(obs.track_id, set()).add(obs.seq)
        for first in committed:  # every committed batch is there, whole, with its merge
            assert batches.get(first) == set(range(first, first + BATCH))
            assert f"r1:b{first}" in merged
        for first, seqs in batches.items():  # and no batch is there in part
            assert seqs == set(range(first, first + BATCH)), f"partial batch at {first}"
        assert max(o.seq for o, _ in rows) <= vector["r1"]
        lost_in_flight += killed not in batches
    print(f"killed before commit in {lost_in_flight} of 3 rounds")
    assert lost_in_flight >= 1  # at least one kill really landed before its commit
    # the writer can carry on where it stopped, with fresh sequence numbers
    store = Store.open(path, StoreConfig(), "r1")
    assert store.next_seq() > max(committed) + BATCH
    store.close()
