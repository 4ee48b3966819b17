"""The simulated radio: who hears what, decided at each world round from true positions.

Messages a robot sends during a round are queued; at the round's end each is delivered to every
other robot within ``range_m`` (true distance), unless lost (seeded, so runs repeat) or over the
sender's airtime budget (``bandwidth_bps`` x round length: the rest waits for later rounds, in a
bounded queue, oldest dropped first). Communication off is the same code with nothing delivered.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

QUEUE_MESSAGES = 4096  # per sender


@dataclass
class RadioStats:
    sent_bytes: dict[int, int] = field(default_factory=dict)
    delivered_bytes: dict[int, int] = field(default_factory=dict)
    lost: int = 0
    dropped_queue: int = 0
    out_of_range: int = 0


class Radio:
    def __init__(self, enabled: bool, range_m: float, loss: float, bandwidth_bps: int,
                 rng: np.random.Generator) -> None:
        self._enabled = enabled
        self._range = range_m
        self._loss = loss
        self._bandwidth = bandwidth_bps
        self._rng = rng
        self._queues: dict[int, deque[tuple[str, bytes]]] = {}
        self.stats = RadioStats()
        self.cut: set[frozenset[int]] = set()  # robot pairs out of contact (a partition fault)

    def send(self, sender: int, channel: str, payload: bytes) -> None:
        queue = self._queues.setdefault(sender, deque(maxlen=QUEUE_MESSAGES))
        if len(queue) == queue.maxlen:
            self.stats.dropped_queue += 1
        queue.append((channel, payload))
        self.stats.sent_bytes[sender] = self.stats.sent_bytes.get(sender, 0) + len(payload)

    def deliver(self, positions: Mapping[int, tuple[float, float]], round_s: float
                ) -> list[tuple[int, str, bytes]]:
        """Messages to hand out now, as ``(receiver, channel, payload)``, in a fixed order."""
        out: list[tuple[int, str, bytes]] = []
        budget_bytes = self._bandwidth * round_s / 8
        for sender in sorted(self._queues):
            queue = self._queues[sender]
            used = 0.0
            while queue and (used == 0 or used + len(queue[0][1]) <= budget_bytes):
                channel, payload = queue.popleft()
                used += len(payload)
                if not self._enabled or sender not in positions:
                    continue
                sx, sy = positions[sender]
                for receiver in sorted(positions):
                    if receiver == sender or frozenset((sender, receiver)) in self.cut:
                        continue
                    rx, ry = positions[receiver]
                    if math.hypot(rx - sx, ry - sy) > self._range:
                        self.stats.out_of_range += 1
                        continue
                    if self._loss and self._rng.random() < self._loss:
                        self.stats.lost += 1
                        continue
                    out.append((receiver, channel, payload))
                    self.stats.delivered_bytes[receiver] = (
                        self.stats.delivered_bytes.get(receiver, 0) + len(payload))
        return out
