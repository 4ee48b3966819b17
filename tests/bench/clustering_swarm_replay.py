"""Re-run a finished HIL run's swarm clustering offline: four engines, their own streams, and the
exchange whenever two robots were within radio range. Deterministic and fast, to tune the swarm
merging rules (``merge_remote``, ``apply_merge``) on tuning seeds without a HIL run per setting.

Each robot's own observations (``RUN/robot-N.sqlite``) go, in time order, through a fresh
:class:`~robot_runtime.clustering.engine.ClusterEngine` with the configuration under test; tracks
seen in the same frame are cannot-links (as the daemon's tracker gives them). Every
``--exchange-every`` simulated seconds, each pair of robots whose poses (``RUN/gt.jsonl``) are
within the scenario's radio range swaps what the other does not hold yet, as the exchange does:
observations (its own and those it received, grouped by the cluster the sender holds them in,
with that cluster's record) and merge records (its own and received ones, kept apart or not).
Perfect links: no loss, no bandwidth limit, no delay; so this is the exchange's upper bound on
delivery, not a model of the radio.

Metrics per robot over every observation it holds, then the mean (like the HIL's swarm figures):
BCubed precision / recall / F1 and fragmentation (:mod:`hil.metrics`); observations matched to no
person are their own identity. Tune on runs of tuning seeds only: a run of another seed is
refused.

``--oracle stated|all|slots`` is a diagnosis, not a method: each observation of a person gets
that person's true attributes (``stated``: only on the slots the describer stated, so its
coverage is kept and its errors are gone; ``all``: every slot), worded canonically and
embedded, slot confidence 1 (``slots``: as ``stated`` but the describer's own sentence and
embedding are kept, so only the slot evidence is corrected). The gap between a replay and its
oracle is what the describer's errors cost the clustering; what is left is the clustering's
own.

``python -m tests.bench.clustering_swarm_replay RUN [RUN ...] [--set KEY=VALUE ...]
[--alone] [--oracle stated|all|slots]``
"""

from __future__ import annotations

import argparse
import bisect
import itertools
import json
import math
import sys
from collections import defaultdict
from collections.abc import Sequence
from dataclasses import dataclass, field, fields, replace
from pathlib import Path

import numpy as np

from hil.metrics.bcubed import bcubed
from hil.metrics.purity import fragmentation
from hil.seeds import require_tuning_seeds
from hil.world.scenario import load_scenario
from hil.world.simulation import World
from robot_runtime.clustering.engine import ClusterEngine
from robot_runtime.config.clustering import ClusteringConfig
from robot_runtime.perception.describers.phrasing import canonical_sentence
from robot_runtime.summaries import ConsensusSummarizer
from tdsp_core.attributes import PersonAttributes
from tdsp_core.types import MergeRecord, Observation
from tests.bench.clustering_eval import minilm_embedder
from tests.bench.clustering_replay import _robot_observations, clustering_config

TICK_S = 1.0  # engine.tick period [simulated s], as the daemon's identity loop


@dataclass
class Robot:
    """One robot's engine and what it holds (observation -> cluster at assignment, merges)."""

    name: str
    engine: ClusterEngine
    stream: list[Observation]
    held: dict[str, tuple[Observation, str]] = field(default_factory=dict)
    merges: dict[tuple[str, int], MergeRecord] = field(default_factory=dict)


def _poses(run: Path) -> dict[int, tuple[list[float], list[tuple[float, float]]]]:
    """Per robot number, (sorted times, (x, y) at each)."""
    out: dict[int, tuple[list[float], list[tuple[float, float]]]] = {}
    for line in (run / "gt.jsonl").read_text().splitlines():
        row = json.loads(line)
        times, points = out.setdefault(int(row["robot"]), ([], []))
        times.append(float(row["t"]))
        points.append((float(row["pose"][0]), float(row["pose"][1])))
    return out


def _at(track: tuple[list[float], list[tuple[float, float]]], t: float) -> tuple[float, float]:
    times, points = track
    i = max(0, bisect.bisect_right(times, t) - 1)
    return points[i]


def _co_visible(stream: Sequence[Observation]) -> dict[str, frozenset[int]]:
    by_frame: dict[int, set[int]] = defaultdict(set)
    for obs in stream:
        by_frame[obs.frame].add(obs.track_id)
    return {o.obs_id: frozenset(by_frame[o.frame] - {o.track_id}) for o in stream}


def _send(sender: Robot, receiver: Robot, now: float) -> None:
    """What ``receiver`` does not hold of ``sender``'s, folded in as the daemon's sink does."""
    groups: dict[tuple[str, str], list[Observation]] = defaultdict(list)
    for obs, cluster_id in sender.held.values():
        if obs.obs_id not in receiver.held:
            groups[(sender.engine.resolve(cluster_id), obs.origin)].append(obs)
    for (cluster_id, _origin), members in groups.items():
        record = sender.engine.record(cluster_id)
        if record is None:
            continue
        assignment = receiver.engine.merge_remote(record, members, now)
        for obs in members:
            receiver.held[obs.obs_id] = (obs, assignment.cluster_id)
        for merge in assignment.merges:
            receiver.merges[(merge.origin, merge.seq)] = merge
    for key, merge in sorted(sender.merges.items(), key=lambda item: item[1].t):
        if key not in receiver.merges:
            receiver.merges[key] = merge
            receiver.engine.apply_merge(merge, now)


