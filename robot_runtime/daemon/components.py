"""Builders of the daemon's components, each from its own configuration section."""

from __future__ import annotations

import base64
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

from robot_runtime.clock import TimeBase
from robot_runtime.clustering.engine import ClusterEngine
from robot_runtime.config import DaemonConfig
from robot_runtime.daemon.identity import IdentityStage
from robot_runtime.daemon.status import DaemonStatus
from robot_runtime.ports import Detector, Embedder
from storage.store import Store

if TYPE_CHECKING:  # the query side is imported when the daemon opens its socket
    from robot_runtime.query.server import QueryServer
    from robot_runtime.query.service import QueryService


def build_detector(config: DaemonConfig) -> Detector:
    from robot_runtime.perception.detector import OnnxDetector

    return OnnxDetector.from_config(config.detector)


def build_identity(config: DaemonConfig, store: Store, status: DaemonStatus,
                   timebase: TimeBase | None = None) -> IdentityStage:
    """Describer, embedder(s) and clustering engine (warmed up), state rebuilt from the store
    (clusters, and the learned slot evidence of the last run).

    With ``pipeline.embedding = "visual"`` the ``[visual]`` crop embedder is built too (ve-sp).
    ``timebase`` stamps what is stored (the wall clock when None).
    """
    from robot_runtime.perception.describers import build_describer
    from robot_runtime.perception.embedder import MiniLmEmbedder
    from robot_runtime.summaries import build_summarizer

    describer = build_describer(config.describer)
    embedder = MiniLmEmbedder.from_config(config.embedder)
    visual = None
    if config.pipeline.embedding == "visual":
        from robot_runtime.perception.visual import build_visual_embedder

        visual = build_visual_embedder(config.visual)
    engine = ClusterEngine(config.clustering, config.robot.id, embed=embedder.embed,
                           summarizer=build_summarizer(config.summary),
                           summary_debounce_s=config.summary.debounce_s, next_seq=store.next_seq)
    records = store.clusters()
    engine.load(records, {r.cluster_id: store.members(r.cluster_id) for r in records})
    stage = IdentityStage(config.robot.id, config.pipeline, store, engine, describer, embedder,
                          status, config.store.max_thumbnail_bytes, visual, timebase)
    stage.restore_evidence()
    return stage


def query_socket_path(config: DaemonConfig) -> Path:
    path = Path(config.query.socket)
    return path if path.is_absolute() else Path(config.robot.data_dir) / path


def build_query_server(config: DaemonConfig, daemon_stats: Callable[[], dict[str, Any]],
                       embedder: Embedder | None = None) -> tuple[QueryServer, QueryService]:
    """The query socket and its methods, over a read-only store connection (never blocks
    perception). Returns ``(server, service)``; the service also answers swarm queries."""
    from robot_runtime.query.local import local_engine_for
    from robot_runtime.query.server import QueryServer
    from robot_runtime.query.service import QueryService
    from storage.store import Store as StoreFile

    reader = StoreFile.open_readonly(Path(config.robot.data_dir) / config.store.path)
    engine = local_engine_for(reader, config, embedder)
    service = QueryService(reader, engine, daemon_stats=daemon_stats)
    server = QueryServer(query_socket_path(config), service, config.query.max_request_bytes,
                         config.query.client_timeout_s, config.query.max_clients)
    return server, service


def query_answers(service: QueryService) -> Callable[[str, int], list[dict[str, Any]]]:
    """Answers to a base station's swarm query: the local query method's best hits."""

    def answer(text: str, k: int) -> list[dict[str, Any]]:
        hits = service.query({"text": text, "k": k, "thumbnails": True})
        return [{"cluster_id": h["cluster_id"], "summary": h["summary"], "score": float(h["score"]),
                 "members": int(h["members"]),
                 "thumbnail": base64.b64decode(h["thumbnail"]["jpeg_base64"])
                 if h.get("thumbnail") else None} for h in hits]

    return answer
