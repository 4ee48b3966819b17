"""Visual embedders of the ve-sp baseline, one thread: re-id int8 alone and batched, histogram."""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable, Sequence

import numpy as np

from robot_runtime.perception.visual import ColorHistogramEmbedder, OnnxReidEmbedder

REPEATS = 20


def _per_crop_ms(embed: Callable[[Sequence[np.ndarray]], np.ndarray],
                 crops: list[np.ndarray], batch: int) -> float:
    """Median over repeats of the time per crop [ms], ``batch`` crops per call."""
    times = []
    for _ in range(REPEATS):
        start = time.perf_counter()
        for first in range(0, len(crops), batch):
            embed(crops[first:first + batch])
        times.append((time.perf_counter() - start) / len(crops))
    return 1000 * statistics.median(times)


def run() -> list[tuple[str, float, str, str]]:
    rng = np.random.default_rng(0)
    crops = [rng.integers(0, 256, (int(h), int(h) // 2, 3), dtype=np.uint8)
             for h in rng.integers(60, 300, 16)]
    reid = OnnxReidEmbedder(threads=1, batch_size=16)
    histogram = ColorHistogramEmbedder()
    reid.embed(crops)
    return [
        ("visual reid int8 alone", _per_crop_ms(reid.embed, crops, 1), "ms/crop", "<= 5"),
        ("visual reid int8 batch of 16", _per_crop_ms(reid.embed, crops, 16), "ms/crop", "<= 3"),
        ("visual histogram", _per_crop_ms(histogram.embed, crops, 16), "ms/crop", "<= 1"),
    ]
