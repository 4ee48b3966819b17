"""systemd's notification protocol (``sd_notify``), spoken directly over ``$NOTIFY_SOCKET``.

The protocol is one datagram of ``KEY=VALUE`` lines to a Unix socket (an abstract one when the
path starts with ``@``). Outside systemd (no ``$NOTIFY_SOCKET``) every call is a no-op.
"""

from __future__ import annotations

import logging
import os
import socket

logger = logging.getLogger(__name__)


class SystemdNotifier:
    def __init__(self, address: str | None = None) -> None:
        address = address if address is not None else os.environ.get("NOTIFY_SOCKET", "")
        if address.startswith("@"):
            address = "\0" + address[1:]
        self._address = address or None
        self.failures = 0  # notifications that could not be sent
        self._failing = False

    @property
    def enabled(self) -> bool:
        return self._address is not None

    def notify(self, state: str) -> bool:
        """Send ``state`` (e.g. ``"READY=1"``); False when not under systemd or on failure.

        Never blocks: a receiver that does not read (its queue holds ``net.unix.max_dgram_qlen``
        datagrams, 10 by default) must not stall the loop that pings, nor the daemon's stop.
        Failures are counted and logged once until a send succeeds again.
        """
        if self._address is None:
            return False
        try:
            with socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM) as sock:
                sock.setblocking(False)
                sock.connect(self._address)
                sock.send(state.encode())
        except OSError as error:
            self.failures += 1
            if not self._failing:
                logger.warning("sd_notify %r failed: %s", state, error)
            self._failing = True
            return False
        self._failing = False
        return True

    def ready(self) -> bool:
        return self.notify("READY=1")

    def watchdog(self) -> bool:
        return self.notify("WATCHDOG=1")

    def stopping(self) -> bool:
        return self.notify("STOPPING=1")

    def status(self, text: str) -> bool:
        return self.notify(f"STATUS={text}")


def watchdog_period_s() -> float | None:
    """Half of ``$WATCHDOG_USEC`` (systemd's advice), or None when no watchdog is set."""
    usec = os.environ.get("WATCHDOG_USEC")
    if not usec or not usec.isdigit() or int(usec) == 0:
        return None
    return int(usec) / 2e6
