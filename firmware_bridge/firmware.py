"""A reference firmware for the base controller: the other end of the serial protocol.

:class:`FirmwareCore` is the protocol logic a microcontroller would run, written to be read as
an example (``docs/serial-protocol.md``): it answers the handshake, acknowledges commands, drives
two simulated motors (unicycle ``v``, ``w``), integrates odometry, publishes ODOMETRY /
PROXIMITY / BATTERY periodically, and stops the motors with a FAULT(WATCHDOG) when the host has
been silent for longer than the watchdog time. It is pure (time is passed in).
:class:`FirmwareRunner` runs a core over a file descriptor (a pty master in tests and the HIL).
"""

from __future__ import annotations

import logging
import math
import os
import select
import threading
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass

from firmware_bridge.codec import (
    PROTOCOL_VERSION,
    FrameError,
    FrameSplitter,
    decode_stream,
    encode_frame,
)
from firmware_bridge.messages import (
    Ack,
    AckStatus,
    Battery,
    Capability,
    Fault,
    FaultCode,
    Heartbeat,
    Hello,
    HelloReply,
    Message,
    Odometry,
    Proximity,
    SetVelocity,
    Stop,
)

logger = logging.getLogger(__name__)

ALL_CAPABILITIES = int(
    Capability.VELOCITY
    | Capability.ODOMETRY
    | Capability.PROXIMITY
    | Capability.BATTERY
    | Capability.WATCHDOG
)


@dataclass(frozen=True, slots=True)
class FirmwareSettings:
    """Behaviour of the reference firmware.

    Attributes:
        version: Protocol version it speaks (tests set another to provoke a mismatch).
        capabilities: :class:`Capability` bits it announces.
        watchdog_s: Motors stop when no valid host frame arrived for longer than this [s].
        odometry_period_s: ODOMETRY publication period [s].
        proximity_period_s: PROXIMITY publication period [s].
        battery_period_s: BATTERY publication period [s].
        max_speed_mps: Commands are clamped to +-this forward speed [m/s].
        max_turn_rps: Commands are clamped to +-this turn rate [rad/s].
    """

    version: int = PROTOCOL_VERSION
    capabilities: int = ALL_CAPABILITIES
    watchdog_s: float = 0.5
    odometry_period_s: float = 0.05
    proximity_period_s: float = 0.1
    battery_period_s: float = 1.0
    max_speed_mps: float = 1.5
    max_turn_rps: float = 4.0


