"""``tdsp query TEXT [--socket PATH | --db FILE] [--k 5] [--json] [--image OUT.jpg]``.

With ``--socket`` (default: ``query.socket`` of ``--config``, else ``/run/tdsp/query.sock``) the
running daemon ranks; with ``--db`` the store file (e.g. copied off a robot) is opened read-only
and ranked here, which loads the sentence embedder. ``--json`` prints
``[{"cluster_id", "score", "summary", "members", "robots", "explanation", "merges",
"thumbnail"}, ...]`` (``merges``: why clusters were merged into it, oldest first);
``--image`` writes the best hit's thumbnail JPEG.
"""

from __future__ import annotations

import argparse
import base64
import json
import sys
from pathlib import Path
from typing import Any

from robot_runtime.config import QueryConfig
from robot_runtime.query.engine import MAX_QUERY_CHARS, check_query_text
from tdsp_core.errors import InputError, StoreError

JSON_KEYS = ("cluster_id", "score", "summary", "members", "robots", "explanation", "merges",
             "thumbnail")


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("query", help="find people in a robot's memory by description")
    parser.add_argument("text", help='e.g. "a lady with a green t-shirt" ("-": read stdin)')
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--socket", help="query socket of a running daemon")
    where.add_argument("--db", help="store file, opened read-only")
    parser.add_argument("--config", help="robot configuration (for the socket path, embedder)")
    parser.add_argument("--k", type=int, default=5, help="results (1..100, default 5)")
    parser.add_argument("--json", action="store_true", help="machine-readable output")
    parser.add_argument("--image", help="write the best hit's thumbnail JPEG here")
    parser.set_defaults(func=run_query)


def run_query(args: argparse.Namespace) -> int:
    raw = sys.stdin.read(MAX_QUERY_CHARS + 1) if args.text == "-" else args.text
    text = check_query_text(raw, MAX_QUERY_CHARS)
    if not 1 <= args.k <= 100:
        raise InputError(f"--k: expected 1..100, got {args.k}")
    if args.db:
        hits = _query_db(Path(args.db), text, args.k, args.config)
    else:
        hits = _query_socket(_socket_path(args), text, args.k, want_image=bool(args.image))
    if args.image:
        _write_image(hits, Path(args.image))
    if args.json:
        print(json.dumps([{key: hit.get(key) for key in JSON_KEYS} for hit in hits], indent=2))
    else:
        print(format_table(hits))
    return 0


def _socket_path(args: argparse.Namespace) -> str:
    if args.socket:
        return str(args.socket)
    if args.config:
        from robot_runtime.config import load_config

        return load_config(args.config).query.socket
    return QueryConfig().socket


def _query_socket(path: str, text: str, k: int, want_image: bool) -> list[dict[str, Any]]:
    from robot_runtime.query.client import QueryClient

    with QueryClient(path) as client:
        result = client.call("query", {"text": text, "k": k, "thumbnails": want_image})
    return list(result or [])


def _query_db(path: Path, text: str, k: int, config_path: str | None) -> list[dict[str, Any]]:
    from robot_runtime.query.local import local_engine
    from robot_runtime.query.service import thumbnail_json
    from storage.reader import StoreReader

    if not path.is_file():
        raise StoreError(f"{path}: no such store file")
    with StoreReader.open_readonly(path) as store:
        engine = local_engine(store, config_path)
        hits = []
        for hit in engine.query(text, k=k):
            item = hit.to_json()
            item["thumbnail"] = thumbnail_json(store.thumbnail(hit.cluster_id), True)
            hits.append(item)
    return hits


def _write_image(hits: list[dict[str, Any]], out: Path) -> None:
    for hit in hits:
        thumb = hit.get("thumbnail")
        if isinstance(thumb, dict) and thumb.get("jpeg_base64"):
            out.write_bytes(base64.b64decode(thumb["jpeg_base64"]))
            thumb["path"] = str(out)
            break
    else:
        print("tdsp query: no thumbnail among the hits; no image written", file=sys.stderr)
    for hit in hits:
        if isinstance(hit.get("thumbnail"), dict):
            hit["thumbnail"].pop("jpeg_base64", None)


def format_table(hits: list[dict[str, Any]]) -> str:
    """A readable table: rank, score, members, robots, cluster id, summary, explanation, and
    under each cluster the explanations of its latest merges."""
    if not hits:
        return "no clusters match (the store is empty)"
    lines = [f"{'#':>2}  {'score':>6}  {'seen':>4}  {'robots':<14} {'cluster':<16} summary"]
    for rank, hit in enumerate(hits, 1):
        robots = ",".join(hit.get("robots") or [])
        lines.append(
            f"{rank:>2}  {hit['score']:>6.3f}  {hit['members']:>4}  {robots[:14]:<14} "
            f"{hit['cluster_id'][:16]:<16} {hit['summary']}"
        )
        explanation = hit.get("explanation") or {}
        matched = ", ".join(explanation.get("matched", []))
        conflicted = "; ".join(explanation.get("conflicted", []))
        if matched:
            lines.append(f"{'':>16}matches: {matched}")
        if conflicted:
            lines.append(f"{'':>16}conflicts: {conflicted}")
        for note in hit.get("merges") or []:
            lines.append(f"{'':>16}merge: {note}")
    return "\n".join(lines)
