"""Describer benchmarks (one thread): attribute describer per crop, text parser per sentence."""

from __future__ import annotations

import time

import numpy as np

from robot_runtime.perception.describers import AttributeDescriber
from robot_runtime.perception.describers.phrasing import varied_sentence
from robot_runtime.perception.textparse import parse_attributes
from tests.support.person_crops import draw_person


def _per_call_ms(function, items: list, repeat: int = 3) -> float:  # type: ignore[no-untyped-def]
    best = float("inf")
    for _ in range(repeat):
        start = time.perf_counter()
        for item in items:
            function(item)
        best = min(best, (time.perf_counter() - start) / len(items))
    return best * 1000.0


def run() -> list[tuple[str, float, str, str]]:
    import cv2

    cv2.setNumThreads(1)
    from hil.world.appearance import draw_cast

    cast = draw_cast(60, np.random.default_rng(0))
    small = [draw_person(p, height=100, seed=i) for i, p in enumerate(cast)]
    large = [draw_person(p, height=300, seed=i) for i, p in enumerate(cast)]
    describer = AttributeDescriber()
    varied = AttributeDescriber(phrasing="varied", seed=1)
    sentences = [varied_sentence(describer.analyse(c)[0], 1, i) for i, c in enumerate(small)]
    rows = [
        ("attributes describe, 100 px crop", _per_call_ms(describer.describe, small), "ms/crop",
         "<= 5"),
        ("attributes describe, 300 px crop", _per_call_ms(describer.describe, large), "ms/crop",
         "<= 5"),
        ("attributes describe varied, 100 px", _per_call_ms(varied.describe, small), "ms/crop",
         "<= 5"),
        ("text parse, VLM-style sentence", _per_call_ms(parse_attributes, sentences), "ms/sentence",
         "-"),
    ]
    return rows
