"""The real daemon in threads mode on a robot-like rig (see :mod:`tests.support.daemon_rig`).

One ``tdsp run`` process for the module: vtest.avi looped (real pedestrians), the reference
firmware on a real pty, ``$NOTIFY_SOCKET`` bound here, the query socket in a tmp dir. The fixture
hands it over ready and each test waits for what it needs, so any one of them runs alone too
(``-k``); in file order they go: ready and watchdog, perception to store, the base driven, status
and query over the socket (our client, the CLI, socat, junk), the pty unplugged and back, and
last SIGTERM with the store checked after the exit.
"""

from __future__ import annotations

import json
import shutil
import socket
import sqlite3
import subprocess
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.support.daemon_rig import TDSP, DaemonRig

pytestmark = pytest.mark.timeout(240)


@pytest.fixture(scope="module")
def rig(vtest_path: Path) -> Iterator[DaemonRig]:
    """The daemon, ready (its query socket up) whichever of the tests runs first."""
    with DaemonRig(vtest_path) as daemon:
        daemon.start(watchdog_usec=2_000_000)
        daemon.wait_for("READY=1", 180.0)
        yield daemon


def clustered(stats: dict) -> bool:
    return stats["counters"].get("descriptions", 0) >= 3 and stats["clustering"]["clusters"] >= 1


def test_ready_then_watchdog_pings(rig: DaemonRig) -> None:
    ready_s = rig.wait_for("READY=1", 180.0)
    rig.wait_for("WATCHDOG=1", 30.0, count=3)
    pings = rig.notified("WATCHDOG=1")
    assert all(t > ready_s for t in pings), "watchdog pings must follow READY"
    # WATCHDOG_USEC = 2 s: the daemon pings at half of it, not per frame.
    assert len(pings) <= (pings[-1] - ready_s) / 0.5 + 2


def test_detects_tracks_describes_and_clusters_vtest(rig: DaemonRig) -> None:
    stats = rig.wait_until(clustered, 150.0, "descriptions and clusters")
    counters = stats["counters"]
    assert counters["frames_processed"] > 0 and counters["detections"] > 0
    assert stats["perception"]["tracker"]["started"] >= 1
    assert stats["camera"]["frames_in"] >= counters["frames"]
    store = rig.call("stats")
    assert store["store"]["observations"] >= 3 and store["store"]["clusters"] >= 1


def test_drives_the_base(rig: DaemonRig) -> None:
    deadline = time.monotonic() + 20.0
    while time.monotonic() < deadline:
        with rig.firmware.runner.lock:
            sent, speed = rig.firmware.core.counters["SetVelocity"], rig.firmware.core.v
        if sent and speed > 0:
            break
        time.sleep(0.2)
    assert sent > 0 and speed > 0, "the firmware saw no SET_VELOCITY driving forward"
    stats = rig.daemon_stats()
    assert stats["base"]["state"] == "connected"
    assert stats["exploration"]["commands_sent"] >= 1


def test_tdsp_status_and_query_commands(rig: DaemonRig) -> None:
    status = subprocess.run([str(TDSP), "status", "--socket", str(rig.socket_path)],
                            capture_output=True, text=True, timeout=60)
    assert status.returncode == 0, status.stderr
    assert "frames_processed" in status.stdout and "detect" in status.stdout
    assert "started" in status.stdout and "clusters (in memory)" in status.stdout
    query = subprocess.run([str(TDSP), "query", "a person walking", "--socket",
                            str(rig.socket_path), "--json"],
                           capture_output=True, text=True, timeout=60)
    assert query.returncode == 0, query.stderr
    hits = json.loads(query.stdout)
    hits = hits["hits"] if isinstance(hits, dict) else hits
    assert hits and all("cluster_id" in hit for hit in hits)


@pytest.mark.skipif(shutil.which("socat") is None, reason="socat not installed (make install)")
def test_socat_client(rig: DaemonRig) -> None:
    request = json.dumps({"id": 7, "method": "stats", "params": {}}) + "\n"
    reply = subprocess.run(["socat", "-t", "10", "-", f"UNIX-CONNECT:{rig.socket_path}"],
                           input=request, capture_output=True, text=True, timeout=30)
    assert reply.returncode == 0, reply.stderr
    answer = json.loads(reply.stdout.splitlines()[0])
    assert answer["id"] == 7 and answer["result"]["daemon"]["robot"] == "r1"


@pytest.mark.parametrize("junk", [b"\x00\xff\xfe garbage\n", b"{not json\n", b"[1, 2]\n",
                                  b'{"id": 1, "method": "no_such_method"}\n', b"x" * 70_000])
def test_junk_query_clients_do_not_hurt(rig: DaemonRig, junk: bytes) -> None:
    with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as sock:
        sock.settimeout(10.0)
        sock.connect(str(rig.socket_path))
        try:
            sock.sendall(junk)
            sock.shutdown(socket.SHUT_WR)
            sock.recv(65536)
        except OSError:
            pass  # the server may hang up on an oversized request
    rig.assert_running()
    assert rig.daemon_stats()["robot"] == "r1"


def test_pty_unplugged_and_back(rig: DaemonRig) -> None:
    before = rig.daemon_stats()["counters"].get("frames_processed", 0)
    rig.firmware.unplug()
    rig.wait_until(lambda s: s["base"]["state"] != "connected", 20.0, "link noticed the unplug")
    time.sleep(1.0)
    with rig.firmware.runner.lock:
        assert not rig.firmware.core.motors_running, "firmware watchdog must stop the motors"
        sent_before = rig.firmware.core.counters["SetVelocity"]
    during = rig.daemon_stats()["counters"]["frames_processed"]
    assert during > before, "perception must go on while the base is unplugged"
    rig.firmware.replug()
    rig.wait_until(lambda s: s["base"]["state"] == "connected", 30.0, "link reconnected")
    deadline = time.monotonic() + 20.0
    while time.monotonic() < deadline:
        with rig.firmware.runner.lock:
            if rig.firmware.core.counters["SetVelocity"] > sent_before:
                break
        time.sleep(0.2)
    with rig.firmware.runner.lock:
        assert rig.firmware.core.counters["SetVelocity"] > sent_before
    rig.assert_running()


def test_sigterm_stops_cleanly_and_the_store_is_consistent(rig: DaemonRig) -> None:
    rig.wait_until(clustered, 150.0, "descriptions and clusters before the stop")
    stats = rig.call("stats")
    observed = stats["store"]["observations"]
    assert rig.terminate(timeout_s=60.0) == 0, rig.log()
    assert rig.notified("STOPPING=1")
    assert "stopping store" in rig.log()
    with rig.firmware.runner.lock:
        assert not rig.firmware.core.motors_running, "the daemon stops the base on its way out"
    db = sqlite3.connect(f"file:{rig.data_dir / 'store.sqlite'}?mode=ro", uri=True)
    try:
        assert db.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
        rows = db.execute("SELECT COUNT(*) FROM observations").fetchone()[0]
        assert rows >= observed > 0
        orphans = db.execute("SELECT COUNT(*) FROM observations WHERE cluster_id NOT IN "
                             "(SELECT cluster_id FROM clusters)").fetchone()[0]
        assert orphans == 0
    finally:
        db.close()
    query = subprocess.run([str(TDSP), "query", "a person", "--db",
                            str(rig.data_dir / "store.sqlite"), "--json"],
                           capture_output=True, text=True, timeout=120)
    assert query.returncode == 0, query.stderr
