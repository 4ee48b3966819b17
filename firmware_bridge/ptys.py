"""A simulated serial device: the reference firmware behind a pseudo-terminal at a stable path.

The host opens ``path`` (a symlink to the pty slave, like a udev ``/dev/tdsp-base`` link) with
the real serial code (``pty://PATH`` or ``serial://PATH``). :meth:`PtyFirmware.unplug` closes the
pty and removes the link, as when a USB cable is pulled; :meth:`PtyFirmware.replug` makes a new
pty at the same path. The firmware core (the microcontroller) keeps running meanwhile.
"""

from __future__ import annotations

import os
import time
import tty
from collections.abc import Callable
from pathlib import Path

from firmware_bridge.firmware import FirmwareCore, FirmwareRunner


class PtyFirmware:
    """The reference firmware on the master side of a pty whose slave is linked at ``path``.

    Args:
        path: Where the device appears (a symlink is created or replaced there).
        core: The firmware logic; a default :class:`FirmwareCore` when ``None``.
        clock: Monotonic time [s]; ``time.monotonic`` when ``None``.
        bytes_per_s: Emulated line throughput passed to the runner; ``None``: unlimited.
    """

    def __init__(
        self,
        path: str | Path,
        core: FirmwareCore | None = None,
        clock: Callable[[], float] | None = None,
        bytes_per_s: float | None = None,
    ) -> None:
        self.path = Path(path)
        self.core = core or FirmwareCore()
        self._clock = clock or time.monotonic
        self._master: int | None = None
        self._slave: int | None = None
        self.runner = FirmwareRunner(self.core, self._clock, bytes_per_s=bytes_per_s).start()

    def __enter__(self) -> PtyFirmware:
        return self.plug()

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Unplug and stop the firmware thread for good."""
        self.unplug()
        self.runner.stop()

    @property
    def slave_name(self) -> str | None:
        return os.ttyname(self._slave) if self._slave is not None else None

    def plug(self) -> PtyFirmware:
        """Create the pty, link it at ``path`` and start the firmware on it."""
        master, slave = os.openpty()
        tty.setraw(slave)  # no echo, no line editing: a byte pipe like a UART
        self._master, self._slave = master, slave
        tmp = self.path.with_name(self.path.name + ".new")
        tmp.unlink(missing_ok=True)
        tmp.symlink_to(os.ttyname(slave))
        tmp.replace(self.path)
        self.runner.attach(master)
        return self

    def unplug(self) -> None:
        """Stop the firmware's I/O, close both pty ends and remove the device path."""
        self.runner.attach(None)
        self.path.unlink(missing_ok=True)
        for fd in (self._master, self._slave):
            if fd is not None:
                os.close(fd)
        self._master = self._slave = None

    def replug(self) -> PtyFirmware:
        """The cable goes back in: a new pty at the same path, the same firmware core."""
        return self.plug()


def main(argv: list[str] | None = None) -> int:
    """``python -m firmware_bridge.ptys PATH``: serve the reference firmware at PATH until ^C."""
    import argparse
    import logging

    from firmware_bridge.firmware import FirmwareSettings

    parser = argparse.ArgumentParser(description=main.__doc__)
    parser.add_argument("path", help="where the device appears, e.g. /tmp/tdsp-base")
    parser.add_argument("--watchdog", type=float, default=0.5, help="watchdog time [s]")
    parser.add_argument("--baud", type=int, default=0, help="emulated line rate (0: unlimited)")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO)
    core = FirmwareCore(FirmwareSettings(watchdog_s=args.watchdog))
    bytes_per_s = args.baud / 10 if args.baud else None
    with PtyFirmware(args.path, core=core, bytes_per_s=bytes_per_s) as device:
        print(f"reference firmware at {device.path} -> {device.slave_name}; ^C to stop", flush=True)
        try:
            while True:
                time.sleep(1.0)
        except KeyboardInterrupt:
            pass
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
