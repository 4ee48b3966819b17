"""``tdsp hil experiment``: a grid of HIL runs (scenarios x methods x seeds), summarized.

Each run lives in ``OUT/SCENARIO/METHOD/seed-S/`` with everything ``tdsp hil run`` writes
(``metrics.json``, ``observations.jsonl``, ``queries.json``, stores, its own ``report.html``).
The grid writes ``OUT/summary.json`` (mean and standard deviation over seeds of every swarm
figure per scenario and method) and one combined ``OUT/report.html``.

Resumable: a run directory that holds a ``metrics.json`` is finished and is read, not redone
(unless ``force``). A run is made in ``seed-S.partial/`` and renamed to ``seed-S/`` only once its
evaluation and report are written, so an interrupted grid never leaves a half-written run that
looks finished. ``request.json`` in each run records the settings that shape its figures; resuming
with other settings (``--minutes``, ``--detector``, ``--input-size``) is refused rather than
mixing runs of different lengths in one mean. Durations are compared as simulated minutes, an
unset ``minutes`` standing for the scenario's own duration, so ``--minutes 5`` reuses the
runs of a 5-minute scenario made without it.

With a ``record`` directory (``make experiments`` uses ``docs/experiments/``, committed), each
finished run's small ``metrics.json`` and ``request.json`` are also copied to
``RECORD/SCENARIO/METHOD/seed-S/``, and a cell recorded there is reused like a finished run: a
grid cut off part way is completed later from a fresh clone without re-running finished cells.
"""

from __future__ import annotations

import json
import logging
import math
import shutil
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hil.runner.methods import METHODS
from hil.runner.provenance import code_version
from hil.world.scenario import load_scenario
from robot_runtime.config.detector import DEFAULT_INPUT_SIZE, DEFAULT_MODEL
from tdsp_core.errors import ConfigError, TdspError

logger = logging.getLogger(__name__)

#: The paper's four scenarios.
PAPER_SCENARIOS: tuple[str, ...] = ("six-people", "six-people-nocomm", "fifty-people",
                                    "fifty-people-obstacles")
#: Where radio should help: the crowd without radio, and a venue of rooms no robot covers alone.
SWARM_SCENARIOS: tuple[str, ...] = ("fifty-people-nocomm", "rooms", "rooms-nocomm")
#: The full grid of ``make experiments``: the paper's scenarios, the swarm ones, the larger swarm.
GRID_SCENARIOS: tuple[str, ...] = (*PAPER_SCENARIOS, *SWARM_SCENARIOS, "eight-robots")
DEFAULT_SEEDS = 3

#: Run-level figures summarized next to the swarm figures.
RUN_FIGURES: tuple[str, ...] = ("realtime_factor", "peak_rss_total_bytes", "wall_seconds",
                                "sim_seconds")
#: Settings of a run that change its figures: a finished run is reused only if they match.
REQUEST_KEYS: tuple[str, ...] = ("scenario", "method", "seed", "minutes", "detector",
                                 "input_size")


@dataclass(frozen=True)
class ExperimentGrid:
    """What to run. ``seeds`` are world seeds (``--seeds N`` means ``0 .. N-1``)."""

    scenarios: tuple[str, ...]
    methods: tuple[str, ...]
    seeds: tuple[int, ...]
    out: Path
    minutes: float | None = None
    detector: str = DEFAULT_MODEL
    input_size: int = DEFAULT_INPUT_SIZE
    force: bool = False
    progress: bool = True
    record: Path | None = None  # committed copies of each finished run's metrics.json


#: What a record keeps of a run: small, and enough to summarize it and to check its settings.
RECORD_FILES: tuple[str, ...] = ("metrics.json", "request.json")


@dataclass
class GridResult:
    """The finished (or reused) runs' ``metrics.json`` contents and directories, and failures."""

    runs: list[dict[str, Any]] = field(default_factory=list)
    run_dirs: list[Path] = field(default_factory=list)
    failed: list[dict[str, Any]] = field(default_factory=list)
    summary: dict[str, Any] = field(default_factory=dict)


def run_dir(out: Path, scenario: str, method: str, seed: int) -> Path:
    """``OUT/SCENARIO/METHOD/seed-S``: where one run of the grid lives."""
    return out / scenario / method / f"seed-{seed}"


def validate_grid(grid: ExperimentGrid) -> dict[str, str]:
    """Check the whole grid before hours of runs; returns ``{scenario argument: its name}``.

    Raises:
        ConfigError: unknown scenario or method, no seeds, or a negative seed.
    """
    if not grid.scenarios or not grid.methods:
        raise ConfigError("--scenarios and --methods: expected at least one of each")
    unknown = [m for m in grid.methods if m not in METHODS]
    if unknown:
        raise ConfigError(f"--methods: expected some of {', '.join(METHODS)}, got {unknown}")
    if not grid.seeds or min(grid.seeds) < 0:
        raise ConfigError(f"--seeds: expected at least one seed >= 0, got {list(grid.seeds)}")
    return {arg: load_scenario(arg).name for arg in grid.scenarios}


