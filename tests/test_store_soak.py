"""Soak: 300,000 observations through a small store; its size and the process RSS stay flat.

The store holds at most 6,400 observations and 8 MiB, so the stream passes its caps some 45 times
over. ``TDSP_SOAK_OBSERVATIONS=1000000`` runs the longer soak of earlier versions.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from storage.limits import StoreLimits
from storage.store import Store
from storage.writer_setup import wal_limit_bytes
from tdsp_core.attributes import PersonAttributes
from tdsp_core.types import MergeRecord, Observation

TOTAL = int(os.environ.get("TDSP_SOAK_OBSERVATIONS", "300000"))
BATCH = 1_000
SAMPLE_EVERY = 25_000
WARM_FROM = max(100_000, TOTAL // 5)  # past the first enforcement passes, which rewrite the file
CONFIG = StoreLimits(
    max_observations_per_cluster=16,
    max_clusters=400,
    max_db_bytes=8 << 20,
    max_merges=300,
    thumbnails_per_cluster=2,
    enforce_every=512,
)


def _rss_bytes() -> int:
    with open("/proc/self/status") as handle:
        for line in handle:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) * 1024
    raise RuntimeError("no VmRSS in /proc/self/status")


def _wal_bytes(path: Path) -> int:
    wal = path.with_name(path.name + "-wal")
    return wal.stat().st_size if wal.exists() else 0


class _Stream:
    """People arrive one after another; each observation goes to one of the 24 newest people."""

    def __init__(self, seed: int = 0) -> None:
        rng = np.random.default_rng(seed)
        bank = rng.normal(size=(2_048, 384)).astype(np.float32)
        self.bank = bank / np.linalg.norm(bank, axis=1, keepdims=True)
        self.rng = rng
        self.thumbnail = bytes(rng.integers(0, 256, 3_000, dtype=np.uint8))
        self.attributes = PersonAttributes(upper_type="t-shirt", upper_color="green")
        self.now = 0.0  # the shared clock of the stream: the newest observation's time [s]

    def batch(self, store: Store, size: int) -> list[tuple[Observation, str]]:
        picks = self.rng.integers(0, len(self.bank), size)
        people = self.rng.integers(0, 24, size)
        items = []
        for pick, person in zip(picks.tolist(), people.tolist(), strict=True):
            seq = store.next_seq()
            cluster = max(0, seq // 40 - person)  # a new person every 40 observations
            obs = Observation(
                obs_id=f"r1:{seq}",
                origin="r1",
                seq=seq,
                track_id=cluster,
                t=seq * 0.1,
                frame=seq,
                box=(10.0, 20.0, 60.0, 180.0),
                text="a woman in a green t-shirt",
                attributes=self.attributes,
                embedding=self.bank[pick],
                thumbnail=self.thumbnail if seq % 10 == 0 else None,
            )
            items.append((obs, f"r1:c{cluster}"))
            self.now = obs.t
        return items


@pytest.mark.slow
def test_a_long_stream_keeps_size_and_memory_flat(tmp_path: Path) -> None:
    path = tmp_path / "soak.sqlite"
    stream = _Stream()
    store = Store.open(path, CONFIG, "r1", clock=lambda: stream.now)
    samples: list[tuple[int, int, int, int]] = []  # (observations, db, WAL, RSS bytes)
    for done in range(BATCH, TOTAL + 1, BATCH):
        store.add_observations(stream.batch(store, BATCH))
        if done % 5_000 == 0:  # consolidation decided a merge of two recent fragments
            newest = done // 40
            store.record_merge(
                MergeRecord(
                    f"r1:c{newest - 3}", f"r1:c{newest - 2}", done * 0.1, "r1", store.next_seq()
                )
            )
        if done % SAMPLE_EVERY == 0:
            samples.append((done, path.stat().st_size, _wal_bytes(path), _rss_bytes()))
    store.enforce_bounds()  # the last merge may have overfilled a cluster until the next pass
    stats = store.stats()
    errors = store.integrity_errors()
    fullest = store._conn.execute("SELECT max(kept_count) FROM clusters").fetchone()[0]
    store.close()
    print("soak samples (observations, db bytes, WAL bytes, RSS bytes):", samples)
    print("soak final stats:", stats)
    assert errors == []
    assert stats["clusters"] <= CONFIG.max_clusters
    assert fullest <= CONFIG.max_observations_per_cluster
    assert stats["observations"] <= CONFIG.max_clusters * (CONFIG.max_observations_per_cluster)
    assert stats["merges"] <= CONFIG.max_merges and stats["members"] > 0
    warm = [s for s in samples if s[0] >= WARM_FROM]
    assert len(warm) >= 4, "the soak is too short to judge flatness"
    db_sizes = [s[1] for s in warm]
    wal_sizes = [s[2] for s in warm]
    rss = [s[3] for s in warm]
    assert max(db_sizes) <= 1.5 * CONFIG.max_db_bytes  # the page cap
    assert max(db_sizes) - db_sizes[0] <= 0.1 * CONFIG.max_db_bytes  # flat after warm-up
    # the WAL is checkpointed once past its limit: at most the limit plus one batch's pages
    assert max(wal_sizes) <= wal_limit_bytes(CONFIG.max_db_bytes) + 8 * BATCH * 1024
    assert max(rss) - rss[0] <= 16 << 20  # no growth beyond allocator noise
