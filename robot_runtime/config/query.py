"""``[query]``: the local query socket."""

from __future__ import annotations

from pydantic import Field

from robot_runtime.config.base import Section


class QueryConfig(Section):
    socket: str = Field(
        "/run/tdsp/query.sock", min_length=1, description="Unix socket path (mode 0660) [path]"
    )
    max_request_bytes: int = Field(
        65_536, ge=256, le=16 * 1024 * 1024, description="Largest request accepted [bytes]"
    )
    client_timeout_s: float = Field(5.0, gt=0, le=300, description="Idle client dropped after [s]")
    max_clients: int = Field(8, ge=1, le=256, description="Concurrent clients")
    attribute_weight: float = Field(
        2.0, ge=0, le=20, description="Weight of attribute agreement against cosine in ranking"
    )
    conflict_penalty: float = Field(
        2.0, ge=0, le=20,
        description="Ranking: a colour the query names that the cluster's votes contradict "
        "scores -this for its slot (the describer confuses colours: at 4, one wrong colour "
        "buried the asked-for person; chosen on HIL tuning runs, docs/results.md)",
    )
    refresh_s: float = Field(
        1.0,
        ge=0,
        le=600,
        description="Cluster snapshot reloaded from the store at most this often [s]",
    )
