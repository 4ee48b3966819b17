"""A step of the shared clock (an NTP jump of hours, forwards or back) in the identity stage with
a real store: nothing committed is evicted or reordered, and the store's ages do not jump
(robot_runtime/daemon/identity.py follows TimeBase steps with Store.rebase and engine.rebase).

The describer stands in for the model (the crop's first pixel names the person); the store,
the clustering engine and the time base are the real ones.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hil.wiring.clocks import RobotClock
from robot_runtime.clock import ManualClock, TimeBase
from robot_runtime.clustering.engine import ClusterEngine
from robot_runtime.config.clustering import ClusteringConfig
from robot_runtime.config.pipeline import PipelineConfig
from robot_runtime.daemon.identity import IdentityStage
from robot_runtime.daemon.status import DaemonStatus
from robot_runtime.perception.describers.phrasing import canonical_sentence
from robot_runtime.perception.keyframes import Crop
from robot_runtime.summaries.consensus import ConsensusSummarizer
from storage.limits import StoreLimits
from storage.store import Store
from tdsp_core.types import Description
from tests.clustering_fakes import DIM, PEOPLE, bag_embed

HOUR_S = 3600.0
NAMES = sorted(PEOPLE)


class _PixelDescriber:
    """Person ``NAMES[image[0, 0, 0]]``, described by its canonical sentence."""

    def describe(self, crop: np.ndarray) -> Description:
        attributes = PEOPLE[NAMES[int(crop[0, 0, 0])]]
        return Description(canonical_sentence(attributes), attributes, 1.0, "pixel")


class _BagEmbedder:
    dim = DIM

    def embed(self, texts: list[str]) -> np.ndarray:
        return bag_embed(texts)


class _Robot:
    def __init__(self, tmp_path: Path, max_clusters: int) -> None:
        self.world = ManualClock(20_000.0)  # monotonic: seconds since boot
        self.clock = RobotClock(6 * HOUR_S, 100.0)  # its wall clock: hours off, drifting
        self.time = TimeBase(lambda: self.clock.read(self.world.now()), self.world.now)
        self.store = Store.open(tmp_path / "r1.db", StoreLimits(max_clusters=max_clusters),
                                "r1", clock=self.time.last)
        engine = ClusterEngine(ClusteringConfig(), "r1", bag_embed, ConsensusSummarizer(),
                               summary_debounce_s=5.0, next_seq=self.store.next_seq)
        self.stage = IdentityStage("r1", PipelineConfig(), self.store, engine, _PixelDescriber(),
                                   _BagEmbedder(), DaemonStatus(), 0, timebase=self.time)
        self.frame = 0

    def see(self, person: int, track: int, times: int = 1) -> None:
        for _ in range(times):
            self.world.advance(1.0)
            self.frame += 1
            image = np.full((64, 32, 3), person, dtype=np.uint8)
            crop = Crop(track, self.frame, self.world.now(), (0.0, 0.0, 32.0, 64.0), image, 1.0)
            assert self.stage.observe(crop) is not None
            self.stage.tick()

    def ages(self) -> dict[str, float]:
        """Seconds since each cluster was last seen, on the robot's clock (read now: call it
        when no step is pending, or the stage would not follow it first)."""
        now = self.time.now()
        return {c.cluster_id: round(now - c.last_seen, 3) for c in self.store.clusters()}

    def times_by_seq(self) -> list[float]:
        held = [o for c in self.store.clusters() for o in self.store.members(c.cluster_id)]
        return [o.t for o in sorted(held, key=lambda o: o.seq)]


@pytest.mark.parametrize("step_s", [-3 * HOUR_S, 3 * HOUR_S])
def test_a_step_neither_evicts_nor_reorders(tmp_path: Path, step_s: float) -> None:
    robot = _Robot(tmp_path, max_clusters=3)
    robot.see(0, track=1, times=4)  # an old regular
    robot.world.advance(300.0)
    robot.see(1, track=2, times=3)
    robot.world.advance(60.0)
    ages = robot.ages()
    held = {o.obs_id for c in robot.store.clusters() for o in robot.store.members(c.cluster_id)}
    robot.clock.step(step_s)
    robot.see(2, track=3, times=2)  # a new person, stamped on the stepped clock
    assert robot.stage.time.steps_seen == 1
    after = robot.ages()
    # the clusters held before the step aged by the 2 s that passed, not by the step
    assert {cid: after[cid] for cid in ages} == {cid: age + 2.0 for cid, age in ages.items()}
    times = robot.times_by_seq()
    assert times == sorted(times)  # the new observations are still the newest
    kept = {o.obs_id for c in robot.store.clusters() for o in robot.store.members(c.cluster_id)}
    assert held <= kept
    robot.see(3, track=4)  # a fourth person: the store keeps three clusters
    report = robot.store.enforce_bounds()
    assert len(robot.store.clusters()) == 3
    new = {robot.stage.engine.resolve(c) for c in after} - set(ages)
    assert new and not new & set(report.evicted_ids)  # the person seen after the step stays
    robot.store.close()
