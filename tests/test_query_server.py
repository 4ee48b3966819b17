"""The query socket with real clients: Python's socket module, our client, socat if installed."""

from __future__ import annotations

import json
import os
import shutil
import socket
import stat
import subprocess
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from robot_runtime.perception.textparse import parse_attributes
from robot_runtime.query.client import QueryClient, RemoteError
from robot_runtime.query.engine import QueryEngine
from robot_runtime.query.server import QueryServer
from robot_runtime.query.service import QueryService
from storage.reader import StoreReader
from tdsp_core.errors import LinkError
from tdsp_core.types import MergeRecord
from tests.clustering_fakes import bag_embed, build_store


@pytest.fixture()
def short_dir() -> Iterator[Path]:
    """A short directory: Unix socket paths are limited to ~107 bytes."""
    path = Path(tempfile.mkdtemp(prefix="tdsp-q-", dir="/tmp"))
    yield path
    shutil.rmtree(path, ignore_errors=True)


@pytest.fixture()
def served(short_dir: Path) -> Iterator[tuple[QueryServer, dict[str, str], Path]]:
    db = short_dir / "store.sqlite"
    clusters = build_store(db)
    reader = StoreReader.open_readonly(db)
    service = QueryService(reader, QueryEngine(reader, bag_embed, parse_attributes))
    server = QueryServer(short_dir / "q.sock", service, max_request_bytes=4096,
                         client_timeout_s=0.5, max_clients=4)
    server.start()
    yield server, clusters, db
    server.stop()
    reader.close()


def raw_exchange(path: Path, payload: bytes, timeout: float = 3.0) -> list[dict]:
    """Send bytes on a fresh connection, read reply lines until the server closes or goes quiet."""
    with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as sock:
        sock.settimeout(timeout)
        sock.connect(str(path))
        try:
            sock.sendall(payload)
            sock.shutdown(socket.SHUT_WR)
        except (BrokenPipeError, ConnectionResetError):
            pass  # the server hung up early (oversized request): its reply is still readable
        data = b""
        while True:
            try:
                chunk = sock.recv(65536)
            except (TimeoutError, ConnectionResetError):
                break
            if not chunk:
                break
            data += chunk
    return [json.loads(line) for line in data.splitlines() if line.strip()]


def test_socket_mode_and_query_over_python_socket(served: tuple) -> None:
    server, clusters, _ = served
    assert stat.S_IMODE(os.stat(server.path).st_mode) == 0o660
    request = {"id": 7, "method": "query", "params": {"text": "a lady with a green t-shirt"}}
    [reply] = raw_exchange(server.path, json.dumps(request).encode() + b"\n")
    assert reply["id"] == 7
    best = reply["result"][0]
    assert best["cluster_id"] == clusters["green"]
    assert set(best) >= {"cluster_id", "score", "summary", "members", "robots", "explanation",
                         "thumbnail"}
    assert best["thumbnail"]["bytes"] > 0 and "jpeg_base64" not in best["thumbnail"]


def test_every_method_through_the_client(served: tuple) -> None:
    server, clusters, _ = served
    with QueryClient(server.path) as client:
        assert client.call("health")["ok"] is True
        listed = client.call("clusters", {"limit": 2})
        assert len(listed) == 2 and listed[0]["last_seen"] >= listed[1]["last_seen"]
        one = client.call("cluster", {"id": clusters["red"], "members": 2})
        assert one["cluster_id"] == clusters["red"] and len(one["observations"]) == 2
        stats = client.call("stats")
        assert stats["store"]["clusters"] == 5 and stats["snapshot_clusters"] == 5
        hits = client.call("query", {"text": "green t-shirt", "k": 1, "thumbnails": True})
        assert len(hits) == 1 and hits[0]["thumbnail"]["jpeg_base64"]


def test_cluster_follows_merges(served: tuple) -> None:
    server, clusters, db = served
    from storage.limits import StoreLimits
    from storage.store import Store

    with Store.open(db, StoreLimits(), "r1") as writer:
        writer.record_merge(MergeRecord(clusters["pink"], clusters["red"], 5.0, "r1",
                                        writer.next_seq()))
    with QueryClient(server.path) as client:
        merged = client.call("cluster", {"id": clusters["pink"]})
    assert merged["cluster_id"] == clusters["red"] and merged["asked"] == clusters["pink"]


