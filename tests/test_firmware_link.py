"""The host link against the reference firmware over real pseudo-terminals.

Each test plugs a :class:`PtyFirmware` at a symlink path (like a udev name) and opens the real
link on ``pty://PATH``; unplugging closes the pty and removes the path, replugging makes a new pty
there.
"""

from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
import serial
from cobs import cobs

from firmware_bridge.codec import (
    FrameSplitter,
    crc16,
    decode_stream,
    encode_frame,
    encode_payload,
)
from firmware_bridge.firmware import FirmwareCore, FirmwareSettings
from firmware_bridge.link import LinkSettings, LinkState, SerialBaseLink
from firmware_bridge.messages import (
    Ack,
    AckStatus,
    Battery,
    Fault,
    FaultCode,
    Hello,
    HelloReply,
    Odometry,
    SetVelocity,
    Stop,
)
from firmware_bridge.ptys import PtyFirmware
from firmware_bridge.urls import open_base_link, serial_port_opener
from tdsp_core.errors import LinkError
from tests.support.polling import wait_for

BAD_CRC_ODOMETRY = encode_payload(Odometry(1, 2, 3, 4, 5), 9)[:-1] + b"\x01"
FAST = LinkSettings(reconnect_min_s=0.02, reconnect_max_s=0.2, command_timeout_s=0.3)


@pytest.fixture
def device(tmp_path: Path) -> Iterator[PtyFirmware]:
    with PtyFirmware(tmp_path / "tdsp-base") as firmware:
        yield firmware


@pytest.fixture
def link(device: PtyFirmware) -> Iterator[SerialBaseLink]:
    base = open_base_link(f"pty://{device.path}?baud=115200", FAST)
    assert isinstance(base, SerialBaseLink)
    yield base
    base.close()


def test_handshake_command_and_telemetry(device: PtyFirmware, link: SerialBaseLink) -> None:
    assert link.wait_connected(5.0)
    assert link.firmware is not None and link.firmware.watchdog_s == pytest.approx(0.5)
    assert link.send(SetVelocity(0.3, -0.2))
    assert device.core.v == pytest.approx(0.3) and device.core.w == pytest.approx(-0.2)
    assert wait_for(lambda: Odometry in link.latest and Battery in link.latest)
    assert wait_for(lambda: link.latest[Odometry].x > 0.0)  # the simulated base moves
    assert link.send(Stop())
    assert not device.core.motors_running
    assert link.counters["commands_acked"] == 2


def test_close_stops_the_motors(device: PtyFirmware, link: SerialBaseLink) -> None:
    assert link.wait_connected(5.0) and link.send(SetVelocity(0.5, 0.0))
    link.close()
    assert not device.core.motors_running
    assert device.core.watchdog_trips == 0


def test_version_mismatch_is_a_clear_error(tmp_path: Path) -> None:
    core = FirmwareCore(FirmwareSettings(version=2))
    with PtyFirmware(tmp_path / "base", core=core) as device:
        link = open_base_link(f"pty://{device.path}", FAST)
        try:
            with pytest.raises(LinkError, match="firmware speaks protocol version 2.*speaks 1"):
                link.wait_connected(5.0)
            assert link.send(SetVelocity(0.3, 0.0)) is False
            assert not device.core.motors_running
            assert link.counters["version_mismatches"] >= 1
        finally:
            link.close()


def test_heartbeat_keeps_flowing_while_the_caller_is_busy(tmp_path: Path) -> None:
    # Watchdog 1 s with a 0.1 s heartbeat: margin for a loaded machine, still shorter than the
    # 1.5 s the caller hogs the interpreter for.
    core = FirmwareCore(FirmwareSettings(watchdog_s=1.0))
    with PtyFirmware(tmp_path / "base", core=core) as device:
        link = open_base_link(f"pty://{device.path}", FAST)
        try:
            assert link.wait_connected(5.0) and link.send(SetVelocity(0.2, 0.0))
            end = time.monotonic() + 1.5
            total = 0
            while time.monotonic() < end:  # "perception" busy in pure Python, no sleeping
                total += sum(i * i for i in range(1000))
            assert device.core.motors_running
            assert device.core.watchdog_trips == 0
            assert link.counters["heartbeats_sent"] >= 5
        finally:
            link.close()


