"""Value types that cross stage boundaries. Pure: standard library and numpy only.

Conventions: images are ``(H, W, 3)`` uint8 BGR arrays (OpenCV order); boxes are
``(x1, y1, x2, y2)`` floats in pixels of the full frame; times are seconds on the injected clock
(observation, cluster and merge times on the shared clock, see :mod:`robot_runtime.clock`);
embeddings are float32 and L2-normalized.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from tdsp_core.attributes import PersonAttributes

Box = tuple[float, float, float, float]
#: A track's life-cycle state (see :mod:`robot_runtime.perception.tracking.botsort`).
TrackState = Literal["tentative", "confirmed", "lost"]
#: Merge explanations a cluster keeps (the latest; see ``ClusterRecord.merge_notes``).
MERGE_NOTES_KEPT = 8
#: Longest merge explanation kept [characters]; longer ones are cut.
MERGE_NOTE_CHARS = 300


@dataclass(frozen=True, slots=True)
class Frame:
    """One camera image. ``index`` counts frames of this source from 0; ``t`` is capture time.

    ``t`` is on the monotonic clock (durations: tracking, key-frame intervals). ``stamp`` is the
    capture time on the shared clock [s since the epoch] when the source knows it (the HIL
    world sends each robot's own skewed clock); ``None`` otherwise.
    """

    image: np.ndarray
    t: float
    index: int
    stamp: float | None = None


@dataclass(frozen=True, slots=True)
class Detection:
    """A detector output box with its best person-class score."""

    box: Box
    score: float
    class_id: int = 0


@dataclass(frozen=True, slots=True)
class TrackedBox:
    """A tracker output for one frame: a confirmed track's box (Kalman-smoothed) and state."""

    track_id: int
    box: Box
    score: float
    state: TrackState
    hits: int
    age_frames: int
    predecessor: int | None = None  # the ended track this one probably continues (tracker hint)


@dataclass(frozen=True, slots=True)
class Description:
    """A describer's output for one crop."""

    text: str
    attributes: PersonAttributes
    confidence: float
    source: str  # describer name, e.g. "attributes", "openai", "attributes(fallback)"
    #: Confidence in [0, 1] of each stated slot (empty: the describer gives none per slot).
    slot_confidence: Mapping[str, float] = field(default_factory=dict)
    #: True when the configured describer failed and a fallback described the crop instead.
    fallback: bool = False


@dataclass(frozen=True, slots=True)
class Observation:
    """One described view of one tracked person, as stored and exchanged.

    ``obs_id`` is globally unique: ``"<origin robot>:<seq>"``, ``seq`` increasing per origin.
    """

    obs_id: str
    origin: str
    seq: int
    track_id: int
    t: float
    frame: int
    box: Box
    text: str
    attributes: PersonAttributes
    embedding: np.ndarray  # (D,) float32, L2-normalized
    confidence: float = 1.0
    thumbnail: bytes | None = field(default=None, repr=False)  # JPEG
    #: The describer's confidence in [0, 1] of each stated slot (empty: none given); the
    #: clustering weighs each slot's vote by it.
    slot_confidence: Mapping[str, float] = field(default_factory=dict)


@dataclass(frozen=True, slots=True)
class ClusterRecord:
    """A hypothesized person: the representative of a group of observations.

    ``cluster_id`` is globally unique, ``"<creating robot>:c<seq>"``. ``attribute_votes`` maps an
    attribute key to ``{value: weight}``; ``revision`` increases on every change of the record.
    ``merge_notes`` explains the latest merges into it, oldest first, at most
    :data:`MERGE_NOTES_KEPT` (one line each: what matched and the score that decided).
    """

    cluster_id: str
    summary: str
    embedding: np.ndarray  # (D,) float32, L2-normalized embedding of ``summary``
    attribute_votes: dict[str, dict[str, float]]
    member_count: int  # all observations ever assigned (kept or evicted)
    first_seen: float
    last_seen: float
    robots: frozenset[str]  # origin robots of its members
    revision: int = 0
    merge_notes: tuple[str, ...] = ()


@dataclass(frozen=True, slots=True)
class MergeRecord:
    """Cluster ``absorbed`` was merged into ``into``: anything addressed to it lands there.

    ``origin``/``seq`` identify the record globally (the robot that decided the merge, and its
    event sequence number), so merges propagate through the swarm idempotently.
    """

    absorbed: str
    into: str
    t: float
    origin: str
    seq: int
