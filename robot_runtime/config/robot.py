"""``[robot]``: identity and where the daemon keeps its state."""

from __future__ import annotations

from pydantic import Field

from robot_runtime.config.base import Section


class RobotConfig(Section):
    id: str = Field(
        "robot-1",
        pattern=r"^[a-z0-9][a-z0-9_-]{0,31}$",
        description="Robot id, unique in the swarm (lowercase letters, digits, - and _; <= 32)",
    )
    data_dir: str = Field(
        "/var/lib/tdsp", min_length=1, description="State directory (store, models) [path]"
    )