class FirmwareCore:
    """Protocol logic of the base firmware; feed it bytes and ticks, it returns bytes to send.

    Args:
        settings: Behaviour, see :class:`FirmwareSettings`.
        proximity: Called at each PROXIMITY period for the current ranges (the HIL world plugs
            its ray casts in here); ``None`` publishes no PROXIMITY.
        battery: Called at each BATTERY period; ``None`` publishes a steady 12.6 V, 100 %.
    """

    def __init__(
        self,
        settings: FirmwareSettings | None = None,
        proximity: Callable[[], Proximity] | None = None,
        battery: Callable[[], Battery] | None = None,
    ) -> None:
        self.settings = settings or FirmwareSettings()
        self._proximity = proximity
        self._battery = battery or (lambda: Battery(voltage=12.6, charge=1.0))
        self._splitter = FrameSplitter()
        self._seq = 0
        self.connected = False  # a host completed the handshake
        self.v = 0.0  # commanded forward speed [m/s]
        self.w = 0.0  # commanded turn rate [rad/s]
        self.pose = (0.0, 0.0, 0.0)  # integrated odometry x [m], y [m], theta [rad]
        self.last_host_frame_t: float | None = None
        self.last_motor_stop_t: float | None = None
        self.watchdog_trips = 0
        self.counters: Counter[str] = Counter()  # bad frames by reason, messages by type
        self._last_tick: float | None = None
        self._due = {"odometry": 0.0, "proximity": 0.0, "battery": 0.0}

    @property
    def motors_running(self) -> bool:
        return self.v != 0.0 or self.w != 0.0

    def receive(self, data: bytes, now: float) -> bytes:
        """Process bytes from the host; returns the wire bytes to answer with."""
        out = bytearray()
        for item in decode_stream(self._splitter, data):
            if isinstance(item, FrameError):
                self.counters[f"bad_{item.reason}"] += 1
                if item.reason == "unknown_type" and item.seq is not None:
                    out += self._frame(Ack(item.seq, AckStatus.UNKNOWN_TYPE))
                elif item.reason == "body" and item.seq is not None:
                    out += self._frame(Ack(item.seq, AckStatus.BAD_BODY))
                continue
            message, seq = item
            self.counters[type(message).__name__] += 1
            out += self._handle(message, seq, now)
        return bytes(out)

    def tick(self, now: float) -> bytes:
        """Advance time: watchdog, odometry integration and periodic telemetry."""
        out = bytearray()
        if self._last_tick is not None:
            self._integrate(now - self._last_tick)
        self._last_tick = now
        last = self.last_host_frame_t
        silent = last is None or now - last > self.settings.watchdog_s
        if self.motors_running and silent:
            self._stop_motors(now)
            self.watchdog_trips += 1
            out += self._frame(Fault(FaultCode.WATCHDOG, "no heartbeat: motors stopped"))
        if self.connected and silent:
            self.connected = False  # a new host must handshake again
        if not self.connected:
            return bytes(out)
        out += self._periodic(now)
        return bytes(out)

    def publish(self, message: Message) -> bytes:
        """Wire bytes for a message the firmware sends now, outside its periodic schedule.

        The HIL world uses this to send exactly one ODOMETRY and PROXIMITY per world round (from
        the simulated robot's sensors), so lock-step runs repeat; returns b"" before a handshake.
        """
        return self._frame(message) if self.connected else b""

    def unplugged(self, now: float) -> None:
        """The serial line went away (the host is gone): the watchdog will stop the motors."""
        self._splitter.reset()

    # --- internals -----------------------------------------------------------------------------

    def _handle(self, message: Message, seq: int, now: float) -> bytes:
        if isinstance(message, Hello):
            return self._handshake(message, now)
        if not self.connected:
            return self._frame(Ack(seq, AckStatus.REJECTED)) if _is_command(message) else b""
        self.last_host_frame_t = now
        if isinstance(message, Heartbeat):
            return b""
        if isinstance(message, SetVelocity):
            if not (math.isfinite(message.v) and math.isfinite(message.w)):
                return self._frame(Ack(seq, AckStatus.BAD_BODY))
            self.v = _clamp(message.v, self.settings.max_speed_mps)
            self.w = _clamp(message.w, self.settings.max_turn_rps)
            return self._frame(Ack(seq))
        if isinstance(message, Stop):
            self._stop_motors(now)
            return self._frame(Ack(seq))
        # A base-to-host type sent by the host: not something this side implements.
        return self._frame(Ack(seq, AckStatus.UNKNOWN_TYPE))

    def _handshake(self, hello: Hello, now: float) -> bytes:
        settings = self.settings
        reply = HelloReply(settings.version, settings.capabilities, settings.watchdog_s)
        self._stop_motors(now)  # a new session starts at rest, whoever drove before
        if hello.version != self.settings.version:
            self.counters["bad_version"] += 1
            self.connected = False
            return self._frame(reply)
        self.connected = True
        self.last_host_frame_t = now
        self._splitter.reset()
        self._due = dict.fromkeys(self._due, now)
        return self._frame(reply)

    def _periodic(self, now: float) -> bytes:
        out = bytearray()
        settings = self.settings
        if now >= self._due["odometry"]:
            self._due["odometry"] = now + settings.odometry_period_s
            out += self._frame(Odometry(*self.pose, self.v, self.w))
        if self._proximity is not None and now >= self._due["proximity"]:
            self._due["proximity"] = now + settings.proximity_period_s
            out += self._frame(self._proximity())
        if now >= self._due["battery"]:
            self._due["battery"] = now + settings.battery_period_s
            out += self._frame(self._battery())
        return bytes(out)

    def _integrate(self, dt: float) -> None:
        x, y, theta = self.pose
        x += self.v * math.cos(theta) * dt
        y += self.v * math.sin(theta) * dt
        theta = math.remainder(theta + self.w * dt, math.tau)
        self.pose = (x, y, theta)

    def _stop_motors(self, now: float) -> None:
        if self.motors_running:
            self.last_motor_stop_t = now
        self.v = self.w = 0.0

    def _frame(self, message: Message) -> bytes:
        self._seq = (self._seq + 1) & 0xFFFF
        return encode_frame(message, self._seq, version=self.settings.version)


