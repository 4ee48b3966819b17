"""The reference firmware's logic on its own (pure: bytes and times in, bytes out)."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from firmware_bridge.codec import FrameSplitter, decode_stream, encode_frame
from firmware_bridge.firmware import FirmwareCore, FirmwareSettings
from firmware_bridge.messages import (
    Ack,
    AckStatus,
    Fault,
    FaultCode,
    Heartbeat,
    Hello,
    HelloReply,
    Odometry,
    SetVelocity,
    Stop,
)


def messages(data: bytes) -> list[object]:
    return [item[0] for item in decode_stream(FrameSplitter(), data) if isinstance(item, tuple)]


def connected_core(**overrides: float) -> FirmwareCore:
    core = FirmwareCore(FirmwareSettings(**overrides))
    reply = messages(core.receive(encode_frame(Hello(1, 1), 1), now=0.0))
    assert isinstance(reply[0], HelloReply) and core.connected
    return core


def test_commands_before_the_handshake_are_rejected() -> None:
    core = FirmwareCore()
    out = messages(core.receive(encode_frame(SetVelocity(1.0, 0.0), 5), now=0.0))
    assert out == [Ack(5, AckStatus.REJECTED)] and not core.motors_running


def test_a_new_hello_stops_the_motors() -> None:
    core = connected_core()
    core.receive(encode_frame(SetVelocity(0.5, 0.0), 2), now=0.0)
    core.receive(encode_frame(Hello(1, 1), 3), now=0.1)
    assert core.connected and not core.motors_running


def test_speeds_are_clamped_and_non_finite_refused() -> None:
    core = connected_core(max_speed_mps=1.0, max_turn_rps=2.0)
    core.receive(encode_frame(SetVelocity(5.0, -9.0), 2), now=0.0)
    assert (core.v, core.w) == (1.0, -2.0)
    out = messages(core.receive(encode_frame(SetVelocity(float("nan"), 0.0), 3), now=0.0))
    assert out == [Ack(3, AckStatus.BAD_BODY)] and core.v == 1.0


def test_watchdog_stops_reports_and_ends_the_session() -> None:
    core = connected_core(watchdog_s=0.5)
    core.receive(encode_frame(SetVelocity(0.5, 0.0), 2), now=0.0)
    core.tick(0.49)
    assert core.motors_running
    out = messages(core.tick(0.51))
    assert Fault(FaultCode.WATCHDOG, "no heartbeat: motors stopped") in out
    assert not core.motors_running and not core.connected and core.watchdog_trips == 1
    assert core.last_motor_stop_t == 0.51


def test_odometry_integrates_the_commanded_motion() -> None:
    core = connected_core(watchdog_s=10.0)
    core.receive(encode_frame(SetVelocity(1.0, 0.0), 2), now=0.0)
    for step in range(1, 101):
        core.tick(step * 0.01)
    assert core.pose[0] == pytest.approx(0.99, abs=0.02) and core.pose[1] == pytest.approx(0.0)
    odometry = [m for m in messages(core.tick(1.1)) if isinstance(m, Odometry)]
    assert odometry and odometry[-1].v == pytest.approx(1.0)


HOST_EVENTS = st.lists(
    st.one_of(
        st.tuples(st.just("velocity"), st.floats(-2, 2), st.floats(-5, 5)),
        st.tuples(st.just("heartbeat")),
        st.tuples(st.just("stop")),
        st.tuples(st.just("hello")),
        st.tuples(st.just("garbage"), st.binary(max_size=64)),
        st.tuples(st.just("wait"), st.floats(0.0, 0.3)),
    ),
    max_size=60,
)


def host_bytes(event: tuple, seq: int) -> bytes:
    kind = event[0]
    if kind == "velocity":
        return encode_frame(SetVelocity(event[1], event[2]), seq)
    if kind == "garbage":
        return event[1]
    message = {"heartbeat": Heartbeat(), "stop": Stop(), "hello": Hello(1, 1)}[kind]
    return encode_frame(message, seq)


@settings(max_examples=150, deadline=None)
@given(HOST_EVENTS)
def test_motors_never_outlive_host_silence(events: list[tuple]) -> None:
    """Whatever the host sent, once it has been silent for longer than the watchdog time the
    motors are stopped, and the firmware never raised."""
    watchdog = 0.5
    core = FirmwareCore(FirmwareSettings(watchdog_s=watchdog))
    now, seq = 0.0, 0
    for event in events:
        seq += 1
        if event[0] == "wait":
            now += event[1]
            core.tick(now)
            continue
        data = host_bytes(event, seq)
        core.receive(data, now)
        core.tick(now)
    core.tick(now + watchdog + 0.01)
    assert not core.motors_running
