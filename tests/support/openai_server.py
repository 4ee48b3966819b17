"""A small local server that speaks the OpenAI chat-completions API, for tests.

Real HTTP on loopback (``http.server``), no mocks: the code under test opens real sockets. Each
request takes the next scripted :class:`Reply` (then ``default``, or what ``responder`` returns):
a text answer, an HTTP error status, a delay (to provoke timeouts), raw junk bytes, or a dropped
connection. Every request is recorded (path, headers, parsed JSON body) in a bounded list.

Usage::

    with OpenAITestServer() as server:
        server.script(Reply(text="a man in a red hoodie"), Reply(status=500))
        config = OpenAIBackendConfig(base_url=server.base_url, ...)
        ...
        assert server.requests[0].body["stream"] is False
"""

from __future__ import annotations

import json
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any

MAX_RECORDED = 1000  # requests kept by the recorder


@dataclass(frozen=True, slots=True)
class Reply:
    """One scripted answer.

    Args:
        text: assistant message content of a 200 answer.
        status: HTTP status; non-200 answers carry an OpenAI-style error body.
        delay_s: wait this long before answering [s] (a client timeout fires first).
        raw: if set, sent as the whole body as is (junk, truncated JSON, HTML...).
        drop: close the connection without any answer.
        content_parts: send ``content`` as a list of ``{"type": "text"}`` parts (some servers do).
    """

    text: str = "a person in a gray t-shirt and black trousers"
    status: int = 200
    delay_s: float = 0.0
    raw: bytes | None = None
    drop: bool = False
    content_parts: bool = False


@dataclass(frozen=True, slots=True)
class RecordedRequest:
    method: str
    path: str
    headers: dict[str, str]
    body: Any  # parsed JSON, or the raw bytes when not JSON


@dataclass
class _State:
    scripted: deque[Reply] = field(default_factory=lambda: deque(maxlen=10_000))
    requests: deque[RecordedRequest] = field(default_factory=lambda: deque(maxlen=MAX_RECORDED))
    default: Reply = field(default_factory=Reply)
    responder: Callable[[RecordedRequest], Reply] | None = None
    in_flight: int = 0
    max_in_flight: int = 0
    lock: threading.Lock = field(default_factory=threading.Lock)


def _completion(model: str, reply: Reply) -> dict[str, Any]:
    content: Any = [{"type": "text", "text": reply.text}] if reply.content_parts else reply.text
    return {
        "id": "chatcmpl-test",
        "object": "chat.completion",
        "created": int(time.time()),
        "model": model,
        "choices": [{"index": 0, "finish_reason": "stop",
                     "message": {"role": "assistant", "content": content}}],
        "usage": {"prompt_tokens": 10, "completion_tokens": 10, "total_tokens": 20},
    }


class _Handler(BaseHTTPRequestHandler):
    server: _Server
    protocol_version = "HTTP/1.1"

    def log_message(self, format: str, *args: object) -> None:  # noqa: A002
        pass  # keep test output quiet

    def _record(self) -> RecordedRequest:
        length = int(self.headers.get("Content-Length") or 0)
        raw = self.rfile.read(length) if length else b""
        try:
            body: Any = json.loads(raw) if raw else None
        except ValueError:
            body = raw
        request = RecordedRequest(self.command, self.path, dict(self.headers.items()), body)
        self.server.state.requests.append(request)
        return request

    def _send(self, status: int, payload: bytes, content_type: str = "application/json") -> None:
        self.send_response(status)
        self.send_header("Content-Type", content_type)
        self.send_header("Content-Length", str(len(payload)))
        self.end_headers()
        self.wfile.write(payload)

    def do_GET(self) -> None:  # noqa: N802
        self._record()
        if self.path.rstrip("/").endswith("/models"):
            self._send(200, json.dumps({"object": "list", "data": [{"id": "test-model"}]}).encode())
        else:
            self._send(404, b'{"error": {"message": "not found"}}')

    def do_POST(self) -> None:  # noqa: N802
        request = self._record()
        state = self.server.state
        with state.lock:
            state.in_flight += 1
            state.max_in_flight = max(state.max_in_flight, state.in_flight)
            if state.scripted:
                reply = state.scripted.popleft()
            elif state.responder is not None:
                reply = state.responder(request)
            else:
                reply = state.default
        try:
            if reply.delay_s:  # the request's work
                time.sleep(reply.delay_s)
        finally:
            # Done before the answer is written: once it is, the client may send its next
            # request, which would otherwise race this handler's bookkeeping (seen under load
            # as one request too many in flight).
            with state.lock:
                state.in_flight -= 1
        self._answer(request, reply)

    def _answer(self, request: RecordedRequest, reply: Reply) -> None:
        if reply.drop:
            self.close_connection = True
            return
        if not self.path.rstrip("/").endswith("/chat/completions"):
            self._send(404, b'{"error": {"message": "not found"}}')
        elif reply.raw is not None:
            self._send(reply.status, reply.raw, "text/plain")
        elif reply.status != 200:
            error = {"error": {"message": f"scripted error {reply.status}", "type": "server_error"}}
            self._send(reply.status, json.dumps(error).encode())
        else:
            model = request.body.get("model", "") if isinstance(request.body, dict) else ""
            self._send(200, json.dumps(_completion(str(model), reply)).encode())


class _Server(ThreadingHTTPServer):
    daemon_threads = True
    state: _State

    def handle_error(self, request: object, client_address: object) -> None:
        pass  # a client that timed out and hung up is expected here


class OpenAITestServer:
    """A chat-completions server on ``127.0.0.1`` (a free port), run in a background thread."""

    def __init__(self, default: Reply | None = None,
                 responder: Callable[[RecordedRequest], Reply] | None = None) -> None:
        self._server = _Server(("127.0.0.1", 0), _Handler)
        self._server.state = _State(default=default or Reply(), responder=responder)
        self._thread = threading.Thread(target=self._server.serve_forever, name="openai-test",
                                        kwargs={"poll_interval": 0.05}, daemon=True)

    @property
    def base_url(self) -> str:
        """API root to configure clients with, e.g. ``http://127.0.0.1:PORT/v1``."""
        host, port = self._server.server_address[:2]
        return f"http://{host}:{port}/v1"

    @property
    def requests(self) -> list[RecordedRequest]:
        """Requests received so far, oldest first (at most ``MAX_RECORDED``)."""
        return list(self._server.state.requests)

    @property
    def max_in_flight(self) -> int:
        """Largest number of chat requests handled at the same time."""
        return self._server.state.max_in_flight

    def script(self, *replies: Reply) -> None:
        """Queue replies, answered in order before falling back to the default/responder."""
        with self._server.state.lock:
            self._server.state.scripted.extend(replies)

    def set_default(self, reply: Reply) -> None:
        self._server.state.default = reply

    def set_responder(self, responder: Callable[[RecordedRequest], Reply] | None) -> None:
        """Answer unscripted requests with ``responder(request)`` (None: the default)."""
        with self._server.state.lock:
            self._server.state.responder = responder

    def start(self) -> OpenAITestServer:
        self._thread.start()
        return self

    def stop(self) -> None:
        self._server.shutdown()
        self._server.server_close()
        self._thread.join(timeout=5)

    def __enter__(self) -> OpenAITestServer:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()
