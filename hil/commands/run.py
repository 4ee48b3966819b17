"""``tdsp hil run SCENARIO``: the swarm in the simulated world, evaluated; ``tdsp hil demo``."""

from __future__ import annotations

import argparse
from pathlib import Path

DEMO_SCENARIO = "six-people"


def register(subparsers: argparse._SubParsersAction) -> None:
    run = subparsers.add_parser("run", help="run real daemons in the simulated world and evaluate")
    run.add_argument("scenario", help="scenario name (tdsp hil scenarios) or TOML file")
    _run_options(run, default_out=None)
    run.set_defaults(func=run_command)
    demo = subparsers.add_parser(
        "demo",
        help=f"the main job: {DEMO_SCENARIO} with td-sp, metrics, the paper's queries, report",
    )
    _run_options(demo, default_out="out/demo")
    demo.set_defaults(func=demo_command, scenario=DEMO_SCENARIO)
    chaos = subparsers.add_parser(
        "chaos", help="the chaos scenario with a fixed set of faults; prints their table")
    chaos.add_argument("--out", default="out/chaos", help="output directory")
    chaos.add_argument("--detector", default="fp32", help="int8 (prepared), fp32 or a model path")
    chaos.add_argument("--no-progress", action="store_true", help="no progress bar")
    chaos.set_defaults(func=chaos_command)


def _run_options(parser: argparse.ArgumentParser, default_out: str | None) -> None:
    from hil.runner.methods import METHODS
    from robot_runtime.config.detector import DEFAULT_INPUT_SIZE, DEFAULT_MODEL

    parser.add_argument("--method", default="td-sp", choices=sorted(METHODS))
    parser.add_argument("--seed", type=int, help="world seed (default: the scenario's)")
    parser.add_argument(
        "--minutes", type=float, help="simulated duration (default: the scenario's)"
    )
    parser.add_argument("--robots", type=int, help="number of robots (default: the scenario's)")
    parser.add_argument("--detector", default=DEFAULT_MODEL,
                        help="int8 (prepared), fp32 or a model path (default: the daemon's)")
    parser.add_argument("--input-size", type=int, default=DEFAULT_INPUT_SIZE,
                        choices=(320, 480, 640), help="detector input [px] (default: the daemon's)")
    parser.add_argument(
        "--out", required=default_out is None, default=default_out, help="output directory"
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                        help="override a robot configuration key (repeatable), e.g. "
                        "clustering.hybrid_threshold=1.1")
    parser.add_argument("--fault", action="append", default=[], metavar="SPEC",
                        help="inject a fault (repeatable): kill:R@T, unplug:R@T+D, "
                        "stall:R@T+D, partition:R1,R2@T+D, clock:R@T=+S (simulated seconds); "
                        "see hil/runner/fault_spec.py")
    parser.add_argument("--clock-offset", type=float, default=0.0, metavar="S",
                        help="robot R's clock is R * S seconds ahead of robot 0's (e.g. 3600)")
    parser.add_argument("--clock-drift", type=float, default=0.0, metavar="PPM",
                        help="each robot's clock drift, + for odd robots, - for even [ppm]")


def _request(args: argparse.Namespace):  # noqa: ANN202
    from hil.runner.run import RunRequest

    return RunRequest(
        scenario=args.scenario,
        method=args.method,
        seed=args.seed,
        minutes=args.minutes,
        robots=args.robots,
        detector=args.detector,
        input_size=args.input_size,
        out=Path(args.out),
        progress=not args.no_progress,
        overrides=tuple(args.set),
        faults=tuple(args.fault),
        clock_offset_s=args.clock_offset,
        clock_drift_ppm=args.clock_drift,
    )


def run_command(args: argparse.Namespace) -> int:
    from hil.runner.evaluate import evaluate_run
    from hil.runner.report import print_summary, write_report
    from hil.runner.run import run_hil

    result = run_hil(_request(args))
    metrics = evaluate_run(result)
    write_report(result.out, [metrics])
    print_summary(metrics, result.out)
    return 0


def demo_command(args: argparse.Namespace) -> int:
    return run_command(args)


def chaos_command(args: argparse.Namespace) -> int:
    from hil.runner.chaos import fault_rows, format_table, run_chaos

    metrics = run_chaos(Path(args.out), args.detector, progress=not args.no_progress)
    print(format_table(metrics["faults"]))
    print(f"metrics: {Path(args.out) / 'metrics.json'}")
    return 0 if all(row[2] == "yes" for row in fault_rows(metrics["faults"])) else 1