@pytest.mark.parametrize(
    ("payload", "code"),
    [
        (b"{not json\n", -32700),
        (b"[1, 2]\n", -32600),
        (b'{"id": 1, "method": "nope"}\n', -32601),
        (b'{"id": 1, "method": "query", "params": {"text": "?!?"}}\n', -32602),
        (b'{"id": 1, "method": "query", "params": {"text": "a man", "k": "many"}}\n', -32602),
        (b'{"id": 1, "method": "cluster", "params": {"id": "r9:c9"}}\n', -32602),
        (b'{"id": 1, "method": "query", "params": [1]}\n', -32602),
    ],
)
def test_bad_requests_get_errors_and_the_connection_survives(
    served: tuple, payload: bytes, code: int
) -> None:
    server = served[0]
    replies = raw_exchange(server.path, payload + b'{"id": 2, "method": "health"}\n')
    assert replies[0]["error"]["code"] == code and replies[0]["error"]["message"]
    assert replies[1] == {"id": 2, "result": replies[1]["result"]} and replies[1]["result"]["ok"]


def test_oversized_request_is_refused_and_dropped(served: tuple) -> None:
    server = served[0]
    huge = json.dumps({"id": 1, "method": "query", "params": {"text": "x" * 10_000_000}})
    replies = raw_exchange(server.path, huge.encode() + b"\n")
    assert replies[0]["error"]["code"] == -32600
    assert "too large" in replies[0]["error"]["message"]
    with QueryClient(server.path) as client:  # the server lives on
        assert client.call("health")["ok"]


def test_a_silent_client_is_dropped_and_others_are_served(served: tuple) -> None:
    server = served[0]
    idle = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    idle.connect(str(server.path))
    idle.settimeout(3.0)
    with QueryClient(server.path) as client:
        assert client.call("health")["ok"]
    assert idle.recv(10) == b""  # closed by the server after client_timeout_s
    idle.close()
    assert server.counters["dropped"] >= 1


def test_a_failing_handler_returns_an_error(short_dir: Path) -> None:
    def broken(method: str, params: dict) -> object:
        if method == "boom":
            raise RuntimeError("handler bug")
        if method == "unencodable":
            return {(1, 2): "a tuple key JSON cannot hold"}
        return "fine"

    with QueryServer(short_dir / "b.sock", broken) as server, QueryClient(server.path) as client:
        for method in ("boom", "unencodable"):
            with pytest.raises(RemoteError) as info:
                client.call(method)
            assert info.value.code == -32603
            assert client.call("other") == "fine"  # the same connection goes on


def test_stale_socket_removed_live_socket_and_plain_file_refused(short_dir: Path) -> None:
    path = short_dir / "s.sock"
    stale = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    stale.bind(str(path))
    stale.close()  # the file stays, nobody listens
    with QueryServer(path, lambda m, p: "ok") as server:
        with QueryClient(path) as client:
            assert client.call("x") == "ok"
        with pytest.raises(LinkError, match="another query server"):
            QueryServer(path, lambda m, p: "no").start()
        assert server.path.exists()
    assert not path.exists()
    plain = short_dir / "plain"
    plain.write_text("data")
    with pytest.raises(LinkError, match="not a socket"):
        QueryServer(plain, lambda m, p: "no").start()
    assert plain.read_text() == "data"


def test_client_without_server_is_link_error(short_dir: Path) -> None:
    with pytest.raises(LinkError, match="no query server"):
        QueryClient(short_dir / "none.sock").call("health")


@pytest.mark.skipif(shutil.which("socat") is None, reason="socat not installed (Debian: socat)")
def test_query_with_socat(served: tuple) -> None:
    server, clusters, _ = served
    request = json.dumps({"id": "s", "method": "query",
                          "params": {"text": "a person with a black outfit", "k": 1}})
    # socat half-closes after the request and would wait 120 s for the server to close its
    # side; the server closes at the client's EOF, so socat exits long before the timeout.
    try:
        output = subprocess.run(
            ["socat", "-t", "120", "-", f"UNIX-CONNECT:{server.path}"],
            input=request + "\n", capture_output=True, text=True, timeout=60, check=True,
        ).stdout
    except subprocess.TimeoutExpired:
        pytest.fail("the server kept the connection open after the client's EOF")
    reply = json.loads(output.splitlines()[0])
    assert reply["result"][0]["cluster_id"] == clusters["black"]


def test_a_trickling_client_is_dropped(served: tuple) -> None:
    """One byte at a time, each within the idle timeout, never completing a line."""
    server = served[0]
    with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as sock:
        sock.connect(str(server.path))
        closed = False
        for _ in range(40):  # up to 4 s; the server's timeout is 0.5 s
            try:
                sock.sendall(b"{")
            except (BrokenPipeError, ConnectionResetError):
                closed = True
                break
            time.sleep(0.1)
        assert closed
    with QueryClient(server.path) as client:
        assert client.call("health")["ok"]