def test_heartbeat_loss_stops_the_motors(device: PtyFirmware) -> None:
    """A host that commands motion and then goes silent: the firmware stops on its own."""
    port = serial.Serial(str(device.path), timeout=0.05)
    try:
        port.write(encode_frame(Hello(1, 1), 1) + encode_frame(SetVelocity(0.4, 0.0), 2))
        assert wait_for(lambda: device.core.motors_running, 2.0)
        started = time.monotonic()
        assert wait_for(lambda: not device.core.motors_running, 3.0)
        assert time.monotonic() - started >= 0.4  # not before the 0.5 s watchdog (minus poll)
        assert device.core.watchdog_trips == 1
        received = _read_messages(port, 0.3)
        assert any(isinstance(m, Fault) and m.code == FaultCode.WATCHDOG for m in received)
    finally:
        port.close()


def _read_messages(port: serial.Serial, duration_s: float) -> list[object]:
    splitter = FrameSplitter()
    messages: list[object] = []
    end = time.monotonic() + duration_s
    while time.monotonic() < end:
        for item in decode_stream(splitter, port.read(4096)):
            if isinstance(item, tuple):
                messages.append(item[0])
    return messages


def test_firmware_counts_and_answers_bad_host_frames(device: PtyFirmware) -> None:
    port = serial.Serial(str(device.path), timeout=0.05)
    try:
        port.write(encode_frame(Hello(1, 1), 1))
        good = encode_frame(SetVelocity(0.1, 0.0), 2)
        crc_broken = bytes([good[0], good[1] ^ 0xFF]) + good[2:]
        port.write(crc_broken + b"\x01\x01\x00" + b"\x05" * 600 + b"\x00")
        port.write(encode_frame(Odometry(0, 0, 0, 0, 0), 3))  # a base-to-host type: unknown here
        head = bytes([1, 0x55, 4, 0])  # version 1, type 0x55, seq 4
        port.write(cobs.encode(head + crc16(head).to_bytes(2, "little")) + b"\x00")
        messages = _read_messages(port, 0.4)
        assert HelloReply(1, device.core.settings.capabilities, 0.5) in messages
        assert Ack(3, AckStatus.UNKNOWN_TYPE) in messages
        assert Ack(4, AckStatus.UNKNOWN_TYPE) in messages
        counters = device.core.counters
        assert counters["bad_crc"] == 1 and counters["bad_oversized"] == 1
        assert counters["bad_unknown_type"] == 1
        assert counters["bad_truncated"] + counters["bad_cobs"] >= 1
        assert not device.core.motors_running  # nothing bad got applied
    finally:
        port.close()


@pytest.mark.parametrize(
    ("junk", "counter"),
    [
        (b"\x03\x01\x02\x00", "bad_truncated"),
        (cobs.encode(BAD_CRC_ODOMETRY) + b"\x00", "bad_crc"),
        (b"\x11" * 700 + b"\x00", "bad_oversized"),
        (encode_frame(SetVelocity(1, 1), 4), "unexpected_messages"),
    ],
)
def test_link_counts_bad_firmware_frames_and_stays_up(
    device: PtyFirmware, link: SerialBaseLink, junk: bytes, counter: str
) -> None:
    assert link.wait_connected(5.0)
    device.runner.inject(junk)
    assert wait_for(lambda: link.counters[counter] >= 1, 3.0)
    assert link.state == LinkState.CONNECTED
    assert link.send(SetVelocity(0.1, 0.0))


