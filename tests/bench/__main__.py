"""Run every benchmark module and print one table: ``python -m tests.bench [AREA ...]``."""

from __future__ import annotations

import argparse
import importlib
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")


def main(argv: list[str]) -> int:
    here = Path(__file__).parent
    known = sorted(p.stem.removeprefix("bench_") for p in here.glob("bench_*.py"))
    parser = argparse.ArgumentParser(prog="python -m tests.bench", description=__doc__)
    parser.add_argument("areas", nargs="*", metavar="AREA",
                        help=f"benchmarks to run (default: all): {', '.join(known)}")
    areas = parser.parse_args(argv).areas or known
    unknown = sorted(set(areas) - set(known))
    if unknown:
        parser.error(f"unknown area {', '.join(unknown)}; choose from {', '.join(known)}")
    rows: list[tuple[str, str, str, str, str]] = []
    failed = []
    for area in areas:
        start = time.perf_counter()
        try:
            module = importlib.import_module(f"tests.bench.bench_{area}")
            for name, value, unit, goal in module.run():
                rows.append((area, name, f"{value:.4g}", unit, goal))
        except Exception as error:  # a broken benchmark must not hide the others
            failed.append(f"{area}: {type(error).__name__}: {error}")
        print(f"[bench] {area} done in {time.perf_counter() - start:.1f} s", file=sys.stderr)
    widths = [max(len(r[i]) for r in rows + [("area", "benchmark", "value", "unit", "goal")])
              for i in range(5)]
    header = ("area", "benchmark", "value", "unit", "goal")
    for row in [header, tuple("-" * w for w in widths), *rows]:
        print("  ".join(cell.ljust(w) for cell, w in zip(row, widths, strict=True)))
    for line in failed:
        print(f"FAILED {line}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
