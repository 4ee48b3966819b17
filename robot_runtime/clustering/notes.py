"""Merge explanations: one short line per merge, kept with the cluster that survives it.

Every merge the engine decides (a new track joining a cluster by similarity, a consolidation or
attachment merge, a peer's cluster folded in) leaves a line saying what matched, what conflicted
and the score and threshold that decided, e.g. ``"track r1/7 joined: same upper_color=green,
lower_type=jeans; differ shoes_color white/black; cosine 0.83 + 2 x evidence 0.70 = 2.23 >=
2.00"``. The slots come from :meth:`AttributeSpace.explain`; the score parts from the policy
(:class:`ScoreParts`). ``tdsp query`` shows them. Pure: the standard library only.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from robot_runtime.clustering.similarity import SLOT_WEIGHTS, SlotVerdict

#: Slots named per side of a note (the weightiest first), so a note stays one line.
SLOTS_NAMED = 5


@dataclass(frozen=True, slots=True)
class ScoreParts:
    """The parts of one similarity score, as a policy computed them.

    ``agreement`` is None for the cosine-only policies (paper, visual).
    """

    cosine: float
    agreement: float | None = None
    weight: float = 0.0  # attribute_weight
    label: str = "cosine"  # what the cosine compares ("summary cosine", "visual cosine")
    evidence: str = "evidence"  # the attribute term: learned "evidence" or fixed "agreement"

    @property
    def total(self) -> float:
        return self.cosine + (0.0 if self.agreement is None else self.weight * self.agreement)

    def text(self) -> str:
        """``"cosine 0.83 + 2 x evidence 0.70 = 2.23"`` (``"summary cosine 0.83"``)."""
        if self.agreement is None:
            return f"{self.label} {self.cosine:.2f}"
        return (f"{self.label} {self.cosine:.2f} + {self.weight:g} x {self.evidence} "
                f"{self.agreement:.2f} = {self.total:.2f}")


def slots_text(matched: Sequence[SlotVerdict], conflicted: Sequence[SlotVerdict]) -> str:
    """``"same upper_color=green, lower_type=jeans; differ shoes_color white/black"``: the
    weightiest slots first (garment colours), at most :data:`SLOTS_NAMED` a side."""
    parts = []
    if matched:
        best = sorted(matched, key=lambda v: (-_weight(v) * v.score, v.slot))
        parts.append("same " + ", ".join(f"{v.slot}={v.value}" for v in best[:SLOTS_NAMED])
                     + _more(len(best)))
    if conflicted:
        worst = sorted(conflicted, key=lambda v: (_weight(v) * v.score, v.slot))
        parts.append("differ " + ", ".join(f"{v.slot} {v.value}/{v.cluster_value}"
                                           for v in worst[:SLOTS_NAMED]) + _more(len(worst)))
    return "; ".join(parts) if parts else "no slot known on both sides"


def _weight(verdict: SlotVerdict) -> float:
    return SLOT_WEIGHTS.get(verdict.slot.split(".")[0], 0.0)


def _more(count: int) -> str:
    return f" (+{count - SLOTS_NAMED} more)" if count > SLOTS_NAMED else ""


def merge_note(subject: str, matched: Sequence[SlotVerdict],
               conflicted: Sequence[SlotVerdict], decision: str) -> str:
    """``"<subject>: <slots>; <decision>"``, e.g. ``"r2:c17 merged: same ...; cosine ... >=
    2.00"``."""
    return f"{subject}: {slots_text(matched, conflicted)}; {decision}"


def threshold_text(parts: ScoreParts, threshold: float, score: float | None = None) -> str:
    """``"<parts> >= <threshold>"``; ``score`` (the deciding value, when it is not the parts'
    total, e.g. an average linkage) is named separately."""
    if score is None:
        return f"{parts.text()} >= {threshold:.2f}"
    return f"{parts.text()}; {score:.2f} >= {threshold:.2f}"
