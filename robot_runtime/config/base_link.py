"""``[base]``: the link to the mobile base, chosen by URL (``firmware_bridge.urls``)."""

from __future__ import annotations

from pydantic import Field, field_validator

from robot_runtime.config.base import Section


class BaseLinkConfig(Section):
    url: str = Field(
        "serial:///dev/ttyUSB0?baud=115200",
        min_length=1,
        description="Base link: serial:///dev/ttyX?baud=N, ros2://, pty:///dev/pts/N",
    )
    heartbeat_period_s: float = Field(
        0.1, gt=0, le=1.0, description="Host heartbeat period; firmware watchdog is 500 ms [s]"
    )
    command_timeout_s: float = Field(
        0.2, gt=0, le=5.0, description="Wait for an acknowledgement before a retry [s]"
    )
    command_retries: int = Field(3, ge=0, le=10, description="Retries of an unacknowledged command")
    handshake_timeout_s: float = Field(
        0.5, gt=0, le=10.0, description="Wait for the firmware's HELLO_REPLY [s]"
    )
    reconnect_min_s: float = Field(
        0.05, gt=0, le=10.0, description="First reconnection delay, doubled each failure [s]"
    )
    reconnect_max_s: float = Field(
        5.0, gt=0, le=300, description="Upper bound of the reconnection backoff [s]"
    )
    telemetry_queue: int = Field(
        256, ge=1, le=65_536, description="Telemetry messages buffered; oldest dropped [messages]"
    )

    @field_validator("url")
    @classmethod
    def _known_scheme(cls, url: str) -> str:
        scheme = url.split("://", 1)[0] if "://" in url else ""
        if scheme not in ("serial", "pty", "ros2"):
            raise ValueError(f"scheme must be serial://, pty:// or ros2://, got {url!r}")
        return url
