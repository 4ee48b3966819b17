"""The query socket's methods over a read-only store: ``query``, ``clusters``, ``cluster``,
``stats``, ``health``.

``QueryService(...)`` is the ``handler(method, params)`` of :class:`QueryServer`. Parameters are
validated here and bad ones raise :class:`InputError` (reply code -32602).
"""

from __future__ import annotations

import base64
import time
from collections.abc import Callable
from typing import Any, Protocol

from robot_runtime.query.engine import QueryEngine
from robot_runtime.query.server import MethodNotFound
from tdsp_core.errors import InputError
from tdsp_core.types import ClusterRecord, Observation

MAX_LIST = 1000
MAX_MEMBERS = 100


class StoreView(Protocol):
    def clusters(self) -> list[ClusterRecord]: ...

    def get_cluster(self, cluster_id: str) -> ClusterRecord | None: ...

    def members(self, cluster_id: str, limit: int | None = None) -> list[Observation]: ...

    def thumbnail(self, cluster_id: str) -> bytes | None: ...

    def stats(self) -> dict[str, int]: ...


def _int_param(params: dict[str, Any], name: str, default: int, low: int, high: int) -> int:
    value = params.get(name, default)
    if not isinstance(value, int) or isinstance(value, bool) or not low <= value <= high:
        raise InputError(f"{name}: expected an integer in {low}..{high}, got {value!r}")
    return value


def thumbnail_json(jpeg: bytes | None, include_bytes: bool) -> dict[str, Any] | None:
    """``None`` without a thumbnail, else ``{"bytes": N}`` (+ ``"jpeg_base64"`` on request)."""
    if jpeg is None:
        return None
    out: dict[str, Any] = {"bytes": len(jpeg)}
    if include_bytes:
        out["jpeg_base64"] = base64.b64encode(jpeg).decode("ascii")
    return out


def cluster_json(record: ClusterRecord) -> dict[str, Any]:
    return {
        "cluster_id": record.cluster_id,
        "summary": record.summary,
        "members": record.member_count,
        "robots": sorted(record.robots),
        "first_seen": record.first_seen,
        "last_seen": record.last_seen,
        "revision": record.revision,
        "attribute_votes": record.attribute_votes,
        "merges": list(record.merge_notes),
    }


def observation_json(obs: Observation) -> dict[str, Any]:
    return {
        "obs_id": obs.obs_id,
        "origin": obs.origin,
        "track_id": obs.track_id,
        "t": obs.t,
        "frame": obs.frame,
        "box": list(obs.box),
        "text": obs.text,
        "attributes": obs.attributes.to_dict(),
        "confidence": obs.confidence,
        "thumbnail": obs.thumbnail is not None,
    }


class QueryService:
    """Method table of the query socket.

    Args:
        store: read-only store view (``storage.StoreReader``).
        engine: the ranking engine (reads the same store).
        clock: monotonic seconds, for ``health.uptime_s``.
        daemon_stats: the running daemon's own counters, answered under ``stats.daemon``
            (None: a store without a daemon, as ``tdsp query`` opens it).
    """

    def __init__(
        self, store: StoreView, engine: QueryEngine, clock: Callable[[], float] = time.monotonic,
        daemon_stats: Callable[[], dict[str, Any]] | None = None,
    ) -> None:
        self.store = store
        self.engine = engine
        self._clock = clock
        self._daemon_stats = daemon_stats
        self._started = clock()
        self.methods: dict[str, Callable[[dict[str, Any]], Any]] = {
            "query": self.query,
            "clusters": self.clusters,
            "cluster": self.cluster,
            "stats": self.stats,
            "health": self.health,
        }

    def __call__(self, method: str, params: dict[str, Any]) -> Any:
        function = self.methods.get(method)
        if function is None:
            raise MethodNotFound(f"unknown method {method!r}; one of {', '.join(self.methods)}")
        return function(params)

    def query(self, params: dict[str, Any]) -> list[dict[str, Any]]:
        """``{"text", "k"=5, "thumbnails"=false}`` -> ranked hits."""
        k = _int_param(params, "k", 5, 1, 100)
        include = bool(params.get("thumbnails", False))
        out = []
        for hit in self.engine.query(params.get("text"), k=k):  # type: ignore[arg-type]
            item = hit.to_json()
            item["thumbnail"] = thumbnail_json(self.store.thumbnail(hit.cluster_id), include)
            out.append(item)
        return out

    def clusters(self, params: dict[str, Any]) -> list[dict[str, Any]]:
        """``{"limit"=100, "offset"=0}`` -> live clusters, most recently seen first."""
        limit = _int_param(params, "limit", 100, 1, MAX_LIST)
        offset = _int_param(params, "offset", 0, 0, 10**9)
        records = sorted(self.store.clusters(), key=lambda r: (-r.last_seen, r.cluster_id))
        return [cluster_json(r) for r in records[offset : offset + limit]]

    def cluster(self, params: dict[str, Any]) -> dict[str, Any]:
        """``{"id", "members"=20, "thumbnail"=false}`` -> record and kept members (merges
        followed: asking for an absorbed cluster returns the one it went into)."""
        cluster_id = params.get("id")
        if not isinstance(cluster_id, str) or not cluster_id:
            raise InputError(f"id: expected a cluster id string, got {cluster_id!r}")
        limit = _int_param(params, "members", 20, 0, MAX_MEMBERS)
        record = self.store.get_cluster(cluster_id)
        if record is None:
            raise InputError(f"no cluster {cluster_id!r}")
        out = cluster_json(record)
        out["asked"] = cluster_id
        members = self.store.members(record.cluster_id, limit=limit) if limit else []
        out["observations"] = [observation_json(o) for o in members]
        jpeg = self.store.thumbnail(record.cluster_id)
        out["thumbnail"] = thumbnail_json(jpeg, bool(params.get("thumbnail", False)))
        return out

    def stats(self, params: dict[str, Any]) -> dict[str, Any]:
        out: dict[str, Any] = {
            "store": self.store.stats(),
            "snapshot_clusters": len(self.engine.snapshot().records),
        }
        if self._daemon_stats is not None:
            out["daemon"] = self._daemon_stats()
        return out

    def health(self, params: dict[str, Any]) -> dict[str, Any]:
        return {"ok": True, "uptime_s": round(self._clock() - self._started, 3)}