def _metrics(robot: Robot, truth: dict[str, int | None], people: list[int]) -> dict[str, float]:
    labels: dict[str, list[int | None]] = defaultdict(list)
    for index, (obs, cluster_id) in enumerate(robot.held.values()):
        gt = truth.get(obs.obs_id)
        labels[robot.engine.resolve(cluster_id)].append(gt if gt is not None else -1 - index)
    b = bcubed(labels)
    frag, _found = fragmentation(labels, people)
    return {"bcubed_p": b.precision or 0.0, "bcubed_r": b.recall or 0.0,
            "bcubed_f1": b.f1 or 0.0, "fragmentation": frag or math.nan,
            "clusters": float(len(labels))}


def _oracle(stream: list[Observation], truth: dict[str, int | None],
            cast: dict[int, PersonAttributes], embed, mode: str) -> list[Observation]:
    """``stream`` with each person's observations described by their true attributes."""
    out = []
    for obs in stream:
        person = truth.get(obs.obs_id)
        if person is None:
            out.append(obs)
            continue
        true = cast[person]
        if mode in ("stated", "slots"):
            true = PersonAttributes(**{
                f.name: getattr(true, f.name) if getattr(obs.attributes, f.name) is not None
                else None for f in fields(PersonAttributes)})
        text, vector = obs.text, obs.embedding
        if mode != "slots":
            text = canonical_sentence(true)
            vector = np.asarray(embed([text])[0], dtype=np.float32)
        confidence = {f.name: 1.0 for f in fields(PersonAttributes)
                      if getattr(true, f.name) is not None}
        out.append(replace(obs, attributes=true, text=text, embedding=vector,
                           slot_confidence=confidence))
    return out


def replay(run: Path, config: ClusteringConfig, embed, exchange_every: float,
           radio: bool = True, oracle: str | None = None) -> dict[str, float]:
    """Mean metrics over robots of one run replayed with ``config`` (``oracle``: see the
    module's docstring)."""
    meta = json.loads((run / "metrics.json").read_text())
    require_tuning_seeds([meta["seed"]], f"re-clustering {run}")
    scenario = load_scenario(meta["scenario"])
    truth: dict[str, int | None] = {}
    for line in (run / "observations.jsonl").read_text().splitlines():
        row = json.loads(line)
        truth[row["obs_id"]] = row.get("gt_id")
    people = sorted({gt for gt in truth.values() if gt is not None})
    cast = ({pid: attrs for pid, attrs, _ in World(scenario, seed=meta["seed"])
             .people_attributes()} if oracle else {})
    robots = []
    for name, stream in sorted(_robot_observations(run).items()):
        if oracle:
            stream = _oracle(stream, truth, cast, embed, oracle)
        seqs = itertools.count(1)  # the merge-record counter a store would keep
        engine = ClusterEngine(config, name, embed, ConsensusSummarizer(),
                               summary_debounce_s=2.0, next_seq=lambda seqs=seqs: next(seqs))
        robots.append(Robot(name, engine, stream))
    poses = _poses(run)
    events = sorted(((o.t, i, o) for i, r in enumerate(robots) for o in r.stream),
                    key=lambda e: (e[0], e[1], e[2].obs_id))
    covisible = {name: _co_visible(r.stream) for name, r in ((r.name, r) for r in robots)}
    next_tick, next_exchange = TICK_S, exchange_every
    for t, i, obs in [*events, (math.inf, -1, None)]:
        while min(next_tick, next_exchange) <= t and min(next_tick, next_exchange) <= events[-1][0]:
            if next_tick <= next_exchange:
                for robot in robots:
                    for merge in robot.engine.tick(next_tick).merges:
                        robot.merges[(merge.origin, merge.seq)] = merge
                next_tick += TICK_S
                continue
            if radio:
                for a in range(len(robots)):
                    for b in range(a + 1, len(robots)):
                        pa = _at(poses[int(robots[a].name[1:])], next_exchange)
                        pb = _at(poses[int(robots[b].name[1:])], next_exchange)
                        if math.dist(pa, pb) <= scenario.communication.range_m:
                            _send(robots[a], robots[b], next_exchange)
                            _send(robots[b], robots[a], next_exchange)
            next_exchange += exchange_every
        if obs is None:
            break
        robot = robots[i]
        assignment = robot.engine.assign(obs, covisible[robot.name][obs.obs_id])
        robot.held[obs.obs_id] = (obs, assignment.cluster_id)
    rows = [_metrics(r, truth, people) for r in robots]
    return {k: sum(row[k] for row in rows) / len(rows) for k in rows[0]}


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", type=Path)
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="clustering option, e.g. peer_merge_threshold=1.5 (repeatable)")
    parser.add_argument("--exchange-every", type=float, default=2.0,
                        help="how often robots in range exchange [simulated s]")
    parser.add_argument("--alone", action="store_true", help="also replay without radio")
    parser.add_argument("--oracle", choices=("stated", "all", "slots"),
                        help="diagnosis: true attributes instead of the describer's")
    args = parser.parse_args(argv)
    config = clustering_config(args.set)
    embed = minilm_embedder()
    for run in args.runs:
        for radio in (True, False) if args.alone else (True,):
            result = replay(run, config, embed, args.exchange_every, radio, args.oracle)
            cells = "  ".join(f"{k} {v:.3f}" for k, v in result.items())
            print(f"{run.name:<20} {'radio' if radio else 'alone':<6} {cells}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
