"""World simulation speed: one step of the crowded scenarios (``python -m tests.bench world``)."""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable

from hil.world.scenario import load_scenario
from hil.world.simulation import World

WARMUP_STEPS = 100
BLOCKS = 5
BLOCK_STEPS = 400


def step_ms(name: str, clock: Callable[[], float] = time.perf_counter) -> float:
    """Median over blocks of the mean time of one world step [ms], robots driving arcs.

    The median of several blocks damps other processes' load on a shared machine; with
    ``clock=time.process_time`` it counts only this process's CPU time (waiting for a core on a
    busy machine excluded).
    """
    world = World(load_scenario(name))
    commands = {r: (0.5, 0.2 if r % 2 else -0.2) for r in world.robot_ids}
    for _ in range(WARMUP_STEPS):
        world.step(commands)
    blocks = []
    for _ in range(BLOCKS):
        start = clock()
        for _ in range(BLOCK_STEPS):
            world.step(commands)
        blocks.append((clock() - start) / BLOCK_STEPS * 1e3)
    return statistics.median(blocks)


def proximity_ms(name: str) -> float:
    """Median over blocks of one step plus reading all robots' proximity rings [ms]."""
    world = World(load_scenario(name))
    blocks = []
    for _ in range(BLOCKS):
        start = time.perf_counter()
        for _ in range(BLOCK_STEPS // 2):
            world.step({})
            world.proximity_all()
        blocks.append((time.perf_counter() - start) / (BLOCK_STEPS // 2) * 1e3)
    return statistics.median(blocks)


def run() -> list[tuple[str, float, str, str]]:
    return [
        ("step, 50 people + 8 robots (eight-robots)", step_ms("eight-robots"), "ms", "<= 1"),
        ("step, eight-robots, CPU time", step_ms("eight-robots", time.process_time), "ms", "<= 1"),
        ("step, 6 people + 4 robots (six-people)", step_ms("six-people"), "ms", "-"),
        ("step + proximity, eight-robots", proximity_ms("eight-robots"), "ms", "-"),
    ]