def _request_record(grid: ExperimentGrid, scenario: str, method: str, seed: int) -> dict[str, Any]:
    return {"scenario": scenario, "method": method, "seed": seed, "minutes": grid.minutes,
            "detector": grid.detector, "input_size": grid.input_size, "code": code_version()}


def _effective(record: Mapping[str, Any]) -> dict[str, Any]:
    """``record`` with ``minutes`` resolved: None means the scenario's own duration."""
    resolved = dict(record)
    if resolved.get("minutes") is None and "scenario" in resolved:
        resolved["minutes"] = load_scenario(resolved["scenario"]).duration_s / 60.0
    return resolved


def load_finished(directory: Path, expected: Mapping[str, Any] | None = None) -> dict | None:
    """The ``metrics.json`` of a finished run, or None if the run is not finished.

    A torn (unparsable) ``metrics.json`` counts as not finished. A run without ``request.json``
    (e.g. a ``tdsp hil run`` placed in the layout by hand) is taken as it is.

    Raises:
        ConfigError: the run was made with other settings than ``expected``.
    """
    path = directory / "metrics.json"
    if not path.exists():
        return None
    try:
        metrics = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as error:
        logger.warning("%s is unreadable (%s): running it again", path, error)
        return None
    request_path = directory / "request.json"
    if expected is not None and request_path.exists():
        made = _effective(json.loads(request_path.read_text()))
        expected = _effective(expected)
        differ = {k: (made.get(k), expected[k]) for k in REQUEST_KEYS
                  if k != "scenario" and made.get(k) != expected[k]}
        if differ:
            listed = ", ".join(f"{k}: made with {a!r}, asked {b!r}" for k, (a, b) in differ.items())
            raise ConfigError(f"{directory} was made with other settings ({listed}); "
                              "pass --force to redo it or choose another --out")
    return metrics


def run_one(grid: ExperimentGrid, scenario: str, method: str, seed: int, target: Path) -> dict:
    """Run, evaluate and report one cell of the grid into ``target`` (atomically renamed)."""
    from hil.runner.evaluate import evaluate_run
    from hil.runner.report import write_report
    from hil.runner.run import RunRequest, run_hil, write_json

    partial = target.with_name(target.name + ".partial")
    if partial.exists():
        shutil.rmtree(partial)
    partial.mkdir(parents=True)
    write_json(partial / "request.json", _request_record(grid, scenario, method, seed))
    result = run_hil(RunRequest(scenario=scenario, method=method, seed=seed, minutes=grid.minutes,
                                detector=grid.detector, input_size=grid.input_size, out=partial,
                                progress=grid.progress))
    metrics = evaluate_run(result)
    write_report(partial, [metrics])
    if target.exists():
        shutil.rmtree(target)
    partial.rename(target)
    return metrics


def record_run(run: Path, record: Path) -> None:
    """Copy a finished run's :data:`RECORD_FILES` to ``record`` (metrics.json last, atomically)."""
    record.mkdir(parents=True, exist_ok=True)
    for name in reversed(RECORD_FILES):  # metrics.json marks the record finished: written last
        if (run / name).exists():
            temporary = record / (name + ".tmp")
            shutil.copyfile(run / name, temporary)
            temporary.replace(record / name)


def _reuse(grid: ExperimentGrid, target: Path, recorded: Path | None,
           expected: Mapping[str, Any]) -> tuple[dict | None, Path]:
    """A finished run of this cell, from the out directory or the record, and where it is."""
    if grid.force:
        return None, target
    metrics = load_finished(target, expected)
    if metrics is not None:
        if recorded is not None and load_finished(recorded) is None:
            record_run(target, recorded)
        return metrics, target
    if recorded is not None:
        metrics = load_finished(recorded, expected)
        if metrics is not None:
            return metrics, recorded
    return None, target


