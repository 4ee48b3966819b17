"""Slot-wise attribute agreement and the combined similarity of TD-SP's hybrid clustering.

Attributes are compared as *votes*: ``{slot: {value: weight}}`` (``ClusterRecord.attribute_votes``).
A single description is a vote of weight ``confidence``. Each slot's votes are normalized to a
probability vector over the slot's vocabulary and all slots are laid side by side in one vector of
``AttributeSpace.dim`` columns, so the agreement of ``n`` against ``m`` vote sets is one matrix
product ``P_a @ M @ P_b.T`` with the block-diagonal slot-similarity matrix ``M``:

* same value: ``+1``; unknown on either side: ``0`` (neutral);
* two colours that ``colors_near`` calls close (navy/blue, ...): ``near_color`` (default 0);
* any other colour conflict: ``-conflict_penalty`` (strong evidence against identity);
* other conflicts: ``-1``, except garment types that a describer easily confuses (t-shirt/shirt,
  hoodie/sweater/jacket, trousers/jeans): ``0``.

Each slot is weighted (``SLOT_WEIGHTS``) and the sum is divided by the total weight, so agreement
lies in ``[-conflict_penalty, 1]``. Synonyms ("crimson tee" vs "red t-shirt") agree because the
text parser maps both onto the same vocabulary before they get here.

``accessories`` is set-valued: votes ``{"backpack": w_with, ..., "*": w_known}`` become one
yes/no slot per accessory (absence is weak evidence: a bag may be hidden from the front).

Pure: numpy and the standard library.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from tdsp_core.attributes import (
    ATTRIBUTE_KEYS,
    COLOR_KEYS,
    VOCABULARY,
    PersonAttributes,
    colors_near,
)
from tdsp_core.votes import KNOWN_ACCESSORIES, votes_of

#: Relative evidence of each slot; garment colours are what a person is recognized by.
SLOT_WEIGHTS: Mapping[str, float] = {
    "presentation": 0.5,
    "skin_tone": 0.3,
    "hair_color": 0.4,
    "hair_length": 0.3,
    "upper_type": 0.6,
    "upper_color": 1.0,
    "upper_pattern": 0.4,
    "sleeves": 0.3,
    "lower_type": 0.6,
    "lower_color": 1.0,
    "shoes_color": 0.3,
    "accessories": 0.15,  # per accessory
}

#: Garment types a describer easily confuses: a conflict between them is neutral.
NEAR_TYPES: frozenset[frozenset[str]] = frozenset(
    frozenset(pair)
    for pair in (
        ("t-shirt", "shirt"),
        ("hoodie", "sweater"),
        ("hoodie", "jacket"),
        ("sweater", "jacket"),
        ("trousers", "jeans"),
    )
)

#: Absent-vs-present accessory: weak evidence against (may simply be out of view).
ACCESSORY_ABSENT_SCORE = -0.3


def top_attributes(
    votes: Mapping[str, Mapping[str, float]], min_share: float = 0.5
) -> PersonAttributes:
    """The consensus attributes: per slot the heaviest value (ties: alphabetical).

    Args:
        votes: ``{slot: {value: weight}}``.
        min_share: an accessory is kept when present in at least this share of the views that
            knew the accessories.
    """
    kwargs: dict[str, object] = {}
    for key in ATTRIBUTE_KEYS:
        slot = votes.get(key)
        if not slot:
            continue
        if key == "accessories":
            known = slot.get(KNOWN_ACCESSORIES, 0.0)
            if known > 0:
                kwargs[key] = frozenset(
                    item for item in VOCABULARY[key] if slot.get(item, 0.0) >= min_share * known
                )
            continue
        candidates = [(w, v) for v, w in slot.items() if v in VOCABULARY[key] and w > 0]
        if candidates:
            kwargs[key] = min(candidates, key=lambda item: (-item[0], item[1]))[1]
    return PersonAttributes(**kwargs)  # type: ignore[arg-type]


@dataclass(frozen=True, slots=True)
class SlotVerdict:
    """How one slot of a query/description compares with a cluster's votes."""

    slot: str
    value: str
    cluster_value: str
    score: float  # expected slot similarity in [-conflict_penalty, 1]


