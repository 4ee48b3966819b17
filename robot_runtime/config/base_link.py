"""``[base]``: the link to the mobile base, chosen by URL."""

from __future__ import annotations

from pydantic import Field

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
    reconnect_max_s: float = Field(
        5.0, gt=0, le=300, description="Upper bound of the reconnection backoff [s]"
    )
