"""Per-peer budgets: what one sender can make this robot do, whatever it sends.

Every robot that holds the swarm key passes the envelope's check, so a faulty or hostile one can
ask for syncs and queries as fast as its radio allows. The exchange therefore serves each peer
from its own budget: at most ``peer_chunks_per_tick`` sync chunks per tick (sessions are served
round-robin within the tick's total), and queries from a token bucket per sender
(``peer_queries_per_s``, bursts of ``peer_query_burst``) within ``queries_per_tick`` in all.
With one flooding peer an honest requester keeps its full chunk rate as long as the total is at
least twice the per-peer share (the defaults: 8 and 4).

Budgets are per sender id. Any key holder can claim any id, so many ids at once (a Sybil flood)
share the totals with the honest peers; only per-robot keys would tell them apart.

Pure: standard library only; times are the exchange's ``now`` [s].
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass


@dataclass(slots=True)
class TokenBucket:
    """``rate`` tokens per second up to ``burst``; starts full."""

    rate: float  # [tokens/s]
    burst: float  # [tokens]
    tokens: float
    updated: float  # [s]

    def take(self, now: float) -> bool:
        """Spend one token if there is one (refilled for the time since the last call)."""
        elapsed = max(0.0, now - self.updated)  # a clock that steps back refills nothing
        self.tokens = min(self.burst, self.tokens + elapsed * self.rate)
        self.updated = max(self.updated, now)
        if self.tokens < 1.0:
            return False
        self.tokens -= 1.0
        return True


class PeerBuckets:
    """One :class:`TokenBucket` per sender; the ``max_peers`` most recently used are kept.

    A forgotten sender comes back with a full bucket: ``max_peers`` bounds memory, and a flood
    of new ids is bounded by the exchange's per-tick totals instead.
    """

    def __init__(self, rate: float, burst: float, max_peers: int) -> None:
        self._rate = rate
        self._burst = burst
        self._max_peers = max_peers
        self._buckets: OrderedDict[str, TokenBucket] = OrderedDict()  # bound: max_peers

    def take(self, sender: str, now: float) -> bool:
        bucket = self._buckets.pop(sender, None)
        if bucket is None:
            bucket = TokenBucket(self._rate, self._burst, self._burst, now)
        self._buckets[sender] = bucket
        while len(self._buckets) > self._max_peers:
            self._buckets.popitem(last=False)
        return bucket.take(now)

    def __len__(self) -> int:
        return len(self._buckets)
