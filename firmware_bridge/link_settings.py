"""Settings, states and the port Protocol of the serial base link (:mod:`firmware_bridge.link`)."""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import Any, Protocol


class SerialPort(Protocol):
    """What the link needs of a pyserial port (``serial.Serial`` satisfies it)."""

    def read(self, size: int = 1) -> bytes: ...

    def write(self, data: bytes) -> int | None: ...

    def close(self) -> None: ...

    @property
    def in_waiting(self) -> int: ...


@dataclass(frozen=True, slots=True)
class LinkSettings:
    """Timing and bounds of a serial base link (mirrors the ``[base]`` config section).

    Attributes:
        heartbeat_period_s: HEARTBEAT period; keep it under half the firmware watchdog [s].
        command_timeout_s: Wait for an ACK before retrying a command [s].
        command_retries: Retries of an unacknowledged command (same sequence number).
        handshake_timeout_s: Wait for HELLO_REPLY after HELLO [s].
        reconnect_min_s: First reconnection delay; doubles up to ``reconnect_max_s`` [s].
        reconnect_max_s: Upper bound of the reconnection backoff [s].
        telemetry_queue: Telemetry messages kept for :meth:`recv`; the oldest are dropped.
        read_timeout_s: Port read timeout, the I/O thread's reaction time to a stop [s].
    """

    heartbeat_period_s: float = 0.1
    command_timeout_s: float = 0.2
    command_retries: int = 3
    handshake_timeout_s: float = 0.5
    reconnect_min_s: float = 0.05
    reconnect_max_s: float = 5.0
    telemetry_queue: int = 256
    read_timeout_s: float = 0.02

    @classmethod
    def from_config(cls, section: Any) -> LinkSettings:
        """From the ``[base]`` section (any object with these attribute names)."""
        names = [name for name in cls.__dataclass_fields__ if hasattr(section, name)]
        return cls(**{name: getattr(section, name) for name in names})


class LinkState(enum.StrEnum):
    CONNECTING = "connecting"
    CONNECTED = "connected"
    DISCONNECTED = "disconnected"
    VERSION_MISMATCH = "version_mismatch"
    CLOSED = "closed"