def _is_command(message: Message) -> bool:
    return isinstance(message, SetVelocity | Stop)


def _clamp(value: float, bound: float) -> float:
    return max(-bound, min(bound, value))


class FirmwareRunner:
    """Runs a :class:`FirmwareCore` in a thread, over a file descriptor when one is attached.

    The core keeps ticking while no descriptor is attached (cable unplugged), so its watchdog
    still stops the motors, as a microcontroller would.

    Args:
        core: The firmware logic (kept across unplug/replug).
        clock: Monotonic time source [s].
        fd: Readable and writable descriptor, e.g. a pty master; not owned by the runner.
        tick_s: Period of the watchdog/telemetry tick [s].
        bytes_per_s: Emulated line throughput (e.g. 11520 for 115200 baud 8N1); ``None``: no limit.
    """

    def __init__(
        self,
        core: FirmwareCore,
        clock: Callable[[], float],
        fd: int | None = None,
        tick_s: float = 0.005,
        bytes_per_s: float | None = None,
    ) -> None:
        self.core = core
        self._fd = fd
        self._clock = clock
        self._tick_s = tick_s
        self._bytes_per_s = bytes_per_s
        self._stop = threading.Event()
        self.lock = threading.Lock()  # hold it to read the core from another thread
        # Held while the thread reads or writes the descriptor: attach() takes it, so a caller
        # that closes the old descriptor after attach() knows the thread is done with it.
        self._io_lock = threading.Lock()
        self._thread = threading.Thread(target=self._run, name="firmware", daemon=True)
        self.write_errors = 0

    def start(self) -> FirmwareRunner:
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)

    def attach(self, fd: int | None) -> None:
        """Serve ``fd`` from now on (``None``: unplugged, tick only).

        Returns once the thread no longer uses the previous descriptor (at most one tick), so
        the caller may close it: its number is free for reuse then, and a thread still reading
        it would read (or write) whatever file the process opens next, a socket for instance.
        """
        with self._io_lock, self.lock:
            self._fd = fd
            if fd is None:
                self.core.unplugged(self._clock())

    def inject(self, data: bytes) -> None:
        """Write raw bytes to the host (tests: garbage, truncated or oversized frames)."""
        with self.lock:
            fd = self._fd
        if fd is not None:
            self._write(fd, data)

    def _run(self) -> None:
        while not self._stop.is_set():
            data, idle = b"", True
            with self._io_lock:
                fd = self._fd
                if fd is not None:
                    try:
                        ready, _, _ = select.select([fd], [], [], self._tick_s)
                        data = os.read(fd, 4096) if ready else b""
                        idle = False
                    except (OSError, ValueError):
                        pass  # EIO: no slave end open
            if idle:
                self._stop.wait(self._tick_s)
            now = self._clock()
            with self.lock:
                if fd != self._fd:
                    continue
                out = self.core.receive(data, now) if data else b""
                out += self.core.tick(now)
            if out and fd is not None:
                self._write(fd, out)

    def _write(self, fd: int, data: bytes) -> None:
        with self._io_lock:
            if fd != self._fd:  # unplugged (or replugged) since: the bytes are lost on the wire
                return
            try:
                os.write(fd, data)
            except OSError:
                self.write_errors += 1
                return
        if self._bytes_per_s:
            self._stop.wait(len(data) / self._bytes_per_s)
