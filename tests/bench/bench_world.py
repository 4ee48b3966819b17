"""World simulation speed: one step of the crowded scenarios (``python -m tests.bench world``)."""

from __future__ import annotations

import time

from hil.world.scenario import load_scenario
from hil.world.simulation import World

WARMUP_STEPS = 100
TIMED_STEPS = 2000


def step_ms(name: str) -> float:
    """Mean wall time of one world step [ms], robots driving arcs."""
    world = World(load_scenario(name))
    commands = {r: (0.5, 0.2 if r % 2 else -0.2) for r in world.robot_ids}
    for _ in range(WARMUP_STEPS):
        world.step(commands)
    start = time.perf_counter()
    for _ in range(TIMED_STEPS):
        world.step(commands)
    return (time.perf_counter() - start) / TIMED_STEPS * 1e3


def proximity_ms(name: str) -> float:
    """Mean wall time of reading all robots' proximity rings after a step [ms]."""
    world = World(load_scenario(name))
    start = time.perf_counter()
    for _ in range(500):
        world.step({})
        world.proximity_all()
    return (time.perf_counter() - start) / 500 * 1e3


def run() -> list[tuple[str, float, str, str]]:
    return [
        ("step, 50 people + 8 robots (eight-robots)", step_ms("eight-robots"), "ms", "<= 1"),
        ("step, 6 people + 4 robots (six-people)", step_ms("six-people"), "ms", "-"),
        ("step + proximity, eight-robots", proximity_ms("eight-robots"), "ms", "-"),
    ]
