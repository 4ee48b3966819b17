"""The HIL's base firmware: the reference firmware on the master side of a real pty pair.

The daemon opens the slave (``pty:///dev/pts/N``) with its real serial code. The world's event
loop feeds the firmware what the host wrote, ticks its watchdog on the wall clock (a real
microcontroller's timer), reads the commanded ``(v, w)`` at each round, and publishes one
ODOMETRY and one PROXIMITY per round from the simulated robot. Output leaves at the emulated line
rate (``baud / 10`` bytes per second for 8N1), through a bounded buffer.
"""

from __future__ import annotations

import os
import time
import tty
from collections import deque
from collections.abc import Sequence

from firmware_bridge.firmware import FirmwareCore, FirmwareSettings
from firmware_bridge.messages import Odometry, Proximity, ProximityRange

OUTPUT_LIMIT = 256 * 1024  # bytes waiting for the emulated line, beyond which output is dropped
NEVER = 1e12  # a period that never elapses: telemetry is published per round instead


class PtyFirmware:
    """One robot's simulated base controller on a pseudo-terminal."""

    def __init__(self, baud: int = 115_200, watchdog_s: float = 0.5) -> None:
        self.master, self._slave = os.openpty()
        tty.setraw(self._slave)
        tty.setraw(self.master)
        os.set_blocking(self.master, False)
        self.slave_path = os.ttyname(self._slave)
        settings = FirmwareSettings(
            watchdog_s=watchdog_s, odometry_period_s=NEVER, proximity_period_s=NEVER
        )
        self.core = FirmwareCore(settings)
        self._bytes_per_s = baud / 10
        self._pending = bytearray()
        self._credit_t = time.monotonic()
        self.dropped_output = 0
        # A fault of the HIL (``unplug``): no byte crosses the line either way, as with a cut
        # cable; the firmware keeps running and its watchdog stops the motors.
        self.unplugged = False
        self.watchdog_trip_times: deque[float] = deque(maxlen=64)  # [monotonic s]

    def fileno(self) -> int:
        return self.master

    def on_readable(self) -> None:
        try:
            data = os.read(self.master, 4096)
        except (BlockingIOError, InterruptedError):
            return
        except OSError:
            return  # EIO: no process has the slave open right now
        if self.unplugged:
            return
        self._queue(self.core.receive(data, time.monotonic()))

    def tick(self) -> None:
        """Watchdog and acknowledgements on the wall clock, then drain at the line rate."""
        trips = self.core.watchdog_trips
        self._queue(self.core.tick(time.monotonic()))
        if self.core.watchdog_trips != trips:
            self.watchdog_trip_times.append(time.monotonic())
        self._drain()

    def unplug(self) -> None:
        """Cut the line: pending output is lost, nothing is read or written until replug."""
        self.unplugged = True
        self._pending.clear()
        self.core.unplugged(time.monotonic())

    def replug(self) -> None:
        self.unplugged = False
        self._credit_t = time.monotonic()

    def publish_round(
        self, odometry: Sequence[float], ranges: Sequence[float], bearings: Sequence[float]
    ) -> None:
        """One ODOMETRY and one PROXIMITY for this round (nothing before a handshake)."""
        if self.unplugged:
            return
        x, y, theta, v, w = odometry
        self._queue(self.core.publish(Odometry(x, y, theta, v, w)))
        beams = tuple(
            ProximityRange(float(b), float(r)) for b, r in zip(bearings, ranges, strict=True)
        )
        self._queue(self.core.publish(Proximity(beams)))
        self._drain()

    @property
    def command(self) -> tuple[float, float]:
        return self.core.v, self.core.w

    @property
    def connected(self) -> bool:
        return self.core.connected

    @property
    def handshakes(self) -> int:
        """Handshakes the host made (the link makes a new one after a watchdog stop)."""
        return self.core.counters["Hello"]

    def _queue(self, data: bytes) -> None:
        if not data or self.unplugged:
            return
        if len(self._pending) + len(data) > OUTPUT_LIMIT:
            self.dropped_output += len(data)
            return
        self._pending += data

    def _drain(self) -> None:
        now = time.monotonic()
        allowed = int((now - self._credit_t) * self._bytes_per_s)
        if not self._pending:
            self._credit_t = now
            return
        if allowed <= 0:
            return
        chunk = bytes(self._pending[:allowed])
        try:
            written = os.write(self.master, chunk)
        except (BlockingIOError, InterruptedError):
            return
        except OSError:
            self._pending.clear()
            return
        del self._pending[:written]
        self._credit_t = now if not self._pending else self._credit_t + written / self._bytes_per_s

    @property
    def output_pending(self) -> int:
        return len(self._pending)

    def close(self) -> None:
        for fd in (self.master, self._slave):
            try:
                os.close(fd)
            except OSError:
                pass
