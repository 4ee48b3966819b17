"""``tdsp store stats|check --db FILE``: inspect a robot's cluster store without writing to it."""

from __future__ import annotations

import argparse
import json


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("store", help="inspect a cluster store file (read-only)")
    actions = parser.add_subparsers(dest="store_command", metavar="ACTION", required=True)
    stats = actions.add_parser("stats", help="counts and sizes of a store")
    stats.add_argument("--db", required=True, help="store file (opened read-only)")
    stats.add_argument("--json", action="store_true", help="print JSON")
    stats.set_defaults(func=run_stats)
    check = actions.add_parser(
        "check", help="SQLite integrity and the store's own invariants (reads the whole file)"
    )
    check.add_argument("--db", required=True, help="store file (opened read-only)")
    check.set_defaults(func=run_check)


def run_stats(args: argparse.Namespace) -> int:
    from storage.reader import StoreReader

    with StoreReader.open_readonly(args.db) as store:
        stats = store.stats()
        stats["origins"] = len(store.version_vector())
    if args.json:
        print(json.dumps(stats, indent=2, sort_keys=True))
    else:
        width = max(len(key) for key in stats)
        for key, value in stats.items():
            print(f"{key.ljust(width)}  {value:,}")
    return 0


def run_check(args: argparse.Namespace) -> int:
    from storage.reader import StoreReader

    with StoreReader.open_readonly(args.db) as store:
        problems = store.integrity_errors()
    for problem in problems:
        print(problem)
    print(f"{args.db}: {'ok' if not problems else f'{len(problems)} problem(s)'}")
    return 0 if not problems else 1