def run_grid(grid: ExperimentGrid) -> GridResult:
    """Every run of the grid (reusing finished ones), then ``summary.json`` and ``report.html``.

    A run that fails with a project error is recorded in ``failed`` and the grid goes on.
    """
    from hil.runner.report import write_report

    names = validate_grid(grid)
    grid.out.mkdir(parents=True, exist_ok=True)
    cells = [(arg, m, s) for arg in grid.scenarios for m in grid.methods for s in grid.seeds]
    result = GridResult()
    for number, (arg, method, seed) in enumerate(cells, 1):
        target = run_dir(grid.out, names[arg], method, seed)
        recorded = None if grid.record is None else run_dir(grid.record, names[arg], method, seed)
        label = f"{names[arg]} / {method} / seed {seed}"
        metrics, where = _reuse(grid, target, recorded,
                                _request_record(grid, arg, method, seed))
        if metrics is not None:
            logger.info("run %d/%d: %s finished before (%s), reused", number, len(cells), label,
                        where)
        else:
            logger.info("run %d/%d: %s", number, len(cells), label)
            try:
                metrics = run_one(grid, arg, method, seed, target)
            except TdspError as error:
                logger.error("run %s failed: %s", label, error)
                result.failed.append({"scenario": names[arg], "method": method, "seed": seed,
                                      "error": str(error)})
                continue
            if recorded is not None:
                record_run(target, recorded)
        result.runs.append(metrics)
        result.run_dirs.append(where)
    result.summary = summarize(result.runs, result.run_dirs, grid.out, failed=result.failed,
                               settings={"minutes": grid.minutes, "detector": grid.detector,
                                         "input_size": grid.input_size})
    _write_json(grid.out / "summary.json", result.summary)
    write_report(grid.out, result.runs, result.run_dirs, summary=result.summary)
    return result


def mean_std(values: Iterable[float | int | None]) -> dict[str, Any]:
    """``{"mean", "std", "n"}`` over the values that are not None.

    ``std`` is the sample standard deviation (n - 1 in the denominator, as for a handful of
    seeds); None when fewer than two values exist. ``mean`` is None when there are none.
    """
    numbers = [float(v) for v in values if v is not None]
    n = len(numbers)
    if n == 0:
        return {"mean": None, "std": None, "n": 0}
    mean = math.fsum(numbers) / n
    std = math.sqrt(math.fsum((v - mean) ** 2 for v in numbers) / (n - 1)) if n > 1 else None
    return {"mean": mean, "std": std, "n": n}


def _numeric(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def summarize_cell(runs: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Mean and std over seeds of every swarm figure (CMC per rank) and of the run figures."""
    keys: list[str] = []
    for metrics in runs:
        keys.extend(k for k in metrics["swarm"] if k not in keys)
    swarm: dict[str, Any] = {}
    for key in keys:
        values = [metrics["swarm"].get(key) for metrics in runs]
        if key.startswith("cmc"):  # {rank: value} per run
            ranks = sorted({r for v in values if v for r in v}, key=int)
            swarm[key] = {r: mean_std(v.get(r) if v else None for v in values) for r in ranks}
        elif all(v is None or _numeric(v) for v in values):
            swarm[key] = mean_std(values)
    robots_peak = [max((r.get("peak_rss_bytes") or 0 for r in m["robots"]), default=0)
                   for m in runs]
    return {
        "seeds": [m["seed"] for m in runs],
        "swarm": swarm,
        **{key: mean_std(m.get(key) for m in runs) for key in RUN_FIGURES},
        "peak_rss_robot_max_bytes": mean_std(robots_peak),
    }


def summarize(runs: Sequence[Mapping[str, Any]], run_dirs: Sequence[Path], out: Path,
              failed: Sequence[Mapping[str, Any]] = (),
              settings: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The grid's ``summary.json``: ``results[scenario][method]`` plus the list of runs.

    Each cell: ``{"seeds", "runs": [run dirs relative to out], "swarm": {figure: {"mean", "std",
    "n"}, "cmc_cross_track": {rank: {...}}, ...}, "realtime_factor", "peak_rss_total_bytes",
    "wall_seconds", "sim_seconds", "peak_rss_robot_max_bytes"}``.
    Scenarios and methods keep grid order.
    """
    groups: dict[str, dict[str, list[tuple[Mapping[str, Any], Path]]]] = {}
    for metrics, directory in zip(runs, run_dirs, strict=True):
        groups.setdefault(metrics["scenario"], {}).setdefault(metrics["method"], []).append(
            (metrics, directory))
    results: dict[str, dict[str, Any]] = {}
    for scenario, methods in groups.items():
        for method, members in methods.items():
            members.sort(key=lambda pair: pair[0]["seed"])
            cell = summarize_cell([m for m, _ in members])
            cell["runs"] = [_relative(d, out) for _, d in members]
            results.setdefault(scenario, {})[method] = cell
    return {"settings": dict(settings or {}), "results": results,
            "runs": [_relative(d, out) for d in run_dirs], "failed": list(failed)}


def _relative(path: Path, root: Path) -> str:
    try:
        return path.resolve().relative_to(root.resolve()).as_posix()
    except ValueError:
        return str(path)


def _write_json(path: Path, data: Any) -> None:
    temporary = path.with_name(path.name + ".tmp")
    temporary.write_text(json.dumps(data, indent=2) + "\n")
    temporary.replace(path)

