"""Query ranking: text -> attributes + embedding -> clusters ranked with an explanation.

``score = cos(query, cluster summary) + attribute_weight * agreement(query slots, cluster votes)``
with the same slot rules as clustering (:mod:`robot_runtime.clustering.similarity`): a slot the
query does not mention is neutral, a conflicting colour weighs strongly against. The cluster
vectors are cached in a snapshot matrix refreshed from the store at most every ``refresh_s`` (only
clusters whose revision changed are re-encoded), so one query is one matrix product.

Pure core over a read-only :class:`ClusterSource` (``storage.StoreReader`` satisfies it).
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from robot_runtime.clustering.similarity import AttributeSpace, SlotVerdict, normalize
from tdsp_core.attributes import PersonAttributes
from tdsp_core.errors import InputError
from tdsp_core.types import ClusterRecord
from tdsp_core.votes import votes_of

logger = logging.getLogger(__name__)

MAX_K = 100
#: Longest query text accepted [characters].
MAX_QUERY_CHARS = 1000


class ClusterSource(Protocol):
    def clusters(self) -> list[ClusterRecord]: ...

    def thumbnail(self, cluster_id: str) -> bytes | None: ...

    def stats(self) -> dict[str, int]: ...


#: ``stats()`` keys whose change means the clusters changed (cheap to read: one aggregate).
FINGERPRINT_KEYS = ("clusters", "members", "merges", "observations")


@dataclass(frozen=True, slots=True)
class QueryHit:
    """One ranked cluster."""

    cluster_id: str
    score: float
    cosine: float
    agreement: float
    summary: str
    members: int
    robots: tuple[str, ...]
    first_seen: float
    last_seen: float
    matched: tuple[SlotVerdict, ...]
    conflicted: tuple[SlotVerdict, ...]
    merges: tuple[str, ...] = ()  # the cluster's merge explanations, oldest first

    def explanation(self) -> dict[str, list[str]]:
        """``{"matched": ["upper_color=green"], "conflicted": ["lower_color: asked black, seen
        white"]}``."""
        return {
            "matched": [f"{v.slot}={v.value}" for v in self.matched],
            "conflicted": [
                f"{v.slot}: asked {v.value}, seen {v.cluster_value}" for v in self.conflicted
            ],
        }

    def to_json(self) -> dict[str, object]:
        return {
            "cluster_id": self.cluster_id,
            "score": round(self.score, 4),
            "cosine": round(self.cosine, 4),
            "agreement": round(self.agreement, 4),
            "summary": self.summary,
            "members": self.members,
            "robots": list(self.robots),
            "first_seen": self.first_seen,
            "last_seen": self.last_seen,
            "explanation": self.explanation(),
            "merges": list(self.merges),
        }


def check_query_text(text: object, max_chars: int) -> str:
    """The stripped query, or :class:`InputError` saying what was expected."""
    if not isinstance(text, str):
        raise InputError(f"query: expected a string, got {type(text).__name__}")
    if len(text) > max_chars:
        raise InputError(f"query too long: {len(text)} characters, at most {max_chars}")
    stripped = " ".join(text.split())
    if not any(ch.isalnum() for ch in stripped):
        raise InputError("query has no words (only punctuation or blanks)")
    return stripped


class _Snapshot:
    """Cluster vectors as matrices: ``embeddings (n, D)``, ``attributes (n, dim)``."""

    def __init__(self, records: list[ClusterRecord], embeddings: np.ndarray, attrs: np.ndarray):
        self.records = records
        self.embeddings = embeddings
        self.attributes = attrs


class QueryEngine:
    """Ranks a store's clusters against free-text queries.

    Args:
        source: read-only cluster access (``clusters()``, ``thumbnail(id)``).
        embed: sentence embedder ``list[str] -> (n, D)`` L2-normalized.
        parse: text -> attributes (``robot_runtime.perception.textparse.parse_attributes``).
        attribute_weight: weight of slot agreement against cosine.
        conflict_penalty: a conflicting colour's slot similarity is ``-conflict_penalty``.
        refresh_s: the store is checked for changes at most this often [s]; the snapshot is
            reloaded when its ``stats()`` fingerprint changed, or after ``max_stale_s``.
        max_stale_s: reload at least this often even without a visible change (a summary
            rewrite changes no count) [s].
        max_query_chars: longer queries are refused.
        clock: monotonic seconds (injected for tests).
    """

    def __init__(
        self,
        source: ClusterSource,
        embed: Callable[[list[str]], np.ndarray],
        parse: Callable[[str], PersonAttributes],
        attribute_weight: float = 2.0,
        conflict_penalty: float = 4.0,
        refresh_s: float = 1.0,
        max_stale_s: float = 30.0,
        max_query_chars: int = MAX_QUERY_CHARS,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.source = source
        self._embed = embed
        self._parse = parse
        self.attribute_weight = attribute_weight
        self.space = AttributeSpace(conflict_penalty=conflict_penalty)
        self.refresh_s = refresh_s
        self.max_stale_s = max_stale_s
        self._fingerprint: tuple[int, ...] | None = None
        self._checked_at = -float("inf")
        self.max_query_chars = max_query_chars
        self._clock = clock
        self._lock = threading.Lock()
        self._snapshot: _Snapshot | None = None
        self._loaded_at = -float("inf")
        self._encoded: dict[str, tuple[int, np.ndarray]] = {}  # id -> (revision, attr vector)

    def snapshot(self, force: bool = False) -> _Snapshot:
        """The cached cluster matrices, reloaded when the store changed (see ``refresh_s``)."""
        with self._lock:
            now = self._clock()
            stale = self._snapshot is None or now - self._loaded_at >= self.max_stale_s
            if not (force or stale) and now - self._checked_at >= self.refresh_s:
                self._checked_at = now
                stale = self._read_fingerprint() != self._fingerprint
            if force or stale:
                self._fingerprint = self._read_fingerprint()
                self._snapshot = self._load()
                self._loaded_at = self._checked_at = now
            assert self._snapshot is not None
            return self._snapshot

    def _read_fingerprint(self) -> tuple[int, ...]:
        stats = self.source.stats()
        return tuple(int(stats.get(key, 0)) for key in FINGERPRINT_KEYS)

    def _load(self) -> _Snapshot:
        records = self.source.clusters()
        encoded: dict[str, tuple[int, np.ndarray]] = {}
        attrs = np.zeros((len(records), self.space.dim), dtype=np.float32)
        for i, record in enumerate(records):
            cached = self._encoded.get(record.cluster_id)
            if cached is None or cached[0] != record.revision:
                cached = (record.revision, self.space.encode(record.attribute_votes))
            encoded[record.cluster_id] = cached
            attrs[i] = cached[1]
        self._encoded = encoded  # bounded by the store's cluster count
        if records:
            embeddings = np.stack([np.asarray(r.embedding, np.float32) for r in records])
        else:
            embeddings = np.zeros((0, 1), dtype=np.float32)
        return _Snapshot(records, embeddings, attrs)

    def query(self, text: str, k: int = 5) -> list[QueryHit]:
        """The ``k`` best clusters for ``text``, best first.

        Raises:
            InputError: empty, punctuation-only or too long text; ``k`` out of 1..100.
        """
        text = check_query_text(text, self.max_query_chars)
        if not isinstance(k, int) or isinstance(k, bool) or not 1 <= k <= MAX_K:
            raise InputError(f"k: expected an integer in 1..{MAX_K}, got {k!r}")
        snapshot = self.snapshot()
        if not snapshot.records:
            return []
        attributes = self._parse(text)
        query_votes = votes_of(attributes)
        vector = normalize(np.asarray(self._embed([text]), np.float32).reshape(-1))
        if vector.shape[0] != snapshot.embeddings.shape[1]:
            raise InputError(
                f"query embedding has {vector.shape[0]} dimensions, the store's clusters "
                f"{snapshot.embeddings.shape[1]}"
            )
        cosine = snapshot.embeddings @ vector
        agreement = self.space.agreement(self.space.encode(query_votes), snapshot.attributes)[0]
        scores = cosine + self.attribute_weight * agreement
        top = _top_k(scores, k)
        return [
            self._hit(
                snapshot.records[i],
                query_votes,
                float(scores[i]),
                float(cosine[i]),
                float(agreement[i]),
            )
            for i in top
        ]

    def _hit(
        self,
        record: ClusterRecord,
        query_votes: dict[str, dict[str, float]],
        score: float,
        cosine: float,
        agreement: float,
    ) -> QueryHit:
        matched, conflicted = self.space.explain(query_votes, record.attribute_votes)
        return QueryHit(
            cluster_id=record.cluster_id,
            score=score,
            cosine=cosine,
            agreement=agreement,
            summary=record.summary,
            members=record.member_count,
            robots=tuple(sorted(record.robots)),
            first_seen=record.first_seen,
            last_seen=record.last_seen,
            matched=tuple(matched),
            conflicted=tuple(conflicted),
            merges=record.merge_notes,
        )


def _top_k(scores: np.ndarray, k: int) -> Sequence[int]:
    """Indices of the ``k`` largest scores, best first (ties: lower index first)."""
    k = min(k, scores.shape[0])
    if k < scores.shape[0]:
        candidates = np.argpartition(-scores, k - 1)[:k]
    else:
        candidates = np.arange(scores.shape[0])
    return sorted(candidates.tolist(), key=lambda i: (-scores[i], i))
