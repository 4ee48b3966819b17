"""Clocks: the monotonic wall clock for robots, a manual one for deterministic runs and tests."""

from __future__ import annotations

import time


class MonotonicClock:
    """``time.monotonic()``."""

    def now(self) -> float:
        return time.monotonic()


class ManualClock:
    """A clock that only moves when told to (lock-step HIL runs, tests)."""

    def __init__(self, start: float = 0.0) -> None:
        self._now = start

    def now(self) -> float:
        return self._now

    def advance(self, seconds: float) -> None:
        if seconds < 0:
            raise ValueError(f"a clock cannot go back ({seconds} s)")
        self._now += seconds

    def set(self, t: float) -> None:
        if t < self._now:
            raise ValueError(f"a clock cannot go back (from {self._now} to {t})")
        self._now = t
