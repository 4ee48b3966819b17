"""``tdsp hil ...``: the harness's command group, plugged into ``tdsp`` by entry point.

Each module in ``HIL_COMMAND_MODULES`` exposes ``register(subparsers)`` like the robot's own
command modules (see :mod:`robot_runtime.cli`).
"""

from __future__ import annotations

import argparse
import importlib

HIL_COMMAND_MODULES: tuple[str, ...] = (
    "hil.commands.world", "hil.commands.run", "hil.commands.render", "hil.commands.experiment")


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add ``tdsp hil ...`` and ``tdsp eval ...`` (evaluation against the harness's labels)."""
    importlib.import_module("hil.commands.evaluate").register(subparsers)
    parser = subparsers.add_parser(
        "hil", help="hardware-in-the-loop harness: simulated world, camera, firmware and radio"
    )
    hil_subparsers = parser.add_subparsers(dest="hil_command", metavar="HIL_COMMAND")
    for name in HIL_COMMAND_MODULES:
        importlib.import_module(name).register(hil_subparsers)

    def show_help(_: argparse.Namespace) -> int:
        parser.print_help()
        return 2

    parser.set_defaults(func=show_help)
