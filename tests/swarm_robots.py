"""Scripted robots for the swarm tests and bench: real stores, real engines, a queue radio.

Each :class:`Robot` is what the daemon wires together for the exchange (a real
``storage.store.Store`` in a temp dir, a real hybrid ``ClusterEngine`` on bag-of-words
embeddings, the daemon's ``SwarmSink``, an ``Exchange``), minus camera and perception:
:meth:`Robot.observe` plays the identity stage for one scripted observation.

:class:`QueueRadio` is an in-process :class:`~robot_runtime.ports.PeerTransport` network: a
broadcast of bytes to every other attached robot, with links that can be cut, a hook to drop or
reorder messages, and bounded inboxes.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Iterable, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from robot_runtime.clustering.engine import ClusterEngine
from robot_runtime.config.clustering import ClusteringConfig
from robot_runtime.config.exchange import ExchangeConfig
from robot_runtime.daemon.status import DaemonStatus
from robot_runtime.daemon.swarm_link import SwarmSink
from robot_runtime.ports import PeerTransport
from robot_runtime.summaries import ConsensusSummarizer
from robot_runtime.swarm.auth import Envelope
from robot_runtime.swarm.sync import Exchange
from storage.limits import StoreLimits
from storage.store import Store
from tdsp_core.attributes import PersonAttributes
from tests.clustering_fakes import bag_embed, observation

KEY = b"k" * 32
INBOX = 4096  # messages waiting per robot on the queue radio


class QueueRadio:
    """Broadcast bus between robots in one process; ``filter`` may drop or rewrite deliveries."""

    def __init__(self) -> None:
        self.inboxes: dict[str, deque[tuple[str, bytes]]] = {}
        self.cut: set[frozenset[str]] = set()
        self.filter: Callable[[str, str, str, bytes], bool] | None = None
        self.delivered = 0
        self.sent_bytes: dict[str, int] = {}  # channel -> payload bytes sent (once per send)

    def attach(self, robot: str) -> PeerTransport:
        self.inboxes[robot] = deque(maxlen=INBOX)
        return _RadioPort(self, robot)

    def deliver(self, sender: str, channel: str, payload: bytes) -> None:
        for robot, inbox in self.inboxes.items():
            if robot == sender or frozenset((robot, sender)) in self.cut:
                continue
            if self.filter is not None and not self.filter(sender, robot, channel, payload):
                continue
            inbox.append((channel, payload))
            self.delivered += 1

    def inject(self, robot: str, channel: str, payload: bytes) -> None:
        """Put raw bytes straight into ``robot``'s inbox (a hostile or broken sender)."""
        self.inboxes[robot].append((channel, payload))


class _RadioPort:
    def __init__(self, radio: QueueRadio, robot: str) -> None:
        self._radio = radio
        self._robot = robot

    def send(self, channel: str, payload: bytes) -> None:
        sent = self._radio.sent_bytes
        sent[channel] = sent.get(channel, 0) + len(payload)
        self._radio.deliver(self._robot, channel, payload)

    def poll(self, timeout_s: float) -> list[tuple[str, bytes]]:
        inbox = self._radio.inboxes[self._robot]
        out = list(inbox)
        inbox.clear()
        return out

    def close(self) -> None:
        self._radio.inboxes.pop(self._robot, None)


def exchange_config(**overrides: object) -> ExchangeConfig:
    """Test defaults: no cooldown, announce every tick."""
    values: dict[str, object] = {"cooldown_s": 0.0, "announce_period_s": 0.1, "range_m": 3.0}
    values.update(overrides)
    return ExchangeConfig(**values)  # type: ignore[arg-type]


