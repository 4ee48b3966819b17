"""Same scenario and seed -> the same world, bit for bit; different seeds -> different worlds."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np

from hil.world.scenario import load_scenario
from hil.world.simulation import World


def run(seed: int, steps: int = 200, read_sensors: bool = False) -> World:
    world = World(load_scenario("fifty-people-obstacles"), seed=seed)
    for k in range(steps):
        if read_sensors:
            world.proximity_all()
            world.odometry(0)
        world.step({r: (0.6, 0.4 * np.sin(0.03 * k + r)) for r in world.robot_ids})
    return world


def state_of(world: World) -> bytes:
    return b"".join(a.tobytes() for a in (
        world.crowd.pos, world.crowd.vel, world.crowd.gait_phase, world.fleet.pose,
        world.fleet.odom_pose, world.proximity_all()))


def test_same_seed_same_world_bit_for_bit() -> None:
    a, b = run(7), run(7)
    assert state_of(a) == state_of(b)
    assert a.snapshot() == b.snapshot()
    assert a.people_attributes() == b.people_attributes()


def test_reading_sensors_does_not_change_the_world() -> None:
    assert state_of(run(7, read_sensors=True)) == state_of(run(7))


def test_different_seeds_differ() -> None:
    scenario = load_scenario("fifty-people")
    a, b = World(scenario, seed=1), World(scenario, seed=2)
    assert not np.array_equal(a.crowd.pos, b.crowd.pos)
    assert [d for _, _, d in a.people_attributes()] != [d for _, _, d in b.people_attributes()]


def test_time_advances_by_dt() -> None:
    world = World(load_scenario("smoke"))
    for _ in range(10):
        world.step({})
    assert world.step_count == 10
    assert world.t == 10 * world.scenario.dt_s
    assert world.snapshot().t == world.t and world.snapshot().step == 10


FINGERPRINT = """
import hashlib, json
from hil.world.scenario import load_scenario
from hil.world.simulation import World
w = World(load_scenario("eight-robots"), seed=5)
for k in range(100):
    w.step({r: (0.5, 0.3) for r in w.robot_ids})
blob = w.crowd.pos.tobytes() + w.fleet.odom_pose.tobytes() + w.proximity_all().tobytes()
looks = [(a.attributes.to_dict(), a.upper_rgb, a.height_m) for a in w.appearances]
blob += json.dumps(looks).encode()
print(hashlib.sha256(blob).hexdigest())
"""


def test_same_world_across_processes_and_hash_seeds() -> None:
    digests = set()
    for hash_seed in ("1", "2"):
        env = {**os.environ, "PYTHONHASHSEED": hash_seed, "OMP_NUM_THREADS": "1"}
        out = subprocess.run([sys.executable, "-c", FINGERPRINT], env=env, check=True,
                             capture_output=True, text=True, timeout=60)
        digests.add(out.stdout.strip())
    assert len(digests) == 1
