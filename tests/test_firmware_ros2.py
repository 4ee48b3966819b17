"""The ROS 2 base adapter over real rclpy on loopback, against a small test node."""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Iterator
from typing import Any

import pytest

from firmware_bridge.messages import Odometry, SetVelocity, Stop
from firmware_bridge.ros2_base import Ros2BaseLink, scan_to_proximity, yaw_from_quaternion
from firmware_bridge.urls import open_base_link, parse_base_url

DOMAIN = 71  # unique to this module: no cross-talk with other ROS tests


def test_yaw_from_quaternion() -> None:
    half = 0.6 / 2
    assert yaw_from_quaternion(0.0, 0.0, math.sin(half), math.cos(half)) == pytest.approx(0.6)
    assert yaw_from_quaternion(0.0, 0.0, 0.0, 1.0) == 0.0


def test_scan_reduced_to_nearest_per_sector() -> None:
    ranges = [5.0] * 360
    ranges[180] = 0.4  # straight ahead for a scan from -pi to pi
    ranges[10] = float("nan")
    proximity = scan_to_proximity(-math.pi, 2 * math.pi / 360, ranges, range_max=10.0)
    assert len(proximity.ranges) == 48
    nearest = min(proximity.ranges, key=lambda r: r.range_m)
    assert nearest.range_m == 0.4 and abs(nearest.bearing) < 2 * math.pi / 48


def test_url_options() -> None:
    url = parse_base_url("ros2://?cmd_vel=/hsrb/command_velocity&odom=/hsrb/odom&domain=3")
    assert url.options == {"cmd_vel": "/hsrb/command_velocity", "odom": "/hsrb/odom", "domain": "3"}


class FakeBaseNode:
    """A ROS base on the other side: records Twists, publishes Odometry."""

    def __init__(self) -> None:
        import rclpy
        from geometry_msgs.msg import Twist
        from nav_msgs.msg import Odometry as OdometryMsg
        from rclpy.executors import SingleThreadedExecutor

        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=DOMAIN)
        self.node = rclpy.create_node("fake_base", context=self.context)
        self.twists: list[tuple[float, float]] = []
        self.node.create_subscription(Twist, "cmd_vel", self._on_twist, 10)
        self.odom = self.node.create_publisher(OdometryMsg, "odom", 10)
        self._odometry_type = OdometryMsg
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self) -> None:
        try:
            self.executor.spin()
        except Exception:
            pass

    def _on_twist(self, message: Any) -> None:
        self.twists.append((message.linear.x, message.angular.z))

    def publish_odometry(self, x: float, y: float, yaw: float, v: float, w: float) -> None:
        message = self._odometry_type()
        message.pose.pose.position.x, message.pose.pose.position.y = x, y
        message.pose.pose.orientation.z = math.sin(yaw / 2)
        message.pose.pose.orientation.w = math.cos(yaw / 2)
        message.twist.twist.linear.x, message.twist.twist.angular.z = v, w
        self.odom.publish(message)

    def close(self) -> None:
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
        self.context.try_shutdown()


@pytest.fixture
def fake_base(monkeypatch: pytest.MonkeyPatch) -> Iterator[FakeBaseNode]:
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    base = FakeBaseNode()
    yield base
    base.close()


@pytest.mark.ros2
def test_twist_out_odometry_in_and_republish(fake_base: FakeBaseNode) -> None:
    link = open_base_link(f"ros2://?domain={DOMAIN}")
    assert isinstance(link, Ros2BaseLink)
    try:
        odometry: list[Odometry] = []
        deadline = time.monotonic() + 15.0
        while time.monotonic() < deadline and not (odometry and (0.4, 0.2) in fake_base.twists):
            assert link.send(SetVelocity(0.4, 0.2))
            fake_base.publish_odometry(1.0, 2.0, 0.5, 0.4, 0.2)
            odometry += [m for m in link.recv(0.1) if isinstance(m, Odometry)]
        assert (0.4, 0.2) in fake_base.twists
        assert odometry, "no Odometry came back"
        assert odometry[-1].x == pytest.approx(1.0) and odometry[-1].theta == pytest.approx(0.5)
        count = len(fake_base.twists)
        time.sleep(0.5)  # no send: the adapter keeps the last command flowing
        assert len(fake_base.twists) >= count + 2
        assert link.send(Stop())
        link.close()
        assert link.send(SetVelocity(1.0, 0.0)) is False
        assert wait_for_last(fake_base, (0.0, 0.0))
    finally:
        link.close()


def wait_for_last(base: FakeBaseNode, expected: tuple[float, float]) -> bool:
    deadline = time.monotonic() + 2.0
    while time.monotonic() < deadline:
        if base.twists and base.twists[-1] == expected:
            return True
        time.sleep(0.02)
    return False
