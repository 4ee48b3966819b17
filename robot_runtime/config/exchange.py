"""``[exchange]``: decentralized cluster exchange between robots."""

from __future__ import annotations

from pydantic import Field

from robot_runtime.config.base import Section


class ExchangeConfig(Section):
    enabled: bool = Field(True, description="Take part in the swarm exchange")
    transport: str = Field(
        "ros2:///swarm",
        min_length=1,
        description="Peer transport: ros2:///NAMESPACE or relay://PATH",
    )
    range_m: float = Field(3.0, gt=0, le=1000, description="Sync with robots closer than this [m]")
    announce_period_s: float = Field(1.0, gt=0, le=60, description="Announce period [s]")
    cooldown_s: float = Field(
        30.0, ge=0, le=3600, description="Min time between syncs of a pair [s]"
    )
    share_images: bool = Field(False, description="Send thumbnails to peers (privacy: off)")
    swarm_key_file: str = Field(
        "swarm.key", min_length=1, description="File with the shared HMAC key, relative to data_dir"
    )
    max_message_bytes: int = Field(
        60_000, ge=1024, le=16 * 1024 * 1024, description="Largest message sent or accepted [bytes]"
    )
    chunks_per_tick: int = Field(
        8, ge=1, le=1000, description="Sync chunks served per exchange tick, to all peers [chunks]"
    )
    peer_chunks_per_tick: int = Field(
        4, ge=1, le=1000,
        description="Sync chunks served per tick to one peer (a flooder gets no more) [chunks]",
    )
    queries_per_tick: int = Field(
        4, ge=1, le=1000, description="Swarm queries answered per tick, from all peers [queries]"
    )
    peer_queries_per_s: float = Field(
        2.0, gt=0, le=1000, description="Swarm queries answered per peer, sustained [queries/s]"
    )
    peer_query_burst: int = Field(
        5, ge=1, le=1000, description="Swarm queries one peer may send at once [queries]"
    )