class AttributeSpace:
    """Column layout of the vote vectors and the slot-similarity matrix ``M``.

    Args:
        conflict_penalty: similarity of two clearly different colours is ``-conflict_penalty``.
        near_color: similarity of two easily confused colours (``colors_near``).
        weights: per-slot weights (default ``SLOT_WEIGHTS``).
    """

    def __init__(
        self,
        conflict_penalty: float = 4.0,
        near_color: float = 0.0,
        weights: Mapping[str, float] | None = None,
    ) -> None:
        self.weights = dict(SLOT_WEIGHTS if weights is None else weights)
        self.conflict_penalty = conflict_penalty
        self.near_color = near_color
        self._columns: dict[tuple[str, str], int] = {}
        self._slots: list[tuple[str, tuple[str, ...]]] = []  # (slot name, values)
        for key in ATTRIBUTE_KEYS:
            if key == "accessories":
                for item in VOCABULARY[key]:
                    self._slots.append((f"accessories.{item}", ("yes", "no")))
            else:
                self._slots.append((key, VOCABULARY[key]))
        for name, values in self._slots:
            for value in values:
                self._columns[(name, value)] = len(self._columns)
        self.dim = len(self._columns)
        self.matrix = self._build_matrix()
        self.total_weight = sum(self.slot_weight(name) for name, _ in self._slots)

    def slot_weight(self, name: str) -> float:
        """The weight of a slot block (``accessories.<item>`` blocks share ``accessories``)."""
        return self.weights["accessories" if name.startswith("accessories.") else name]

    def slot_blocks(self) -> list[tuple[str, int, int, np.ndarray]]:
        """Per slot block: ``(name, first column, end column, (V, V) near-values mask)``.

        Near values are those a describer easily confuses: ``colors_near`` colours and the
        garment types of ``NEAR_TYPES``; accessories have none.
        """
        out = []
        for name, values in self._slots:
            start = self._columns[(name, values[0])]
            near = np.array([[a != b and not name.startswith("accessories.") and (
                colors_near(a, b) if name in COLOR_KEYS else frozenset((a, b)) in NEAR_TYPES)
                for b in values] for a in values], dtype=bool)
            out.append((name, start, start + len(values), near))
        return out

    def value_similarity(self, name: str, a: str, b: str) -> float:
        """Similarity of two values of one slot (before weighting)."""
        if a == b:
            return 1.0
        if name.startswith("accessories."):
            return ACCESSORY_ABSENT_SCORE
        if name in COLOR_KEYS:
            return self.near_color if colors_near(a, b) else -self.conflict_penalty
        if frozenset((a, b)) in NEAR_TYPES:
            return 0.0
        return -1.0

    def _build_matrix(self) -> np.ndarray:
        matrix = np.zeros((self.dim, self.dim), dtype=np.float32)
        for name, values in self._slots:
            weight = self.slot_weight(name)
            for a in values:
                for b in values:
                    i, j = self._columns[(name, a)], self._columns[(name, b)]
                    matrix[i, j] = weight * self.value_similarity(name, a, b)
        return matrix

    def _slot_distributions(
        self, votes: Mapping[str, Mapping[str, float]]
    ) -> dict[str, dict[str, float]]:
        """``{slot name: {value: probability}}`` for the known slots of ``votes``."""
        out: dict[str, dict[str, float]] = {}
        for key, slot in votes.items():
            if key == "accessories":
                known = slot.get(KNOWN_ACCESSORIES, 0.0)
                if known <= 0:
                    continue
                for item in VOCABULARY[key]:
                    share = min(1.0, max(0.0, slot.get(item, 0.0) / known))
                    out[f"accessories.{item}"] = {"yes": share, "no": 1.0 - share}
                continue
            if key not in VOCABULARY:
                continue
            valid = {v: w for v, w in slot.items() if v in VOCABULARY[key] and w > 0}
            total = sum(valid.values())
            if total > 0:
                out[key] = {v: w / total for v, w in valid.items()}
        return out

    def encode(
        self, votes: Mapping[str, Mapping[str, float]], weighted: bool = False
    ) -> np.ndarray:
        """``(dim,)`` float32: per known slot a probability vector, zeros for unknown slots.

        With ``weighted``, each slot's vector is scaled by ``min(1, its vote mass)``: one view
        whose slot confidence is 0.4 counts 0.4, a cluster of several confident views counts 1.
        """
        vector = np.zeros(self.dim, dtype=np.float32)
        masses = self._slot_masses(votes) if weighted else {}
        for name, dist in self._slot_distributions(votes).items():
            scale = min(1.0, masses.get(name, 1.0))
            for value, p in dist.items():
                vector[self._columns[(name, value)]] = p * scale
        return vector

    def _slot_masses(self, votes: Mapping[str, Mapping[str, float]]) -> dict[str, float]:
        out: dict[str, float] = {}
        for key, slot in votes.items():
            if key == "accessories":
                known = slot.get(KNOWN_ACCESSORIES, 0.0)
                for item in VOCABULARY[key]:
                    out[f"accessories.{item}"] = known
            elif key in VOCABULARY:
                out[key] = sum(w for v, w in slot.items() if v in VOCABULARY[key] and w > 0)
        return out

    def encode_attributes(self, attributes: PersonAttributes) -> np.ndarray:
        """``(dim,)`` encoding of one description's attributes."""
        return self.encode(votes_of(attributes))

    def agreement(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Weighted slot agreement of encoded rows: ``(n, dim)`` x ``(m, dim)`` -> ``(n, m)``.

        Values lie in ``[-conflict_penalty, 1]``; 1 means every slot known and equal. (The
        learned alternative is :meth:`robot_runtime.clustering.evidence.SlotEvidence.agreement`.)
        """
        return (np.atleast_2d(a) @ self.matrix @ np.atleast_2d(b).T) / self.total_weight

    def explain(
        self,
        votes: Mapping[str, Mapping[str, float]],
        cluster_votes: Mapping[str, Mapping[str, float]],
    ) -> tuple[list[SlotVerdict], list[SlotVerdict]]:
        """Slots of ``votes`` that the cluster matches and that it conflicts with.

        Returns:
            ``(matched, conflicted)``; a slot is matched when its expected similarity is > 0.5 and
            conflicted when it is < 0 and the two sides' leading values differ (neutral
            near-colours are in neither; so are mixed votes that lead with the same value,
            "brown 60 %, black 40 %" against "brown 70 %, gray 30 %": an explanation must not
            say "differ hair_color brown/brown").
        """
        mine = self._slot_distributions(votes)
        theirs = self._slot_distributions(cluster_votes)
        matched: list[SlotVerdict] = []
        conflicted: list[SlotVerdict] = []
        for name, dist in mine.items():
            other = theirs.get(name)
            if other is None:
                continue
            score = sum(
                p * q * self.value_similarity(name, a, b)
                for a, p in dist.items()
                for b, q in other.items()
            )
            verdict = SlotVerdict(
                name,
                max(dist, key=dist.__getitem__),
                max(other, key=other.__getitem__),
                float(score),
            )
            if score > 0.5:
                matched.append(verdict)
            elif score < 0 and verdict.value != verdict.cluster_value:
                conflicted.append(verdict)
        return matched, conflicted


def cosine(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cosine of L2-normalized rows: ``(n, D)`` x ``(m, D)`` -> ``(n, m)``."""
    return np.atleast_2d(a) @ np.atleast_2d(b).T


def normalize(vector: np.ndarray) -> np.ndarray:
    """L2-normalized copy (float32); a zero vector stays zero."""
    vector = np.asarray(vector, dtype=np.float32)
    norm = float(np.linalg.norm(vector))
    return vector / norm if norm > 0 else vector.copy()
