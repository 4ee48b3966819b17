"""The identity stage: crop -> description -> embedding -> cluster -> store.

One instance, used from one thread (the identity worker in threads mode, the main loop in
lock-step mode): it owns the clustering engine's in-memory state and is the store's one writer,
so every clustering step (observation, changed clusters, merges) is one transaction.

Times: a crop's capture time is monotonic; the observation stores it on the shared clock
(:class:`~robot_runtime.clock.TimeBase`). When that clock steps, the stage moves the store's and
the engine's times onto the new base before it stamps anything else (:meth:`IdentityStage.now`).
"""

from __future__ import annotations

import logging
import time
from collections.abc import Sequence
from typing import TYPE_CHECKING

import cv2
import numpy as np

from robot_runtime.clock import TimeBase
from robot_runtime.clustering.engine import ClusterEngine
from robot_runtime.clustering.evidence import EvidenceStateError
from robot_runtime.config.pipeline import PipelineConfig
from robot_runtime.daemon.status import DaemonStatus
from robot_runtime.perception.keyframes import Crop
from robot_runtime.ports import Describer, Embedder
from storage.store import Store
from tdsp_core.errors import InputError
from tdsp_core.types import ClusterRecord, MergeRecord, Observation

if TYPE_CHECKING:
    from robot_runtime.perception.visual import CropEmbedder

logger = logging.getLogger(__name__)

#: The learned slot evidence's name in the store's core state.
EVIDENCE_STATE = "slot_evidence"


def encode_thumbnail(image: np.ndarray, height_px: int, quality: int,
                     max_bytes: int) -> bytes | None:
    """A JPEG of the crop scaled to ``height_px``, lowering quality until it fits ``max_bytes``."""
    if max_bytes <= 0 or image.size == 0:
        return None
    scale = height_px / image.shape[0]
    if scale < 1.0:
        image = cv2.resize(image, (max(1, round(image.shape[1] * scale)), height_px),
                           interpolation=cv2.INTER_AREA)
    for q in (quality, 60, 45, 30):
        ok, data = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, q])
        if ok and len(data) <= max_bytes:
            return data.tobytes()
    return None


class IdentityStage:
    """Describe, embed, cluster and store crops.

    Args:
        embedder: the sentence embedder (descriptions; also kept for text queries).
        visual: the crop embedder when ``pipeline.embedding = "visual"`` (ve-sp): the
            observation's embedding is then its crop's visual embedding ``(D_v,)``, while the
            describer still runs (summaries and text queries need the text).
        timebase: stamps on the shared clock; the wall clock (``time.time``) when None.
    """

    def __init__(self, robot_id: str, config: PipelineConfig, store: Store, engine: ClusterEngine,
                 describer: Describer, embedder: Embedder, status: DaemonStatus,
                 max_thumbnail_bytes: int, visual: CropEmbedder | None = None,
                 timebase: TimeBase | None = None) -> None:
        self.robot_id = robot_id
        self._config = config
        self.store = store
        self.engine = engine
        self._describer = describer
        self.embedder = embedder
        self._status = status
        self._max_thumbnail = max_thumbnail_bytes
        self._visual = visual
        self.time = timebase or TimeBase(time.time, time.monotonic)
        self._evidence_saved = (0, self.time.monotonic())  # (updates, monotonic time) saved

    def now(self) -> float:
        """The shared time now [s]; after a step of the shared clock, the store and the engine
        are first moved onto its new base (so a step neither ages nor reorders them)."""
        t = self.time.now()
        self._follow_steps()
        return t

    def _follow_steps(self) -> None:
        step = self.time.take_steps()
        if step:
            self.store.rebase(step)
            self.engine.rebase(step)
            self._status.count("clock_steps")

    def observe(self, crop: Crop) -> Observation | None:
        """Describe, embed, cluster and store one crop; None if the crop was unusable. The crop's
        ``co_visible`` tracks are cannot-links; its ``predecessor`` is the tracker's hint."""
        start = time.perf_counter()
        try:
            description = self._describer.describe(crop.image)
        except InputError as error:
            self._status.count("crops_rejected")
            logger.debug("crop of track %d rejected: %s", crop.track_id, error)
            return None
        described = time.perf_counter()
        if self._visual is not None:
            embedding = self._visual.embed([crop.image])[0]
        else:
            embedding = self.embedder.embed([description.text])[0]
        embedded = time.perf_counter()
        stamp = self.time.stamp(crop.t)
        self._follow_steps()
        seq = self.store.next_seq()
        obs = Observation(
            obs_id=f"{self.robot_id}:{seq}", origin=self.robot_id, seq=seq,
            track_id=crop.track_id, t=stamp, frame=crop.frame, box=crop.box,
            text=description.text, attributes=description.attributes, embedding=embedding,
            confidence=description.confidence, slot_confidence=dict(description.slot_confidence),
            thumbnail=encode_thumbnail(crop.image, self._config.thumbnail_height_px,
                                       self._config.thumbnail_quality, self._max_thumbnail),
        )
        assignment = self.engine.assign(obs, crop.co_visible, crop.predecessor)
        clustered = time.perf_counter()
        self.store.commit(observations=[(obs, assignment.cluster_id)],
                          clusters=assignment.changed, merges=assignment.merges)
        self._status.time("describe", described - start)
        self._status.time("embed", embedded - described)
        self._status.time("cluster", clustered - embedded)
        self._status.time("store", time.perf_counter() - clustered)
        self._status.count("descriptions")
        if description.fallback:
            self._status.count("describer_fallbacks")
        return obs

    def tick(self) -> None:
        """Periodic work: debounced summaries, consolidation, and forgetting evicted clusters."""
        update = self.engine.tick(self.now())
        self.persist(update.changed, update.merges)
        for cluster_id in self.store.take_evicted():
            self.engine.drop(cluster_id)
        self.save_evidence()

    def persist(self, changed: Sequence[ClusterRecord], merges: Sequence[MergeRecord]) -> None:
        if changed or merges:
            self.store.commit(clusters=changed, merges=merges)

    def flush(self) -> None:
        """Write every pending summary and the learned evidence (before shutdown)."""
        self.persist(self.engine.flush(self.now()), ())
        self.save_evidence(force=True)

    def save_evidence(self, force: bool = False) -> bool:
        """Save the learned slot evidence when it changed, at most every
        ``clustering.evidence_save_s`` (``force``: whenever it changed); True if saved."""
        evidence = self.engine.evidence
        if evidence is None or evidence.updates == self._evidence_saved[0]:
            return False
        now = self.time.monotonic()
        if not force and now - self._evidence_saved[1] < self.engine.config.evidence_save_s:
            return False
        self.store.put_state(EVIDENCE_STATE, evidence.save())
        self._evidence_saved = (evidence.updates, now)
        return True

    def restore_evidence(self) -> bool:
        """At start: take the slot evidence the last run saved; True if restored.

        A saved blob that is corrupt or of another version or slot layout is logged as an
        error and ignored: the robot starts from the priors and relearns (the next save
        replaces the blob).
        """
        evidence = self.engine.evidence
        blob = self.store.saved_state(EVIDENCE_STATE) if evidence is not None else None
        if evidence is None or blob is None:
            return False
        try:
            evidence.restore(blob)
        except EvidenceStateError as error:
            logger.error("%s: %s; starting from the priors", self.store.path, error)
            self._status.count("evidence_restore_failures")
            return False
        logger.info("slot evidence restored (%d same-track, %d co-visible pairs learned)",
                    evidence.pairs["same"], evidence.pairs["different"])
        return True
