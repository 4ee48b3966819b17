"""The local query socket: JSON lines over a Unix socket, served from its own threads.

Protocol: one request per line ``{"id": ..., "method": "...", "params": {...}}``; one reply per
line, ``{"id": ..., "result": ...}`` or ``{"id": ..., "error": {"code": N, "message": "..."}}``.
Error codes follow JSON-RPC: -32700 not JSON, -32600 not a request (or too large: the connection
is then closed, since the stream cannot resynchronize), -32601 unknown method, -32602 bad
parameters, -32000 store/backend failure, -32603 internal error.

Robustness: the socket file is created with mode 0660 and a stale one (nobody answering) is
removed at start; a request line is capped at ``max_request_bytes``; a client idle or slow for
``client_timeout_s`` is dropped; at most ``max_clients`` are served at once (others get an error
and are closed); a failing handler yields an error reply and never leaves the server thread, so it
cannot disturb perception.
"""

from __future__ import annotations

import json
import logging
import os
import socket
import stat
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from tdsp_core.errors import InputError, LinkError, TdspError

logger = logging.getLogger(__name__)

Handler = Callable[[str, dict[str, Any]], Any]

PARSE_ERROR = -32700
INVALID_REQUEST = -32600
METHOD_NOT_FOUND = -32601
INVALID_PARAMS = -32602
BACKEND_ERROR = -32000
INTERNAL_ERROR = -32603


class MethodNotFound(TdspError):
    """The request names a method the server does not have."""


def error_reply(request_id: object, code: int, message: str) -> bytes:
    return _line({"id": request_id, "error": {"code": code, "message": message}})


def _line(message: dict[str, Any]) -> bytes:
    return json.dumps(message, separators=(",", ":"), default=str).encode() + b"\n"


def dispatch(handler: Handler, raw: bytes) -> bytes:
    """One request line -> one reply line; never raises."""
    try:
        request = json.loads(raw)
    except (ValueError, UnicodeDecodeError) as error:
        return error_reply(None, PARSE_ERROR, f"not valid JSON: {error}")
    if not isinstance(request, dict) or not isinstance(request.get("method"), str):
        return error_reply(None, INVALID_REQUEST, 'expected {"id", "method", "params"}')
    request_id = request.get("id")
    params = request.get("params", {})
    if params is None:
        params = {}
    if not isinstance(params, dict):
        return error_reply(request_id, INVALID_PARAMS, "params: expected an object")
    try:
        # The reply is encoded inside the guard too: a result JSON cannot hold (a dict with
        # tuple keys) is a handler bug like any other, not a reason to drop the connection.
        return _line({"id": request_id, "result": handler(request["method"], params)})
    except MethodNotFound as error:
        return error_reply(request_id, METHOD_NOT_FOUND, str(error))
    except InputError as error:
        return error_reply(request_id, INVALID_PARAMS, str(error))
    except TdspError as error:
        return error_reply(request_id, BACKEND_ERROR, str(error))
    except Exception as error:  # a handler bug must not take the server down
        logger.exception("query handler failed on %s", request["method"])
        return error_reply(request_id, INTERNAL_ERROR, f"internal error: {type(error).__name__}")


def remove_stale_socket(path: Path) -> None:
    """Unlink ``path`` if it is a socket nobody answers on; refuse a live one or a non-socket."""
    try:
        mode = path.lstat().st_mode
    except FileNotFoundError:
        return
    if not stat.S_ISSOCK(mode):
        raise LinkError(f"{path}: exists and is not a socket; refusing to replace it")
    probe = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    probe.settimeout(0.5)
    try:
        probe.connect(str(path))
    except OSError:
        path.unlink(missing_ok=True)
        logger.info("removed stale socket %s", path)
        return
    finally:
        probe.close()
    raise LinkError(f"{path}: another query server is listening there")


