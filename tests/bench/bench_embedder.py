"""Sentence embedder speed, one thread: alone and in batches of 16 (person descriptions)."""

from __future__ import annotations

import statistics
import time
from pathlib import Path

import numpy as np

from robot_runtime.perception.embedder import MiniLmEmbedder

FIXTURE = Path(__file__).resolve().parents[1] / "fixtures" / "minilm_reference.npz"
REPEATS = 5


def run() -> list[tuple[str, float, str, str]]:
    sentences = [str(s) for s in np.load(FIXTURE)["sentences"] if str(s)]
    embedder = MiniLmEmbedder(threads=1, batch_size=16)
    embedder.embed(sentences[:2])
    alone = []
    for _ in range(REPEATS):
        for sentence in sentences:
            start = time.perf_counter()
            embedder.embed([sentence])
            alone.append(time.perf_counter() - start)
    batch = sentences[:16]
    batched = []
    for _ in range(REPEATS * 2):
        start = time.perf_counter()
        embedder.embed(batch)
        batched.append((time.perf_counter() - start) / len(batch))
    return [
        ("embed alone", 1000 * statistics.median(alone), "ms/sentence", "<= 3"),
        ("embed batch of 16", 1000 * statistics.median(batched), "ms/sentence", "<= 1"),
    ]
