"""The exploration control loop: proximity from the base link in, walk decisions out.

A thread of its own (never the camera loop's): every ``period_s`` it drains the link's
telemetry, keeps the newest PROXIMITY and its arrival time, asks the pure
:class:`~robot_runtime.exploration.BallisticWalk` for a command and sends it when it changed (or
every ``resend_s``, so a base that reconnected gets the current command again). A send that fails
(link down) is counted and retried on the next tick; nothing is queued.
"""

from __future__ import annotations

import logging
import threading
import time
from collections import Counter
from collections.abc import Callable
from typing import Any

from firmware_bridge.messages import BaseLink, Proximity, SetVelocity, Stop
from robot_runtime.exploration import BallisticWalk, VelocityCommand

logger = logging.getLogger(__name__)


class ExplorationLoop:
    """Drives a :class:`BaseLink` with a ballistic random walk.

    Args:
        link: The base (serial, pty or ROS 2).
        walk: The decision logic.
        period_s: Control period [s] (``exploration.control_period_s``).
        clock: Monotonic time [s].
        resend_s: Re-send an unchanged command after this long [s].
    """

    def __init__(
        self,
        link: BaseLink,
        walk: BallisticWalk,
        period_s: float = 0.05,
        clock: Callable[[], float] = time.monotonic,
        resend_s: float = 1.0,
    ) -> None:
        self._link = link
        self._walk = walk
        self._period_s = period_s
        self._clock = clock
        self._resend_s = resend_s
        self._ranges: list[tuple[float, float]] | None = None
        self._ranges_t: float | None = None
        self._sent: VelocityCommand | None = None
        self._sent_t = 0.0
        self.counters: Counter[str] = Counter()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="exploration", daemon=True)

    def start(self) -> ExplorationLoop:
        self._thread.start()
        return self

    def stop(self) -> None:
        """Stop the loop and the base."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=3.0)
        self._link.send(Stop())

    def stats(self) -> dict[str, Any]:
        sent = self._sent
        return {
            "turns": self._walk.turns,
            "command": None if sent is None else (sent.v, sent.w),
            **self.counters,
        }

    def step(self, wait_proximity_s: float = 0.0) -> VelocityCommand:
        """One control tick (the thread calls it; tests may call it directly).

        Args:
            wait_proximity_s: wait up to this long for a new PROXIMITY before deciding [s]
                (lock-step runs decide on exactly one fresh reading per frame); 0: use what
                arrived since the last tick.
        """
        deadline = time.monotonic() + wait_proximity_s
        fresh = False
        while True:
            for message in self._link.recv(
                max(0.0, deadline - time.monotonic()) if not fresh else 0.0
            ):
                if isinstance(message, Proximity):
                    self._ranges = [(r.bearing, r.range_m) for r in message.ranges]
                    self._ranges_t = self._clock()
                    fresh = True
            if fresh or time.monotonic() >= deadline:
                break
        if wait_proximity_s and not fresh:
            self.counters["proximity_timeouts"] += 1
        now = self._clock()
        command = self._walk.step(now, self._ranges, self._ranges_t)
        if command != self._sent or now - self._sent_t >= self._resend_s:
            if self._link.send(SetVelocity(command.v, command.w)):
                self._sent, self._sent_t = command, now
                self.counters["commands_sent"] += 1
            else:
                self._sent = None  # unknown state at the base: send again next tick
                self.counters["commands_failed"] += 1
        return command

    def _run(self) -> None:
        next_t = self._clock()
        while not self._stop.is_set():
            try:
                self.step()
            except Exception:  # a bug here must not leave the base driving: stop and go on
                logger.exception("exploration step failed; stopping the base")
                self.counters["step_errors"] += 1
                self._link.send(Stop())
            next_t = max(next_t + self._period_s, self._clock())
            self._stop.wait(max(0.0, next_t - self._clock()))
