"""Firmware bridge benchmarks: codec rate, command round trip over a pty, watchdog stop time.

Numbers are wall-clock on whatever machine runs them (a shared 2-core box during development).
"""

from __future__ import annotations

import statistics
import tempfile
import time
from pathlib import Path

import serial

from firmware_bridge.codec import FrameSplitter, decode_stream, encode_frame
from firmware_bridge.link import LinkSettings
from firmware_bridge.messages import Heartbeat, Hello, Odometry, SetVelocity
from firmware_bridge.ptys import PtyFirmware
from firmware_bridge.urls import open_base_link

Row = tuple[str, float, str, str]


def codec_rates(count: int = 20_000) -> list[Row]:
    message = Odometry(1.0, 2.0, 0.5, 0.3, 0.1)
    start = time.perf_counter()
    frames = [encode_frame(message, seq) for seq in range(count)]
    encode_s = time.perf_counter() - start
    stream = b"".join(frames)
    splitter = FrameSplitter()
    start = time.perf_counter()
    decoded = 0
    for offset in range(0, len(stream), 4096):
        decoded += len(decode_stream(splitter, stream[offset : offset + 4096]))
    decode_s = time.perf_counter() - start
    assert decoded == count
    return [
        ("codec encode ODOMETRY", count / encode_s, "frames/s", ">= 20000"),
        ("codec decode ODOMETRY (4 KiB reads)", count / decode_s, "frames/s", ">= 20000"),
    ]


def command_round_trip(directory: Path, count: int = 200) -> list[Row]:
    with PtyFirmware(directory / "base") as device:
        link = open_base_link(f"pty://{device.path}", LinkSettings())
        try:
            if not link.wait_connected(10.0):  # type: ignore[attr-defined]
                raise RuntimeError("the link did not connect")
            times = []
            for index in range(count):
                start = time.perf_counter()
                if not link.send(SetVelocity(0.1 + (index % 2) * 0.1, 0.0)):
                    raise RuntimeError("a command was not acknowledged")
                times.append(time.perf_counter() - start)
        finally:
            link.close()
    times.sort()
    return [
        ("command round trip p50 (pty)", 1000 * statistics.median(times), "ms", "<= 5"),
        ("command round trip p95 (pty)", 1000 * times[int(0.95 * len(times))], "ms", "<= 20"),
    ]


def heartbeat_to_stop(directory: Path, trials: int = 3) -> list[Row]:
    delays = []
    with PtyFirmware(directory / "wd") as device:
        port = serial.Serial(str(device.path), timeout=0.01)
        try:
            for trial in range(trials):
                port.write(encode_frame(Hello(1, 1), 1) + encode_frame(SetVelocity(0.3, 0), 2))
                last = time.monotonic()
                for _ in range(3):  # a few heartbeats, then silence
                    time.sleep(0.1)
                    port.write(encode_frame(Heartbeat(), 3))
                    last = time.monotonic()
                while device.core.motors_running and time.monotonic() - last < 3.0:
                    port.read(4096)
                    time.sleep(0.002)
                stopped = device.core.last_motor_stop_t
                if stopped is None or device.core.motors_running:
                    raise RuntimeError(f"trial {trial}: motors did not stop")
                delays.append(stopped - last)
        finally:
            port.close()
    watchdog_ms = 1000 * device.core.settings.watchdog_s
    return [
        ("last heartbeat -> motors stopped (max)", 1000 * max(delays), "ms",
         f"<= {watchdog_ms + 50:.0f} (watchdog {watchdog_ms:.0f})"),
    ]


def run() -> list[Row]:
    with tempfile.TemporaryDirectory() as tmp:
        directory = Path(tmp)
        return codec_rates() + command_round_trip(directory) + heartbeat_to_stop(directory)


if __name__ == "__main__":
    for row in run():
        print(row)