class QueryServer:
    """Serves ``handler(method, params) -> result`` on a Unix socket.

    Args:
        path: socket file.
        handler: the methods (see :class:`robot_runtime.query.service.QueryService`).
        max_request_bytes: longest request line accepted [bytes].
        client_timeout_s: a client silent (or not reading) this long is dropped [s].
        max_clients: clients served at once.
    """

    def __init__(
        self,
        path: str | Path,
        handler: Handler,
        max_request_bytes: int = 65_536,
        client_timeout_s: float = 5.0,
        max_clients: int = 8,
    ) -> None:
        self.path = Path(path)
        self.handler = handler
        self.max_request_bytes = max_request_bytes
        self.client_timeout_s = client_timeout_s
        self.max_clients = max_clients
        self._slots = threading.BoundedSemaphore(max_clients)
        self._listener: socket.socket | None = None
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._clients: set[socket.socket] = set()  # bounded by max_clients
        self._clients_lock = threading.Lock()
        self.counters = {"requests": 0, "errors": 0, "dropped": 0, "refused": 0}

    def start(self) -> None:
        """Bind (mode 0660), listen and serve from a background thread."""
        self.path.parent.mkdir(parents=True, exist_ok=True)
        remove_stale_socket(self.path)
        listener = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        old_umask = os.umask(0o117)
        try:
            listener.bind(str(self.path))
        except OSError as error:
            listener.close()
            raise LinkError(f"{self.path}: cannot bind the query socket: {error}") from None
        finally:
            os.umask(old_umask)
        os.chmod(self.path, 0o660)
        listener.listen(self.max_clients)
        listener.settimeout(0.2)
        self._listener = listener
        self._stop.clear()
        self._thread = threading.Thread(target=self._accept_loop, name="query-accept", daemon=True)
        self._thread.start()
        logger.info("query server listening on %s", self.path)

    def stop(self) -> None:
        """Stop accepting, drop clients, remove the socket file."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        if self._listener is not None:
            self._listener.close()
            self._listener = None
        with self._clients_lock:
            for client in list(self._clients):
                _shutdown(client)
        self.path.unlink(missing_ok=True)

    def __enter__(self) -> QueryServer:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def _accept_loop(self) -> None:
        assert self._listener is not None
        while not self._stop.is_set():
            try:
                client, _ = self._listener.accept()
            except TimeoutError:
                continue
            except OSError:
                if self._stop.is_set():
                    return
                continue
            if not self._slots.acquire(blocking=False):
                self.counters["refused"] += 1
                _send_quietly(client, error_reply(None, BACKEND_ERROR, "too many clients"))
                _shutdown(client)
                continue
            thread = threading.Thread(
                target=self._serve, args=(client,), daemon=True, name="query-client"
            )
            thread.start()

    def _serve(self, client: socket.socket) -> None:
        with self._clients_lock:
            self._clients.add(client)
        try:
            client.settimeout(self.client_timeout_s)
            self._conversation(client)
        except OSError:  # timeout, reset, broken pipe: drop this client
            self.counters["dropped"] += 1
        finally:
            with self._clients_lock:
                self._clients.discard(client)
            _shutdown(client)
            self._slots.release()

    def _conversation(self, client: socket.socket) -> None:
        """Serve request lines; a line trickling in for longer than ``client_timeout_s`` (a
        slow-loris client holding a slot) is dropped like a silent client."""
        buffer = b""
        started = 0.0  # when the pending partial line began
        while not self._stop.is_set():
            chunk = client.recv(65_536)
            if not chunk:
                return
            if not buffer:
                started = time.monotonic()
            buffer += chunk
            while b"\n" in buffer:
                line, buffer = buffer.split(b"\n", 1)
                if len(line) > self.max_request_bytes:
                    self._refuse_large(client, len(line))
                    return
                if line.strip():
                    self._answer(client, line)
                started = time.monotonic()
            if len(buffer) > self.max_request_bytes:
                self._refuse_large(client, len(buffer))
                return
            if buffer and time.monotonic() - started > self.client_timeout_s:
                raise TimeoutError("request line not completed in time")

    def _answer(self, client: socket.socket, line: bytes) -> None:
        self.counters["requests"] += 1
        reply = dispatch(self.handler, line)
        if b'"error"' in reply[:40]:
            self.counters["errors"] += 1
        client.sendall(reply)

    def _refuse_large(self, client: socket.socket, size: int) -> None:
        self.counters["errors"] += 1
        message = f"request too large: over {self.max_request_bytes} bytes (got {size}+)"
        _send_quietly(client, error_reply(None, INVALID_REQUEST, message))


def _send_quietly(client: socket.socket, data: bytes) -> None:
    try:
        client.sendall(data)
    except OSError:
        pass


def _shutdown(client: socket.socket) -> None:
    try:
        client.shutdown(socket.SHUT_RDWR)
    except OSError:
        pass
    client.close()
