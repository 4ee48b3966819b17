"""Detector speed, int8 vs fp32 at 320 and 640 px, one thread, on vtest.avi frames.

Uses the prepared int8 models (``tdsp models prepare``) when the models directory has them,
else builds them into a temporary directory first (about a minute). Numbers on a shared
machine are noisy: read the ratio, not the absolute times.
"""

from __future__ import annotations

import logging
import os
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from robot_runtime.errors import ModelError
from robot_runtime.perception import models, quantize
from robot_runtime.perception.detector import OnnxDetector

REPO = Path(__file__).resolve().parents[2]
VIDEO = Path(os.environ.get("TDSP_TESTDATA", REPO / ".cache" / "testdata")) / "vtest.avi"
SIZES = (320, 640)
REPEATS = 3


def _median_ms(detector: OnnxDetector, frames: list[np.ndarray]) -> float:
    detector.detect(frames[0])
    times = []
    for _ in range(REPEATS):
        for frame in frames:
            start = time.perf_counter()
            detector.detect(frame)
            times.append(time.perf_counter() - start)
    return 1000.0 * statistics.median(times)


def _int8_model(size: int, frames: list[np.ndarray], scratch: Path) -> Path:
    try:
        return models.find_prepared(models.int8_key(size))[0]
    except ModelError:
        source = models.packaged_model(models.DEFAULT_DETECTOR)
        quantize.prepare_int8(source, size, frames, scratch, min_agreement=0.0)
        return scratch / f"{models.int8_key(size)}.onnx"


def run() -> list[tuple[str, float, str, str]]:
    logging.getLogger("root").setLevel(logging.ERROR)  # onnxruntime's pre-processing advice
    all_frames = quantize.read_frames(VIDEO, 64)
    timed = all_frames[1::4][:12]
    rows: list[tuple[str, float, str, str]] = []
    with tempfile.TemporaryDirectory(prefix="tdsp-bench-") as scratch:
        for size in SIZES:
            fp32 = OnnxDetector(models.packaged_model(models.DEFAULT_DETECTOR), size, threads=1)
            int8 = OnnxDetector(_int8_model(size, all_frames, Path(scratch)), size, threads=1)
            fp32_ms, int8_ms = _median_ms(fp32, timed), _median_ms(int8, timed)
            agreement = quantize.measure_agreement(fp32, int8, all_frames[3::4])
            rows += [
                (f"fp32 {size}px", fp32_ms, "ms/frame", ""),
                (f"int8 {size}px", int8_ms, "ms/frame", ""),
                (f"int8 speed-up {size}px", fp32_ms / int8_ms, "x", ">= 1.8"),
                (f"int8 recall vs fp32 {size}px", 100 * agreement.recall, "%",
                 ">= 95 (margin 0.05)"),
                (f"int8 strict recall vs fp32 {size}px", 100 * agreement.strict_recall, "%", ""),
                (f"fp32 detections {size}px", agreement.reference_detections, "boxes",
                 f"{agreement.frames} frames"),
            ]
    return rows
