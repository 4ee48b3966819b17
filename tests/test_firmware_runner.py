"""The reference firmware's runner thread over a file descriptor (a pty master on the bench, a
socket here): what it may and may not touch once the cable is out."""

from __future__ import annotations

import os
import socket
import threading
import time
from typing import Any

import pytest

from firmware_bridge import firmware as firmware_module
from firmware_bridge.firmware import FirmwareCore, FirmwareRunner


def test_a_detached_descriptor_is_not_used_after_attach_returns(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """Unplugging is ``attach(None)`` then closing the descriptor; the closed number is free
    for the next file the process opens. The runner may be inside ``select`` on the old
    descriptor at that moment: when ``attach`` returned at once, its ``os.read`` then read the
    next file, a query client's socket in the daemon tests, and stole the reply."""
    old_host, old_device = socket.socketpair()
    old_host.sendall(b"\x00")  # the old descriptor is readable: the runner will read it
    inside, release = threading.Event(), threading.Event()
    real_select = firmware_module.select.select

    def slow_select(*args: Any) -> Any:
        if not inside.is_set():
            inside.set()
            release.wait(5.0)
        return real_select(*args)

    monkeypatch.setattr(firmware_module.select, "select", slow_select)
    runner = FirmwareRunner(FirmwareCore(), time.monotonic, fd=old_device.fileno()).start()
    try:
        assert inside.wait(5.0)
        threading.Timer(0.3, release.set).start()  # the runner wakes up after the unplug
        number = old_device.fileno()
        runner.attach(None)
        new_host, new_device = socket.socketpair()  # opened while the old number is taken
        old_device.close()
        os.dup2(new_device.fileno(), number)  # the freed number now names the new socket
        try:
            new_host.sendall(b"reply")
            release.wait(5.0)
            time.sleep(0.2)
            new_device.settimeout(1.0)
            assert new_device.recv(16) == b"reply"
        finally:
            os.close(number)
            new_host.close()
            new_device.close()
    finally:
        release.set()
        runner.stop()
        old_host.close()
