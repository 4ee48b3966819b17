"""``tdsp run --config FILE`` (the daemon) and ``tdsp status`` (its counters, over the socket)."""

from __future__ import annotations

import argparse
import json

from robot_runtime.config import load_config


def register(subparsers: argparse._SubParsersAction) -> None:
    run = subparsers.add_parser("run", help="run the robot daemon (systemd: Type=notify)")
    run.add_argument("--config", required=True, help="robot configuration (TOML)")
    run.set_defaults(func=run_daemon)
    status = subparsers.add_parser("status", help="a running daemon's counters and latencies")
    where = status.add_mutually_exclusive_group()
    where.add_argument("--socket", help="query socket path (default: from --config)")
    where.add_argument("--config", help="robot configuration, to find the socket")
    status.add_argument("--json", action="store_true", help="print JSON")
    status.set_defaults(func=show_status)


def run_daemon(args: argparse.Namespace) -> int:
    from robot_runtime.daemon.app import App

    return App(load_config(args.config)).run()


def show_status(args: argparse.Namespace) -> int:
    from robot_runtime.config import DaemonConfig
    from robot_runtime.daemon.components import query_socket_path
    from robot_runtime.query.client import QueryClient

    config = load_config(args.config) if args.config else DaemonConfig()
    path = args.socket or query_socket_path(config)
    with QueryClient(path) as client:
        stats = client.call("stats")
    if args.json:
        print(json.dumps(stats, indent=2, sort_keys=True))
        return 0
    print(format_status(stats))
    return 0


def format_status(stats: dict) -> str:
    daemon = stats.get("daemon", {})
    counters = daemon.get("counters", {})
    lines = [f"robot {daemon.get('robot', '?')}: rss {daemon.get('rss_bytes', 0) / 2**20:.0f} MiB"]
    for key in ("frames", "frames_processed", "detections", "descriptions", "describer_fallbacks",
                "crops_rejected", "remote_observations", "remote_merges",
                "remote_kept_apart"):
        lines.append(f"  {key:22s} {counters.get(key, 0)}")
    camera = daemon.get("camera", {})
    if camera:
        lines.append("  camera                 " + ", ".join(f"{k}={v}" for k, v in camera.items()))
    perception = daemon.get("perception", {})
    if perception:
        started = perception.get("tracker", {}).get("started", 0)
        lines.append(f"  tracks                 {perception.get('tracks_live', 0)} live, "
                     f"{started} started")
    clustering = daemon.get("clustering", {})
    if clustering:
        lines.append(f"  clusters (in memory)   {clustering.get('clusters', 0)}")
    store = {k: v for k, v in stats.items() if k != "daemon"}
    lines.append("  store                  " + ", ".join(f"{k}={v}" for k, v in store.items()))
    base = daemon.get("base", {})
    if base:
        lines.append(f"  base link              {base.get('state')} ({base.get('name')})")
    exchange = daemon.get("exchange")
    if exchange:
        lines.append(f"  swarm                  sent {exchange['bytes_sent']} B, received "
                     f"{exchange['bytes_received']} B, dropped {exchange['dropped']}")
    lines.append("  latency (p50/p95 ms)")
    for stage, lat in daemon.get("latency", {}).items():
        if lat.get("n"):
            lines.append(f"    {stage:10s} {lat['p50_ms']:8.2f} {lat['p95_ms']:8.2f}")
    return "\n".join(lines)
