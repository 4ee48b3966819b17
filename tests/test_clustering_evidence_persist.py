"""The learned slot evidence outlives a restart: saved to the store at a bounded rate and at
shutdown, restored at start; a corrupt or foreign blob is refused and the robot starts from the
priors."""

from __future__ import annotations

import io
import logging
from pathlib import Path

import numpy as np
import pytest

from robot_runtime.clock import ManualClock, TimeBase
from robot_runtime.clustering.engine import ClusterEngine
from robot_runtime.clustering.evidence import EvidenceStateError, SlotEvidence
from robot_runtime.clustering.similarity import AttributeSpace
from robot_runtime.config.clustering import ClusteringConfig
from robot_runtime.config.pipeline import PipelineConfig
from robot_runtime.daemon.identity import EVIDENCE_STATE, IdentityStage
from robot_runtime.daemon.status import DaemonStatus
from robot_runtime.summaries import ConsensusSummarizer
from storage.limits import StoreLimits
from storage.store import Store
from tdsp_core.attributes import PersonAttributes as PA
from tdsp_core.votes import votes_of
from tests.clustering_fakes import PEOPLE, bag_embed, observation

SPACE = AttributeSpace()


def _encoded(**slots: str) -> np.ndarray:
    return SPACE.encode(votes_of(PA(**slots)), weighted=True)  # type: ignore[arg-type]


def _taught(evidence: SlotEvidence) -> SlotEvidence:
    """A robot whose describer calls one shirt gray, then beige, among many black ones."""
    for track in range(80):
        evidence.observe(("r1", track), _encoded(upper_color="gray", lower_color="black"))
        evidence.observe(("r1", track), _encoded(upper_color="beige", lower_color="black"),
                         co_visible=[("r1", track - 1)])
    evidence.refresh()
    return evidence


def _probe() -> np.ndarray:
    colors = ("gray", "beige", "black", "green", "red", "navy")
    return np.stack([_encoded(upper_color=a, lower_color=b) for a in colors for b in colors])


def test_save_reopen_restore_gives_the_same_scores(tmp_path: Path) -> None:
    learned = _taught(SlotEvidence(SPACE))
    priors = SlotEvidence(SPACE).agreement(_probe(), _probe())
    assert not np.allclose(learned.agreement(_probe(), _probe()), priors)
    with Store.open(tmp_path / "s.sqlite", StoreLimits(), "r1") as store:
        store.put_state(EVIDENCE_STATE, learned.save())
    with Store.open(tmp_path / "s.sqlite", StoreLimits(), "r1") as store:
        blob = store.saved_state(EVIDENCE_STATE)
    assert blob is not None and len(blob) < 200_000
    restored = SlotEvidence(SPACE)
    restored.restore(blob)
    assert np.array_equal(restored.agreement(_probe(), _probe()),
                          learned.agreement(_probe(), _probe()))
    assert restored.pairs == learned.pairs
    assert restored.stats()["tracks_remembered"] == 0  # track ids do not survive a restart


def _npz(**replace: np.ndarray) -> bytes:
    with np.load(io.BytesIO(_taught(SlotEvidence(SPACE)).save())) as data:
        arrays = {name: data[name] for name in data.files}
    arrays.update(replace)
    out = io.BytesIO()
    np.savez(out, **arrays)  # type: ignore[arg-type]
    return out.getvalue()


@pytest.mark.parametrize(
    ("blob", "message"),
    [
        (b"", "does not decode"),
        (b"\x00garbage" * 100, "does not decode"),
        (_taught(SlotEvidence(SPACE)).save()[:300], "does not decode"),
        (_npz(version=np.array([99])), "version"),
        (_npz(layout=np.array(["upper_color:3"])), "layout"),
        (_npz(same0=np.full((1, 7), 1.0)), "table same0"),
        (_npz(diff1=np.full_like(np.load(io.BytesIO(_npz()))["diff1"], np.nan)), "table diff1"),
        (_npz(values2=-np.ones_like(np.load(io.BytesIO(_npz()))["values2"])), "table values2"),
    ],
)
def test_a_bad_blob_is_refused_and_the_tables_are_kept(blob: bytes, message: str) -> None:
    evidence = SlotEvidence(SPACE)
    before = evidence.agreement(_probe(), _probe())
    with pytest.raises(EvidenceStateError, match=message):
        evidence.restore(blob)
    assert np.array_equal(evidence.agreement(_probe(), _probe()), before)


def _stage(store: Store, clock: ManualClock) -> IdentityStage:
    engine = ClusterEngine(ClusteringConfig(evidence_save_s=60.0), "r1", bag_embed,
                           ConsensusSummarizer(), next_seq=store.next_seq)
    return IdentityStage("r1", PipelineConfig(), store, engine, describer=None,  # type: ignore[arg-type]
                         embedder=None, status=DaemonStatus(), max_thumbnail_bytes=0,  # type: ignore[arg-type]
                         timebase=TimeBase(clock.now, clock.now))


def test_the_daemon_saves_at_a_bounded_rate_and_restores_at_start(tmp_path: Path) -> None:
    clock = ManualClock(1000.0)
    with Store.open(tmp_path / "s.sqlite", StoreLimits(), "r1") as store:
        stage = _stage(store, clock)
        for seq in range(1, 41):
            stage.engine.assign(observation(seq, PEOPLE["green" if seq % 2 else "red"],
                                            track_id=seq % 4, t=float(seq)))
        assert not stage.save_evidence()  # changed, but saved less than 60 s ago
        clock.advance(61.0)
        assert stage.save_evidence() and store.saved_state(EVIDENCE_STATE) is not None
        assert not stage.save_evidence()  # nothing new
        stage.engine.assign(observation(99, PEOPLE["gray"], track_id=9, t=99.0))
        stage.flush()  # shutdown: saved whatever the interval
        evidence = stage.engine.evidence
        assert evidence is not None
        evidence.refresh()  # the running engine refreshes its ratios every 32 pairs
        expected = evidence.agreement(_probe(), _probe())
    with Store.open(tmp_path / "s.sqlite", StoreLimits(), "r1") as store:
        restarted = _stage(store, clock)
        assert restarted.restore_evidence()
        assert restarted.engine.evidence is not None
        assert np.array_equal(restarted.engine.evidence.agreement(_probe(), _probe()), expected)


def test_a_corrupt_saved_blob_is_logged_and_the_robot_starts_from_the_priors(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    clock = ManualClock()
    with Store.open(tmp_path / "s.sqlite", StoreLimits(), "r1") as store:
        store.put_state(EVIDENCE_STATE, b"PK\x03\x04 not really a zip")
        stage = _stage(store, clock)
        with caplog.at_level(logging.ERROR):
            assert not stage.restore_evidence()
        assert "starting from the priors" in caplog.text and "does not decode" in caplog.text
        assert stage._status.counters["evidence_restore_failures"] == 1
        assert stage.engine.evidence is not None
        priors = SlotEvidence(SPACE).agreement(_probe(), _probe())
        assert np.array_equal(stage.engine.evidence.agreement(_probe(), _probe()), priors)
        obs = observation(1, PEOPLE["green"], track_id=1)  # and it keeps clustering
        assert stage.engine.assign(obs).created
