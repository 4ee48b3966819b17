"""``tdsp check-config FILE``: validate a robot configuration without starting anything."""

from __future__ import annotations

import argparse
import json

from robot_runtime.config import load_config


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "check-config", help="validate a robot configuration file without starting anything"
    )
    parser.add_argument("file", help="TOML configuration file")
    parser.add_argument("--print", action="store_true", help="print the effective configuration")
    parser.set_defaults(func=run_check_config)


def run_check_config(args: argparse.Namespace) -> int:
    config = load_config(args.file)
    if args.print:
        print(json.dumps(config.model_dump(mode="json"), indent=2))
    else:
        print(f"{args.file}: ok")
    return 0
