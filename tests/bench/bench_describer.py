"""Describer benchmarks (one thread): attribute describer per crop, text parser per sentence."""

from __future__ import annotations

import time

import numpy as np

from robot_runtime.perception.describers import AttributeDescriber
from robot_runtime.perception.describers.phrasing import varied_sentence
from robot_runtime.perception.textparse import parse_attributes
from tests.support.person_crops import draw_person


def _per_call_ms(function, items: list, repeat: int = 3) -> float:  # type: ignore[no-untyped-def]
    """Best of ``repeat`` runs, process CPU time per call [ms]: on a shared machine wall time
    mostly measures the neighbours."""
    best = float("inf")
    for _ in range(repeat):
        start = time.process_time()
        for item in items:
            function(item)
        best = min(best, (time.process_time() - start) / len(items))
    return best * 1000.0


def run() -> list[tuple[str, float, str, str]]:
    import cv2

    cv2.setNumThreads(1)
    from hil.world.appearance import draw_cast

    cast = draw_cast(60, np.random.default_rng(0))
    from hil.evaluation.describer import simulated_samples

    small = [draw_person(p, height=100, seed=i) for i, p in enumerate(cast)]
    large = [draw_person(p, height=300, seed=i) for i, p in enumerate(cast)]
    rendered = [crop for crop, _ in simulated_samples("fifty-people", frames=10, seed=1)]
    describer = AttributeDescriber()
    varied = AttributeDescriber(phrasing="varied", seed=1)
    sentences = [varied_sentence(describer.analyse(c)[0], 1, i) for i, c in enumerate(small)]
    rows = [
        ("attributes describe, 100 px crop", _per_call_ms(describer.describe, small), "ms CPU/crop",
         "<= 5"),
        ("attributes describe, 300 px crop", _per_call_ms(describer.describe, large), "ms CPU/crop",
         "<= 5"),
        ("attributes describe varied, 100 px", _per_call_ms(varied.describe, small), "ms CPU/crop",
         "<= 5"),
        (f"attributes describe, {len(rendered)} rendered crops",
         _per_call_ms(describer.describe, rendered), "ms CPU/crop", "<= 5"),
        ("text parse, VLM-style sentence", _per_call_ms(parse_attributes, sentences), "ms/sentence",
         "-"),
    ]
    rows.extend(_pose_rows(rendered))
    rows.extend(_accuracy_rows())
    return rows


def _per_call_p95_ms(function, items: list, repeat: int = 2) -> tuple[float, float]:  # type: ignore[no-untyped-def]
    """Median and p95 over items of each call's process CPU time (best of ``repeat``) [ms]."""
    best = np.full(len(items), np.inf)
    for _ in range(repeat):
        for i, item in enumerate(items):
            start = time.process_time()
            function(item)
            best[i] = min(best[i], time.process_time() - start)
    return float(np.median(best)) * 1000.0, float(np.percentile(best, 95)) * 1000.0


def _pose_rows(rendered: list) -> list[tuple[str, float, str, str]]:
    """The default describer (BlazePose keypoints + mask on LiteRT, one thread) per crop."""
    from hil.evaluation.real_set import load_real_set
    from robot_runtime.perception.pose import LiteRtPose
    from tests.conftest import TESTDATA

    pose = LiteRtPose(threads=1)
    describer = AttributeDescriber(pose=pose)
    real = [s.crop for s in load_real_set(TESTDATA)]
    rows = []
    for label, crops in (("67 real crops", real), (f"{len(rendered)} rendered crops", rendered)):
        median, p95 = _per_call_p95_ms(describer.describe, crops)
        rows.append((f"pose describer p95, {label}", p95, "ms CPU/crop", "<= 50"))
        rows.append((f"pose describer median, {label}", median, "ms CPU/crop", "-"))
    median, p95 = _per_call_p95_ms(pose.estimate, real)
    rows.append(("pose model alone p95, 67 real crops", p95, "ms CPU/crop", "-"))
    return rows


def _accuracy_rows() -> list[tuple[str, float, str, str]]:
    """Accuracy on rendered HIL crops >= 80 px tall (fifty-people, seed 0): not a timing, but
    the lead's table is where the numbers are read."""
    from hil.evaluation.describer import EVAL_KEYS, evaluate, simulated_samples

    samples = list(simulated_samples("fifty-people", frames=40, seed=0, stride=10))
    # Every decision stated (no confidence cut), as tests/test_describer_accuracy.py holds them.
    result = evaluate(AttributeDescriber(min_slot_confidence=0.0), samples)
    return [(f"accuracy {key} ({len(samples)} rendered crops)", 100.0 * result.accuracy(key), "%",
             ">= 85") for key in EVAL_KEYS]
