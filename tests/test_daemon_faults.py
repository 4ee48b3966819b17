"""Faults that must not stop the daemon: a camera sending empty frames then stalling, crops the
describer rejects. (The pty unplugged and back, and junk query clients, are in
``test_daemon_threads.py`` against the vtest daemon.)

The camera faults run the real daemon on a real ROS 2 image topic on loopback, published here:
good JPEG frames of vtest.avi, then empty and undecodable ones, then nothing (a stall), then good
frames again.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator
from pathlib import Path

import cv2
import numpy as np
import pytest

from robot_runtime.config import DaemonConfig
from robot_runtime.daemon.components import build_identity
from robot_runtime.daemon.status import DaemonStatus
from robot_runtime.perception.keyframes import Crop
from storage.store import Store
from tests.support.daemon_rig import DaemonRig

DOMAIN = 87
TOPIC = "/tdsp_daemon_faults/image/compressed"


class Publisher:
    """Publishes ``CompressedImage`` at 10 Hz from a thread; ``mode`` picks what goes out."""

    def __init__(self, frames: list[bytes]) -> None:
        import rclpy
        from rclpy.qos import qos_profile_sensor_data
        from sensor_msgs.msg import CompressedImage

        self._message = CompressedImage
        self._context = rclpy.Context()
        rclpy.init(context=self._context, domain_id=DOMAIN)
        self._node = rclpy.create_node("daemon_faults_camera", context=self._context)
        self._publisher = self._node.create_publisher(CompressedImage, TOPIC,
                                                      qos_profile_sensor_data)
        self._frames = frames
        self.mode = "good"  # "good" | "empty" | "silent"
        self.sent = {"good": 0, "empty": 0}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        index = 0
        while not self._stop.wait(0.1):
            mode = self.mode
            if mode == "good":
                data = self._frames[index % len(self._frames)]
                index += 1
            elif mode == "empty":
                data = b"" if self.sent["empty"] % 2 else b"\xff\xd8 not a jpeg"
            else:
                continue
            self._publisher.publish(self._message(format="jpeg", data=data))
            self.sent[mode] += 1

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        self._node.destroy_node()
        self._context.try_shutdown()


def vtest_jpegs(path: Path, count: int) -> list[bytes]:
    capture = cv2.VideoCapture(str(path))
    frames = []
    while len(frames) < count:
        ok, image = capture.read()
        if not ok:
            break
        frames.append(cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, 80])[1].tobytes())
    capture.release()
    return frames


@pytest.fixture()
def ros2_daemon(vtest_path: Path, monkeypatch: pytest.MonkeyPatch
                ) -> Iterator[tuple[DaemonRig, Publisher]]:
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    pytest.importorskip("rclpy")
    publisher = Publisher(vtest_jpegs(vtest_path, 60))
    camera = {"url": f"ros2://{TOPIC}?type=compressed&domain={DOMAIN}", "stall_timeout_s": 1.0}
    try:
        with DaemonRig(vtest_path, {"camera": camera}) as rig:
            rig.start(watchdog_usec=2_000_000)
            yield rig, publisher
    finally:
        publisher.close()


@pytest.mark.ros2
@pytest.mark.timeout(240)
def test_empty_frames_and_a_stall_do_not_stop_the_daemon(
        ros2_daemon: tuple[DaemonRig, Publisher]) -> None:
    rig, publisher = ros2_daemon
    rig.wait_for("READY=1", 180.0)
    rig.wait_until(lambda s: s["counters"].get("frames_processed", 0) >= 5, 60.0, "first frames")

    publisher.mode = "empty"
    stats = rig.wait_until(lambda s: s["camera"]["empty_frames"] >= 5, 30.0, "empty frames")
    assert stats["camera"]["undecodable"] >= 1

    publisher.mode = "silent"
    stats = rig.wait_until(lambda s: s["camera"]["stalled"], 30.0, "stall reported")
    assert stats["camera"]["stalls"] >= 1
    stalled_at = time.monotonic() - rig.started_t
    processed = stats["counters"]["frames_processed"]
    time.sleep(3.0)
    pings = [t for t in rig.notified("WATCHDOG=1") if t > stalled_at]
    assert pings, "a stalled camera is reported, not a reason for systemd to kill the daemon"

    publisher.mode = "good"
    stats = rig.wait_until(
        lambda s: s["counters"]["frames_processed"] >= processed + 5 and not s["camera"]["stalled"],
        60.0, "frames again after the stall")
    assert rig.terminate(timeout_s=60.0) == 0, rig.log()


@pytest.fixture()
def identity(tmp_path: Path) -> Iterator[tuple[object, DaemonStatus, Store]]:
    config = DaemonConfig.model_validate({"robot": {"id": "r1", "data_dir": str(tmp_path)}})
    store = Store.open(tmp_path / "store.sqlite", config.store.limits(), "r1")
    status = DaemonStatus()
    try:
        yield build_identity(config, store, status), status, store
    finally:
        store.close()


def person_crop(vtest_path: Path) -> np.ndarray:
    capture = cv2.VideoCapture(str(vtest_path))
    ok, image = capture.read()
    capture.release()
    assert ok
    return np.ascontiguousarray(image[100:400, 300:420])


@pytest.mark.parametrize("bad", [
    np.zeros((0, 40, 3), np.uint8),  # empty
    np.zeros((120, 60), np.uint8),  # grey, no channel axis
    np.zeros((120, 60, 3), np.float32),  # not uint8
    np.zeros((120, 60, 4), np.uint8),  # BGRA
])
def test_rejected_crops_are_counted_and_the_stage_goes_on(
        identity: tuple, vtest_path: Path, bad: np.ndarray) -> None:
    stage, status, store = identity
    crop = Crop(track_id=1, frame=0, t=0.0, box=(0.0, 0.0, 60.0, 120.0), image=bad, quality=0.5)
    assert stage.observe(crop) is None
    assert status.counters["crops_rejected"] == 1
    good = Crop(track_id=2, frame=1, t=0.1, box=(300.0, 100.0, 420.0, 400.0),
                image=person_crop(vtest_path), quality=0.9)
    observation = stage.observe(good)
    assert observation is not None and observation.text
    assert store.stats()["observations"] == 1
    assert status.counters["descriptions"] == 1
