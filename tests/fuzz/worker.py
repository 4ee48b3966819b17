"""Fuzz one target for a bounded time: ``python -m tests.fuzz.worker NAME SECONDS CORPUS OUT``.

With atheris (coverage-guided, libFuzzer): the project's modules and ``tomllib`` are
instrumented; ``CORPUS`` is read and grown; a crash or a hang (an input running over
``HANG_S``) is written to ``OUT`` as ``crash-*`` / ``timeout-*`` and ends the process (the runner
restarts it for the time left). The last line on stdout is a JSON summary.

Without atheris (a machine where it does not install): hypothesis draws binary inputs, seeded
with the corpus, in batches until the time is up; a failing input is written to ``OUT`` too.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

HANG_S = 10  # an input taking longer than this is a hang [s]
INSTRUMENTED = ["firmware_bridge", "robot_runtime", "storage", "tests", "tomllib", "cobs", "json"]


def run_atheris(name: str, seconds: int, corpus: Path, out: Path) -> int:
    import atheris

    with atheris.instrument_imports(include=INSTRUMENTED):
        from tests.fuzz.targets import TARGETS
    target = TARGETS[name]
    for seed in target.seeds():  # warm up lazily built state before the clock starts
        target.check(seed)
    atheris.Setup(
        [sys.argv[0], str(corpus), f"-max_total_time={seconds}", f"-timeout={HANG_S}",
         f"-artifact_prefix={out}/", "-rss_limit_mb=3072", "-print_final_stats=1",
         "-max_len=8192"],
        target.check,
    )
    atheris.Fuzz()
    return 0


def run_hypothesis(name: str, seconds: int, corpus: Path, out: Path) -> int:
    import hashlib

    from hypothesis import HealthCheck, given, settings
    from hypothesis import strategies as st

    from tests.fuzz.targets import TARGETS

    target = TARGETS[name]
    seeds = [p.read_bytes() for p in sorted(corpus.glob("*"))] or target.seeds()
    executions = 0
    failing: list[bytes] = []

    def check(data: bytes) -> None:
        nonlocal executions
        executions += 1
        try:
            target.check(data)
        except BaseException:
            failing.append(data)
            raise

    strategy = st.one_of(st.binary(max_size=8192),
                         st.sampled_from(seeds).flatmap(
                             lambda s: st.binary(max_size=64).map(lambda tail: s + tail)),
                         st.sampled_from(seeds).map(bytearray).flatmap(_mutate))
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline and not failing:
        run = settings(max_examples=2_000, deadline=None, database=None, derandomize=False,
                       suppress_health_check=list(HealthCheck))(given(strategy)(check))
        try:
            run()
        except Exception:  # the input is in `failing`; the report counts it
            break
    for data in failing[-1:]:
        (out / f"crash-{hashlib.sha1(data).hexdigest()}").write_bytes(data)
    print(f"stat::number_of_executed_units: {executions}")
    return 1 if failing else 0


def _mutate(seed: bytearray):
    from hypothesis import strategies as st

    if not seed:
        return st.just(b"")
    return st.lists(st.tuples(st.integers(0, len(seed) - 1), st.integers(0, 255)),
                    max_size=8).map(lambda edits: bytes(_apply(seed, edits)))


def _apply(seed: bytearray, edits: list[tuple[int, int]]) -> bytearray:
    data = bytearray(seed)
    for index, value in edits:
        data[index] = value
    return data


def main(argv: list[str]) -> int:
    name, seconds, corpus, out = argv[0], int(argv[1]), Path(argv[2]), Path(argv[3])
    try:
        import atheris  # noqa: F401
    except ImportError:
        print("atheris not installed: hypothesis fallback", file=sys.stderr)
        return run_hypothesis(name, seconds, corpus, out)
    return run_atheris(name, seconds, corpus, out)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
