"""Fuzz every target for a bounded time and print one table: ``python -m tests.fuzz``.

``python -m tests.fuzz [--seconds S] [TARGET ...]``: each target runs in its own process
(:mod:`tests.fuzz.worker`) for ``S`` seconds (default 40), on a corpus kept in
``.cache/fuzz/<target>`` and started from the target's valid seeds. A crash or hang restarts the
worker for the time left; every finding is copied to ``tests/fuzz/regressions/<target>/`` so that
``tests/test_fuzz_targets.py`` replays it from then on. Exit status 1 when anything was found.
"""

from __future__ import annotations

import argparse
import hashlib
import re
import shutil
import subprocess
import sys
import time

from tests.fuzz.targets import REGRESSIONS, ROOT, TARGETS

CACHE = ROOT / ".cache" / "fuzz"
MAX_RESTARTS = 20


def fuzz_target(name: str, seconds: int) -> dict[str, object]:
    corpus, out = CACHE / name / "corpus", CACHE / name / "findings"
    corpus.mkdir(parents=True, exist_ok=True)
    shutil.rmtree(out, ignore_errors=True)
    out.mkdir(parents=True)
    for seed in TARGETS[name].seeds():
        (corpus / f"seed-{hashlib.sha1(seed).hexdigest()[:16]}").write_bytes(seed)
    executions, coverage, engine = 0, 0, "atheris"
    started = time.monotonic()
    for _ in range(MAX_RESTARTS):
        left = round(seconds - (time.monotonic() - started))
        if left < 1:
            break
        run = subprocess.run(
            [sys.executable, "-m", "tests.fuzz.worker", name, str(left), str(corpus), str(out)],
            cwd=ROOT, capture_output=True, text=True, timeout=left + 120,
        )
        log = run.stdout + run.stderr
        executions += sum(int(n) for n in re.findall(r"number_of_executed_units: (\d+)", log))
        coverage = max([coverage, *(int(c) for c in re.findall(r"cov: (\d+)", log))])
        if "hypothesis fallback" in log:
            engine = "hypothesis"
        if run.returncode == 0:
            break
        if not any(out.iterdir()):  # died without an artifact: a harness failure, not a finding
            raise RuntimeError(f"fuzz worker {name} failed:\n{log[-3000:]}")
    elapsed = time.monotonic() - started
    findings = sorted(out.iterdir())
    if findings:
        (REGRESSIONS / name).mkdir(parents=True, exist_ok=True)
        for path in findings:
            shutil.copy(path, REGRESSIONS / name / path.name)
    return {
        "target": name, "engine": engine, "seconds": round(elapsed),
        "executions": executions, "exec/s": round(executions / max(elapsed, 1e-9)),
        "coverage": coverage, "corpus": len(list(corpus.iterdir())),
        "crashes": sum(p.name.startswith("crash-") for p in findings),
        "hangs": sum(p.name.startswith(("timeout-", "slow-unit-")) for p in findings),
        "other": sum(not p.name.startswith(("crash-", "timeout-", "slow-unit-"))
                     for p in findings),
    }


def print_table(rows: list[dict[str, object]]) -> None:
    columns = list(rows[0])
    widths = [max(len(c), *(len(str(r[c])) for r in rows)) for c in columns]
    print(" | ".join(c.ljust(w) for c, w in zip(columns, widths, strict=True)))
    print("-+-".join("-" * w for w in widths))
    for row in rows:
        print(" | ".join(str(row[c]).ljust(w) for c, w in zip(columns, widths, strict=True)))


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="python -m tests.fuzz")
    parser.add_argument("--seconds", type=int, default=40, help="per target [s]")
    parser.add_argument("targets", nargs="*", default=list(TARGETS))
    args = parser.parse_args(argv)
    rows = []
    for name in args.targets:
        print(f"[fuzz] {name}: {args.seconds} s", file=sys.stderr, flush=True)
        rows.append(fuzz_target(name, args.seconds))
    print_table(rows)
    found = sum(int(r["crashes"]) + int(r["hangs"]) + int(r["other"]) for r in rows)
    if found:
        print(f"{found} finding(s) copied to {REGRESSIONS.relative_to(ROOT)}/", file=sys.stderr)
    return 1 if found else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
