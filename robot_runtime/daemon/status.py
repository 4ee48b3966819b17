"""The daemon's counters and stage latencies, for ``tdsp status`` and the ``stats`` method."""

from __future__ import annotations

import os
import threading
from collections import Counter, deque
from typing import Any

import numpy as np

LATENCY_SAMPLES = 512  # recent samples kept per stage


class Latency:
    """Recent durations of one stage, bounded; reports p50/p95 in milliseconds."""

    def __init__(self, samples: int = LATENCY_SAMPLES) -> None:
        self._samples: deque[float] = deque(maxlen=samples)

    def add(self, seconds: float) -> None:
        self._samples.append(seconds)

    def summary(self) -> dict[str, float]:
        if not self._samples:
            return {"p50_ms": 0.0, "p95_ms": 0.0, "n": 0}
        values = np.fromiter(self._samples, dtype=np.float64) * 1e3
        return {"p50_ms": round(float(np.percentile(values, 50)), 3),
                "p95_ms": round(float(np.percentile(values, 95)), 3), "n": len(values)}


class DaemonStatus:
    """Thread-safe counters and latencies shared by the daemon's stages."""

    STAGES = ("camera", "detect", "track", "describe", "embed", "cluster", "store", "exchange")

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self.counters: Counter[str] = Counter()
        self.latency = {stage: Latency() for stage in self.STAGES}

    def count(self, name: str, n: int = 1) -> None:
        with self._lock:
            self.counters[name] += n

    def time(self, stage: str, seconds: float) -> None:
        with self._lock:
            self.latency[stage].add(seconds)

    def snapshot(self) -> dict[str, Any]:
        with self._lock:
            return {"counters": dict(self.counters),
                    "latency": {s: lat.summary() for s, lat in self.latency.items()},
                    "rss_bytes": rss_bytes()}


def rss_bytes() -> int:
    """Resident set size of this process [bytes] (Linux ``/proc/self/statm``)."""
    try:
        with open("/proc/self/statm") as handle:
            return int(handle.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, IndexError):
        return 0
