"""sd_notify over a real AF_UNIX datagram socket, and the daemon's memory calls."""

from __future__ import annotations

import os
import socket
import tempfile
from collections.abc import Iterator
from pathlib import Path

import pytest

from robot_runtime.daemon.memory import configure_malloc, release_free_memory
from robot_runtime.daemon.notify import SystemdNotifier, watchdog_period_s


@pytest.fixture()
def receiver() -> Iterator[tuple[socket.socket, Path]]:
    directory = Path(tempfile.mkdtemp(prefix="tdsp-n-", dir="/tmp"))
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    sock.bind(str(directory / "notify"))
    yield sock, directory / "notify"
    sock.close()
    os.unlink(directory / "notify")
    os.rmdir(directory)


def test_states_arrive_as_datagrams(receiver: tuple[socket.socket, Path]) -> None:
    sock, path = receiver
    notifier = SystemdNotifier(str(path))
    assert notifier.ready() and notifier.watchdog() and notifier.status("warming up")
    sock.settimeout(2.0)
    assert [sock.recv(256) for _ in range(3)] == [b"READY=1", b"WATCHDOG=1", b"STATUS=warming up"]


def test_abstract_socket_address() -> None:
    name = f"tdsp-test-{os.getpid()}"
    with socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM) as sock:
        sock.bind("\0" + name)
        assert SystemdNotifier("@" + name).ready()
        sock.settimeout(2.0)
        assert sock.recv(64) == b"READY=1"


@pytest.mark.timeout(20)
def test_a_receiver_that_never_reads_does_not_block(receiver: tuple[socket.socket, Path]) -> None:
    """The kernel queues few datagrams (net.unix.max_dgram_qlen); a blocking send then waits
    forever, which once stalled the daemon's main loop and with it SIGTERM."""
    _, path = receiver
    notifier = SystemdNotifier(str(path))
    results = [notifier.watchdog() for _ in range(500)]
    assert results[0] and not results[-1]
    assert notifier.failures == results.count(False) > 0


def test_outside_systemd_everything_is_a_no_op(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("NOTIFY_SOCKET", raising=False)
    notifier = SystemdNotifier()
    assert not notifier.enabled and not notifier.ready() and notifier.failures == 0


@pytest.mark.parametrize(("usec", "period"), [("10000000", 5.0), ("0", None), ("", None),
                                              ("junk", None), (None, None)])
def test_watchdog_period_is_half_of_watchdog_usec(monkeypatch: pytest.MonkeyPatch,
                                                  usec: str | None, period: float | None) -> None:
    if usec is None:
        monkeypatch.delenv("WATCHDOG_USEC", raising=False)
    else:
        monkeypatch.setenv("WATCHDOG_USEC", usec)
    assert watchdog_period_s() == period


def test_memory_calls_work_on_glibc() -> None:
    if not os.path.exists("/lib/x86_64-linux-gnu/libc.so.6") and not os.path.exists(
            "/lib/aarch64-linux-gnu/libc.so.6"):
        pytest.skip("not a glibc system")
    assert configure_malloc(8)
    blocks = [bytearray(1 << 16) for _ in range(2000)]  # 128 MiB on the heap, then freed
    del blocks
    assert release_free_memory()
