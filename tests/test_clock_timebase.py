"""The shared time base (robot_runtime/clock.py TimeBase): stamps on the shared clock, steps of
it found against the monotonic clock; and each HIL robot's own clock (hil/wiring/clocks.py)."""

from __future__ import annotations

import pytest

from hil.wiring.clocks import RobotClock, robot_clocks
from robot_runtime.clock import STEP_TOLERANCE_S, ManualClock, TimeBase

HOUR_S = 3600.0


def _timebase(clock: RobotClock, world: ManualClock) -> TimeBase:
    return TimeBase(lambda: clock.read(world.now()), world.now)


@pytest.mark.parametrize("offset_s", [0.0, 5 * HOUR_S, -7 * HOUR_S])
@pytest.mark.parametrize("drift_ppm", [100.0, -100.0])
def test_offsets_of_hours_and_drift_are_not_steps(offset_s: float, drift_ppm: float) -> None:
    world = ManualClock(1_000.0)  # the robot's monotonic clock (its own boot)
    clock = RobotClock(offset_s, drift_ppm)
    base = _timebase(clock, world)
    stamps = []
    for _ in range(24 * 60):  # a day, read once a minute
        stamps.append(base.now())
        world.advance(60.0)
    assert base.take_steps() == 0.0 and base.steps_seen == 0
    assert stamps == sorted(stamps)
    assert stamps[0] == pytest.approx(offset_s + 1_000.0 * (1 + drift_ppm * 1e-6))
    # a day at 100 ppm: 8.6 s off the monotonic clock, in steps of 6 ms, none a "step"
    span = stamps[-1] - stamps[0]
    assert span - 1439 * 60.0 == pytest.approx(1439 * 60.0 * drift_ppm * 1e-6)


@pytest.mark.parametrize("step_s", [3 * HOUR_S, -3 * HOUR_S, 2.5, -1.5])
def test_a_step_is_found_with_its_size(step_s: float) -> None:
    world = ManualClock(50.0)
    clock = RobotClock(2 * HOUR_S, 100.0)
    base = _timebase(clock, world)
    base.now()
    world.advance(10.0)
    clock.step(step_s)
    base.now()
    world.advance(10.0)
    base.now()
    assert base.steps_seen == 1
    assert base.take_steps() == pytest.approx(step_s, abs=1e-2)  # drift over 10 s: 1 ms
    assert base.take_steps() == 0.0  # taken once


def test_a_delta_within_the_tolerance_is_no_step() -> None:
    world = ManualClock()
    clock = RobotClock()
    base = _timebase(clock, world)
    base.now()
    clock.step(0.9 * STEP_TOLERANCE_S)  # NTP slewing, or a small correction
    base.now()
    assert base.steps_seen == 0


def test_a_capture_is_stamped_by_its_age_on_the_monotonic_clock() -> None:
    world = ManualClock(100.0)
    clock = RobotClock(HOUR_S)
    base = _timebase(clock, world)
    captured_at = world.now()
    world.advance(0.25)  # the crop waited 250 ms for the describer
    assert base.stamp(captured_at) == pytest.approx(HOUR_S + 100.0)
    assert base.last() == pytest.approx(HOUR_S + 100.25)


def test_the_hil_gives_each_robot_its_own_clock() -> None:
    clocks = robot_clocks([0, 1, 2], offset_s=HOUR_S, drift_ppm=100.0)
    readings = [clocks[r].read(1_000.0) for r in (0, 1, 2)]
    assert readings == pytest.approx([1_000.0 - 0.1, HOUR_S + 1_000.0 + 0.1,
                                      2 * HOUR_S + 1_000.0 - 0.1])
