"""Re-cluster the observations of a finished HIL run offline, to tune clustering on real streams.

A HIL run (``tdsp hil run ... --out RUN``) leaves every robot's store (``RUN/robot-N.sqlite``)
and the ground truth of each observation (``RUN/observations.jsonl``: ``obs_id -> gt_id``). This
replays each robot's *own* observations, in time order, through a fresh
:class:`~robot_runtime.clustering.engine.ClusterEngine` with the configuration under test:

* ``alone``: one engine per robot, its observations only (no communication);
* ``pooled``: one engine fed every robot's observations in time order (the limit that a perfect
  exchange could reach).

Cannot-links: two tracks of one robot whose observation time spans overlap are two people (the
daemon gets richer ones from its tracker: every track in the crop's frame). Observations matched
to no person (``gt_id`` null) are their own identity. Metrics are those of
:func:`tests.bench.clustering_eval.evaluate` (purity, clusters per identity, pairwise F1).

Tune on runs of tuning seeds only (``hil/seeds.py``): the command refuses a run made on any
other seed.

``python -m tests.bench.clustering_replay RUN [RUN ...] [--set KEY=VALUE ...]``
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import defaultdict
from collections.abc import Sequence
from pathlib import Path

from hil.seeds import require_tuning_seeds
from robot_runtime.config.clustering import ClusteringConfig
from storage.reader import StoreReader
from tdsp_core.types import Observation
from tests.bench.clustering_eval import StreamItem, minilm_embedder, run_engine

MAX_OBSERVATIONS = 1_000_000


def _robot_observations(run: Path) -> dict[str, list[Observation]]:
    out: dict[str, list[Observation]] = {}
    for path in sorted(run.glob("robot-*.sqlite")):
        robot = "r" + path.stem.removeprefix("robot-")
        reader = StoreReader.open_readonly(path)
        try:
            rows = reader.observations_after({}, MAX_OBSERVATIONS)
        finally:
            reader.close()
        out[robot] = sorted((o for o, _ in rows if o.origin == robot), key=lambda o: o.t)
    return out


def _co_visible(observations: Sequence[Observation]) -> dict[int, frozenset[int]]:
    spans: dict[int, list[float]] = {}
    for obs in observations:
        span = spans.setdefault(obs.track_id, [obs.t, obs.t])
        span[0], span[1] = min(span[0], obs.t), max(span[1], obs.t)
    out: dict[int, set[int]] = defaultdict(set)
    for a, (a0, a1) in spans.items():
        for b, (b0, b1) in spans.items():
            if a != b and a0 <= b1 and b0 <= a1:
                out[a].add(b)
    return {track: frozenset(others) for track, others in out.items()}


def load_streams(run: Path) -> dict[str, list[StreamItem]]:
    """Per robot, its observations as stream items labelled with ground truth."""
    metrics = run / "metrics.json"
    if not metrics.exists():
        raise SystemExit(f"{run}: no metrics.json, so its seed is unknown; replay finished runs")
    require_tuning_seeds([json.loads(metrics.read_text())["seed"]], f"re-clustering {run}")
    truth: dict[str, int | None] = {}
    for line in (run / "observations.jsonl").read_text().splitlines():
        row = json.loads(line)
        truth[row["obs_id"]] = row.get("gt_id")
    streams: dict[str, list[StreamItem]] = {}
    for robot, observations in _robot_observations(run).items():
        covisible = _co_visible(observations)
        items = []
        for index, obs in enumerate(observations):
            gt = truth.get(obs.obs_id)
            identity = gt if gt is not None else -1 - index - 1000 * len(streams)
            items.append(StreamItem(obs, identity, covisible.get(obs.track_id, frozenset())))
        streams[robot] = items
    return streams


def replay(streams: dict[str, list[StreamItem]], config: ClusteringConfig,
           embed) -> dict[str, dict[str, float]]:
    """``{"alone": mean metrics over robots, "pooled": metrics of all robots in one engine}``."""
    alone = [run_engine(items, config, embed) for items in streams.values() if items]
    pooled_items = sorted((i for items in streams.values() for i in items),
                          key=lambda i: i.observation.t)
    # Co-visibility is per robot: a pooled item keeps only its own robot's tracks, which the
    # engine keys by (origin, track id), so the sets stay correct.
    pooled = run_engine(pooled_items, config, embed)
    keys = alone[0].keys() if alone else pooled.keys()
    mean = {k: sum(row[k] for row in alone) / len(alone) for k in keys} if alone else {}
    return {"alone": mean, "pooled": pooled}


def clustering_config(settings: Sequence[str]) -> ClusteringConfig:
    """The ``[clustering]`` section with ``KEY=VALUE`` overrides (values parsed as JSON when they
    are, else taken as strings)."""
    overrides: dict[str, object] = {}
    for item in settings:
        key, _, value = item.partition("=")
        try:
            overrides[key] = json.loads(value)
        except json.JSONDecodeError:
            overrides[key] = value
    return ClusteringConfig(**overrides)


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", type=Path)
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="clustering option, e.g. hybrid_threshold=1.1 (repeatable)")
    args = parser.parse_args(argv)
    config = clustering_config(args.set)
    embed = minilm_embedder()
    for run in args.runs:
        result = replay(load_streams(run), config, embed)
        for scope, metrics in result.items():
            cells = "  ".join(f"{k} {v:.3f}" for k, v in metrics.items())
            print(f"{run.name:<24} {scope:<7} {cells}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
