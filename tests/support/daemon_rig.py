"""A robot-like rig for the real daemon: ``tdsp run`` as a subprocess, real parts around it.

- the base: the reference firmware behind a real pty (:class:`firmware_bridge.ptys.PtyFirmware`)
  in this process, with clear proximity ranges so the ballistic walk drives;
- the camera: ``file://vtest.avi?loop=1`` (OpenCV's real pedestrian video), paced at 10 fps;
- systemd: an AF_UNIX datagram socket bound here and passed as ``$NOTIFY_SOCKET``;
- the query socket in the rig's (short) directory.

Used by ``tests/test_daemon_*.py`` and ``tests/bench/bench_daemon.py``.
"""

from __future__ import annotations

import math
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from firmware_bridge.firmware import FirmwareCore
from firmware_bridge.messages import Proximity, ProximityRange
from firmware_bridge.ptys import PtyFirmware
from robot_runtime.config.toml_writer import to_toml
from robot_runtime.query.client import QueryClient

REPO = Path(__file__).resolve().parents[2]
TDSP = Path(sys.executable).with_name("tdsp")

# The packaged detector scores vtest pedestrians low (measured at 320 px: median 0.31, none
# >= 0.6); BoT-SORT's defaults (track_high 0.6, new_track 0.7) would track nobody.
VTEST_TRACKER = {"track_high": 0.3, "new_track": 0.3, "track_low": 0.1}


def clear_proximity() -> Proximity:
    """Eight sensors around the base, nothing within 5 m."""
    return Proximity(tuple(ProximityRange(i * math.pi / 4 - math.pi, 5.0) for i in range(8)))


class DaemonRig:
    """Everything around one ``tdsp run`` process. Use as a context manager.

    Args:
        video: Path of the video the camera plays (looped).
        overrides: Config sections merged over the rig's defaults.
        proximity: The firmware's proximity callback (default: all clear).
        base_config: Sections the rig's defaults are merged over (e.g. the deploy example).
    """

    def __init__(self, video: Path, overrides: dict[str, dict[str, Any]] | None = None,
                 proximity: Callable[[], Proximity] | None = clear_proximity,
                 base_config: dict[str, dict[str, Any]] | None = None) -> None:
        self.dir = Path(tempfile.mkdtemp(prefix="tdsp-d-", dir="/tmp"))
        self.data_dir = self.dir / "data"
        self.base_path = self.dir / "base"
        self.socket_path = self.dir / "q.sock"
        self.notify_path = self.dir / "notify.sock"
        self.config_path = self.dir / "robot.toml"
        self.log_path = self.dir / "daemon.log"
        self.firmware = PtyFirmware(self.base_path, core=FirmwareCore(proximity=proximity))
        self.firmware.plug()
        self.notify = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
        self.notify.bind(str(self.notify_path))
        self.notifications: list[tuple[float, str]] = []  # (monotonic s, datagram text)
        self._lock = threading.Lock()
        self._closing = threading.Event()
        self._collector = threading.Thread(target=self._collect_notifications, daemon=True)
        self._collector.start()
        sections: dict[str, dict[str, Any]] = {name: dict(table)
                                               for name, table in (base_config or {}).items()}
        rig_sections: dict[str, dict[str, Any]] = {
            "robot": {"id": "r1", "data_dir": self.data_dir},
            "camera": {"url": f"file://{video}?loop=1", "fps": 10.0},
            "base": {"url": f"pty://{self.base_path}"},
            "detector": {"model": "fp32", "input_size": 320},
            "tracker": dict(VTEST_TRACKER),
            "query": {"socket": self.socket_path},
            "exchange": {"enabled": False},
        }
        for name, values in [*rig_sections.items(), *(overrides or {}).items()]:
            sections.setdefault(name, {}).update(values)
        self.config_path.write_text(to_toml(sections))
        self.process: subprocess.Popen[bytes] | None = None
        self.started_t = 0.0

    def __enter__(self) -> DaemonRig:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def start(self, watchdog_usec: int | None = 2_000_000,
              env: dict[str, str] | None = None) -> DaemonRig:
        env = {**os.environ, "NOTIFY_SOCKET": str(self.notify_path), "OMP_NUM_THREADS": "1",
               **(env or {})}
        if watchdog_usec:
            env["WATCHDOG_USEC"] = str(watchdog_usec)
        self.started_t = time.monotonic()
        with self.log_path.open("wb") as log:
            self.process = subprocess.Popen(
                [str(TDSP), "--log-level", "INFO", "run", "--config", str(self.config_path)],
                stdout=log, stderr=subprocess.STDOUT, env=env)
        return self

    def _collect_notifications(self) -> None:
        """Thread: read every datagram (as systemd does: an unread queue would fill up)."""
        self.notify.settimeout(0.2)
        while not self._closing.is_set():
            try:
                data = self.notify.recv(4096)
            except TimeoutError:
                continue
            except OSError:
                return
            with self._lock:
                self.notifications.append((time.monotonic(), data.decode()))

    def notified(self, state: str) -> list[float]:
        """Times [s since start] of the datagrams containing ``state`` so far."""
        with self._lock:
            return [t - self.started_t for t, text in self.notifications if state in text]

    def wait_for(self, state: str, timeout_s: float, count: int = 1) -> float:
        """Seconds from start until the ``count``-th datagram containing ``state``."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            times = self.notified(state)
            if len(times) >= count:
                return times[count - 1]
            self.assert_running()
            time.sleep(0.05)
        raise AssertionError(f"{count} x {state} not within {timeout_s} s; log:\n{self.log()}")

    def assert_running(self) -> None:
        assert self.process is not None
        if self.process.poll() is not None:
            raise AssertionError(f"daemon exited {self.process.returncode}; log:\n{self.log()}")

    def call(self, method: str, params: dict[str, Any] | None = None) -> Any:
        with QueryClient(self.socket_path, timeout_s=20.0) as client:
            return client.call(method, params)

    def daemon_stats(self) -> dict[str, Any]:
        return self.call("stats")["daemon"]

    def wait_until(self, predicate: Callable[[dict[str, Any]], bool], timeout_s: float,
                   what: str) -> dict[str, Any]:
        """Poll the daemon's stats until ``predicate(stats["daemon"])``."""
        deadline = time.monotonic() + timeout_s
        stats: dict[str, Any] = {}
        while time.monotonic() < deadline:
            self.assert_running()
            stats = self.daemon_stats()
            if predicate(stats):
                return stats
            time.sleep(0.5)
        raise AssertionError(f"{what}: not within {timeout_s} s; last stats {stats}\n{self.log()}")

    def rss_bytes(self, field: str = "VmRSS") -> int:
        """The daemon's resident memory now (``VmHWM``: its peak so far) [bytes]."""
        assert self.process is not None
        with open(f"/proc/{self.process.pid}/status") as handle:
            for line in handle:
                if line.startswith(f"{field}:"):
                    return int(line.split()[1]) * 1024
        return 0

    def terminate(self, timeout_s: float = 30.0) -> int:
        """SIGTERM, then the exit status."""
        assert self.process is not None
        self.process.send_signal(signal.SIGTERM)
        return self.process.wait(timeout=timeout_s)

    def log(self) -> str:
        return self.log_path.read_text(errors="replace") if self.log_path.exists() else ""

    def close(self) -> None:
        if self.process is not None and self.process.poll() is None:
            self.process.kill()
            self.process.wait(timeout=10)
        self.firmware.close()
        self._closing.set()
        self._collector.join(timeout=2.0)
        self.notify.close()
        shutil.rmtree(self.dir, ignore_errors=True)