class Robot:
    """One robot's store, engine, sink and exchange."""

    def __init__(
        self,
        robot_id: str,
        data_dir: Path,
        transport: PeerTransport,
        config: ExchangeConfig | None = None,
        key: bytes = KEY,
        pose: tuple[float, float, float] = (0.0, 0.0, 0.0),
        embed: Callable[[Sequence[str]], np.ndarray] = bag_embed,
        clustering: ClusteringConfig | None = None,
    ) -> None:
        self.robot_id = robot_id
        self.now = 0.0
        self.pose = pose
        self.embed = embed
        self.store = Store.open(data_dir / f"{robot_id}.db", StoreLimits(), robot_id)
        self.engine = ClusterEngine(
            clustering or ClusteringConfig(),
            robot_id,
            embed,  # type: ignore[arg-type]
            ConsensusSummarizer(),
            summary_debounce_s=0.0,
            next_seq=self.store.next_seq,
        )
        self.status = DaemonStatus()
        self.sink = SwarmSink(self.store, self.engine, lambda: self.now, self.status)
        self.config = config or exchange_config()
        envelope = Envelope(key, robot_id, 0, self.config.max_message_bytes)
        self.exchange = Exchange(
            self.config,
            envelope,
            transport,
            self.store,
            self.sink,
            lambda: self.pose,
            query_handler=self.answer,
        )

    def observe(
        self,
        attributes: PersonAttributes,
        track_id: int,
        text: str | None = None,
        thumbnail: bytes | None = None,
    ) -> str:
        """One scripted observation through the engine into the store; its cluster id."""
        self.now += 1.0
        obs = observation(
            self.store.next_seq(),
            attributes,
            track_id=track_id,
            origin=self.robot_id,
            t=self.now,
            text=text,
        )
        if self.embed is not bag_embed:
            obs = replace(obs, embedding=self.embed([obs.text])[0])
        if thumbnail is not None:
            obs = replace(obs, thumbnail=thumbnail)
        assignment = self.engine.assign(obs)
        self.store.commit(
            observations=[(obs, assignment.cluster_id)],
            clusters=assignment.changed,
            merges=assignment.merges,
        )
        return assignment.cluster_id

    def answer(self, text: str, k: int) -> list[dict[str, Any]]:
        """A base station's query: the ``k`` clusters whose summary is closest to ``text``."""
        query = self.embed([text])[0]
        records = self.store.clusters()
        ranked = sorted(records, key=lambda r: -float(r.embedding @ query))[:k]
        return [
            {
                "cluster_id": r.cluster_id,
                "summary": r.summary,
                "score": float(r.embedding @ query),
                "members": r.member_count,
                "thumbnail": self.store.thumbnail(r.cluster_id),
            }
            for r in ranked
        ]

    def tick(self, dt: float = 0.1) -> None:
        self.now += dt
        self.exchange.tick(self.now)

    def identities(self) -> dict[str, str]:
        """Every kept observation id -> the live cluster it belongs to."""
        out: dict[str, str] = {}
        for record in self.store.clusters():
            for obs in self.store.members(record.cluster_id):
                out[obs.obs_id] = record.cluster_id
        return out

    def close(self) -> None:
        self.store.close()


def partition(identities: dict[str, str]) -> set[frozenset[str]]:
    """Observation ids grouped by cluster (ignores the cluster names)."""
    groups: dict[str, set[str]] = {}
    for obs_id, cluster_id in identities.items():
        groups.setdefault(cluster_id, set()).add(obs_id)
    return {frozenset(g) for g in groups.values()}


def run(robots: Iterable[Robot], ticks: int = 200, until_quiet: bool = True) -> int:
    """Tick every robot in turn until no message was delivered for a few rounds; rounds run."""
    robots = list(robots)
    quiet = 0
    for round_ in range(ticks):
        before = sum(r.exchange.stats.bytes_received for r in robots)
        for robot in robots:
            robot.tick()
        after = sum(r.exchange.stats.bytes_received for r in robots)
        vectors = [r.store.version_vector() for r in robots]
        agreed = all(v == vectors[0] for v in vectors)
        quiet = quiet + 1 if agreed and (after - before) < 2_000 else 0
        if until_quiet and quiet >= 5:
            return round_ + 1
    return ticks


def scripted(
    robot: Robot,
    people: dict[str, PersonAttributes],
    names: Iterable[str],
    views: int = 3,
    track_base: int = 0,
) -> None:
    """``views`` observations of each named person, one track per person."""
    for i, name in enumerate(names, 1):
        for _ in range(views):
            robot.observe(people[name], track_id=track_base + i)


__all__ = ["KEY", "QueueRadio", "Robot", "exchange_config", "partition", "run", "scripted"]