def test_unplug_and_replug(device: PtyFirmware, link: SerialBaseLink) -> None:
    assert link.wait_connected(5.0) and link.send(SetVelocity(0.3, 0.1))
    commands_before = device.core.counters["SetVelocity"]
    device.unplug()
    assert wait_for(lambda: link.state != LinkState.CONNECTED, 3.0)
    dropped = link.counters["commands_dropped_disconnected"]
    assert link.send(SetVelocity(0.5, 0.0)) is False  # not queued, refused at once
    assert link.counters["commands_dropped_disconnected"] == dropped + 1
    assert wait_for(lambda: not device.core.motors_running, 3.0)  # the watchdog stopped them
    assert device.core.watchdog_trips == 1
    time.sleep(0.3)  # a few failed reopen attempts while the device is absent
    assert link.counters["open_failures"] >= 1
    device.replug()
    assert link.wait_connected(5.0)
    assert link.counters["connects"] == 2
    assert device.core.counters["SetVelocity"] == commands_before  # nothing replayed
    assert not device.core.motors_running
    assert link.send(SetVelocity(0.2, 0.0)) and device.core.v == pytest.approx(0.2)


class VanishingPort:
    """A real pyserial port whose device is unplugged just before the next write reaches it,
    once armed (not at a write count: under load a command's retry is a write too)."""

    def __init__(self, port: serial.Serial, device: PtyFirmware) -> None:
        self._port, self._device, self.armed = port, device, False

    def write(self, data: bytes) -> int | None:
        if self.armed:
            self.armed = False
            self._device.unplug()
        return self._port.write(data)

    def read(self, size: int = 1) -> bytes:
        return self._port.read(size)

    @property
    def in_waiting(self) -> int:
        return self._port.in_waiting

    def close(self) -> None:
        self._port.close()


def test_port_vanishes_mid_write(device: PtyFirmware) -> None:
    opened: list[VanishingPort] = []

    def open_port() -> VanishingPort:
        port = serial_port_opener(str(device.path), 115200, 0.02)()
        opened.append(VanishingPort(port, device))
        return opened[-1]

    settings = LinkSettings(reconnect_min_s=0.02, reconnect_max_s=0.2, heartbeat_period_s=5.0)
    link = SerialBaseLink(open_port, settings, name="vanishing").start()
    try:
        assert link.wait_connected(5.0)
        assert link.send(SetVelocity(0.3, 0.0)) and link.send(SetVelocity(0.3, 0.1))
        opened[0].armed = True  # the next write (this command's frame) meets no device
        assert link.send(SetVelocity(0.4, 0.0)) is False
        # The kernel may accept that last write into the dying pty or fail it (EIO): either way
        # the command is reported failed and counted, and nothing raises.
        counters = link.counters
        assert counters["write_errors"] + counters["commands_lost_disconnect"] >= 1, counters
        assert wait_for(lambda: not device.core.motors_running, 3.0)
        device.replug()
        assert link.wait_connected(5.0)
        assert link.send(Stop())
    finally:
        link.close()


def test_unacknowledged_commands_are_retried_then_fail(device: PtyFirmware) -> None:
    link = open_base_link(f"pty://{device.path}", FAST)
    try:
        assert link.wait_connected(5.0)
        device.runner.attach(None)  # the firmware goes deaf, the port stays
        assert link.send(SetVelocity(0.1, 0.0)) is False
        assert link.counters["command_retries"] == FAST.command_retries
        assert link.counters["command_timeouts"] == 1
    finally:
        link.close()


