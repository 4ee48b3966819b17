"""Clocks: monotonic for durations, shared (wall) for what is stored or sent, manual for tests.

Each robot's monotonic clock starts at its own boot, so a monotonic time means nothing to
another robot or after a restart: it only measures durations (timeouts, periods, latency).
Times that are stored or exchanged come from the shared clock through a :class:`TimeBase`,
which also detects steps of that clock (see docs/store.md, "Time base").
"""

from __future__ import annotations

import logging
import threading
import time
from collections import deque
from collections.abc import Callable

logger = logging.getLogger(__name__)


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


class WallClock:
    """``time.time()``: the shared time base of what is stored and sent [s since the epoch].

    On a robot it is disciplined by NTP/chrony, like ROS 2 time (which is the system clock
    unless ``use_sim_time``), so every robot of a swarm reads the same time up to sync error.
    """

    def now(self) -> float:
        return time.time()


#: A shared-clock delta that differs from the monotonic delta by more than this is a step [s].
#: Above any sync error or drift between two reads (100 ppm over an hour is 0.36 s).
STEP_TOLERANCE_S = 1.0
#: Steps remembered until the store's writer takes them.
MAX_PENDING_STEPS = 64


class TimeBase:
    """Stamps on the shared clock, with steps of it detected against the monotonic clock.

    Every time that is stored or sent (observation ``t``, cluster first/last seen, merge ``t``)
    comes from :meth:`stamp`; durations stay on the monotonic clock. Between two reads the
    shared clock should advance as much as the monotonic one (up to drift and slewing); when
    the two deltas differ by more than ``tolerance_s``, the shared clock stepped (an NTP jump),
    and the difference is queued for :meth:`take_steps`, so the store's writer can move what it
    holds onto the new base (:meth:`storage.store.Store.rebase`): a step then neither ages nor
    reorders stored data.

    Args:
        shared: the shared clock (:class:`WallClock`, or the frame stamps of a HIL run) [s].
        monotonic: the local monotonic clock [s].
        tolerance_s: a delta mismatch above this is a step [s].
    """

    def __init__(self, shared: Callable[[], float], monotonic: Callable[[], float],
                 tolerance_s: float = STEP_TOLERANCE_S) -> None:
        self._shared = shared
        self._monotonic = monotonic
        self._tolerance_s = tolerance_s
        self._last: tuple[float, float] | None = None  # (shared, monotonic) of the last read
        self._steps: deque[float] = deque(maxlen=MAX_PENDING_STEPS)
        self._lock = threading.Lock()
        self.steps_seen = 0

    def now(self) -> float:
        """The shared time now [s], noting a step since the last read."""
        shared, mono = self._shared(), self._monotonic()
        with self._lock:
            if self._last is not None:
                step = (shared - self._last[0]) - (mono - self._last[1])
                if abs(step) > self._tolerance_s:
                    self._steps.append(step)
                    self.steps_seen += 1
                    logger.warning("shared clock stepped by %+.3f s", step)
            self._last = (shared, mono)
        return shared

    def monotonic(self) -> float:
        """The local monotonic time now [s] (for durations)."""
        return self._monotonic()

    def last(self) -> float:
        """The shared time of the last read [s] (reads now on first use); never notes a step, so
        a reader of it (the store's retention) stays on the base the writer last followed."""
        with self._lock:
            if self._last is not None:
                return self._last[0]
        return self.now()

    def stamp(self, monotonic_t: float) -> float:
        """The shared time of an instant known on the monotonic clock (a frame's capture) [s]."""
        shared = self.now()
        return shared - max(0.0, self._monotonic() - monotonic_t)

    def take_steps(self) -> float:
        """Sum of the steps seen since the last call [s] (0 when none)."""
        with self._lock:
            total = sum(self._steps)
            self._steps.clear()
        return total