def test_link_recovers_the_session_after_a_watchdog_stop(device: PtyFirmware) -> None:
    """A host whose heartbeat is too slow (0.7 s > 0.5 s watchdog): motors stop, FAULT arrives,
    the link handshakes again on the same port and commands work once more."""
    settings = LinkSettings(heartbeat_period_s=0.7, reconnect_min_s=0.02, reconnect_max_s=0.2)
    link = open_base_link(f"pty://{device.path}", settings)
    try:
        assert link.wait_connected(5.0) and link.send(SetVelocity(0.3, 0.0))
        assert wait_for(lambda: device.core.watchdog_trips >= 1 and not device.core.motors_running)
        assert wait_for(lambda: link.counters["fault_watchdog"] >= 1)
        assert wait_for(lambda: link.counters["rehandshakes"] >= 1)
        assert wait_for(lambda: link.send(SetVelocity(0.1, 0.0)), 3.0)
        assert link.counters["connects"] == 1  # the port was never reopened
    finally:
        link.close()


HOST_SCRIPT = """
import sys, time
from firmware_bridge.messages import SetVelocity
from firmware_bridge.urls import open_base_link
link = open_base_link(sys.argv[1])
assert link.wait_connected(10.0)
assert link.send(SetVelocity(0.3, 0.0))
print("moving", flush=True)
while True:
    if link.counters["rehandshakes"] and link.send(SetVelocity(0.1, 0.0)):
        print("recovered", flush=True)
        time.sleep(30)
    time.sleep(0.05)
"""


def test_a_frozen_host_process_loses_the_base(device: PtyFirmware) -> None:
    """The real link in a host process frozen by SIGSTOP: no heartbeat, the motors stop; after
    SIGCONT it handshakes again and drives."""
    host = subprocess.Popen(
        [sys.executable, "-c", HOST_SCRIPT, f"pty://{device.path}"],
        stdout=subprocess.PIPE,
        text=True,
        cwd=Path(__file__).resolve().parents[1],
    )
    try:
        assert host.stdout is not None and host.stdout.readline().strip() == "moving"
        assert device.core.motors_running
        os.kill(host.pid, signal.SIGSTOP)
        assert wait_for(lambda: not device.core.motors_running, 5.0)
        assert device.core.watchdog_trips == 1
        os.kill(host.pid, signal.SIGCONT)
        assert host.stdout.readline().strip() == "recovered"
        assert device.core.v == pytest.approx(0.1)
    finally:
        host.kill()
        host.wait(timeout=5)


def test_tdsp_base_probe(
    device: PtyFirmware, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from robot_runtime.cli import main

    assert main(["base", "probe", "--url", f"pty://{device.path}", "--seconds", "0.3"]) == 0
    out = capsys.readouterr().out
    assert "protocol 1, capabilities 0x1F, watchdog 500 ms" in out and "Odometry x" in out
    absent = ["--url", f"pty://{tmp_path}/absent", "--seconds", "0", "--timeout", "0.3"]
    assert main(["base", "probe", *absent]) == 1
    assert "no handshake within 0.3 s" in capsys.readouterr().err


def test_a_silent_device_is_retried_with_backoff(device: PtyFirmware) -> None:
    device.runner.attach(None)  # the device node exists, nothing answers HELLO
    settings = LinkSettings(handshake_timeout_s=0.1, reconnect_min_s=0.02, reconnect_max_s=0.1)
    link = open_base_link(f"pty://{device.path}", settings)
    try:
        assert not link.wait_connected(0.8)  # type: ignore[attr-defined]
        assert link.counters["handshake_timeouts"] >= 2  # type: ignore[attr-defined]
        assert link.send(SetVelocity(0.3, 0.0)) is False
    finally:
        link.close()


def test_a_flood_of_garbage_is_survived(device: PtyFirmware, link: SerialBaseLink) -> None:
    assert link.wait_connected(5.0)
    noise = random.Random(4).randbytes(200_000)
    device.runner.inject(noise)
    assert wait_for(lambda: link.counters["bytes_in"] >= 200_000, 10.0)
    bad = sum(count for name, count in link.counters.items() if name.startswith("bad_"))
    assert bad > 100
    assert link.state == LinkState.CONNECTED and link.send(SetVelocity(0.1, 0.0))
    assert len(link._splitter._buffer) < 256
