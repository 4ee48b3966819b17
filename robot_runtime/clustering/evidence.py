"""Confusion-aware slot evidence: how much two descriptions' slots say "same person", learned.

A fixed rule ("a conflicting colour is strong evidence against") fragments identities, because a
describer confuses some values often (black and navy under shade, gray and white in glare) and
others almost never. :class:`SlotEvidence` learns, on the robot and without ground truth, how its
own describer's values co-occur:

* **same-person pairs**: two descriptions of one track (consecutive key frames of one tracked
  person) are free positives;
* **different-person pairs**: descriptions of two tracks seen in one frame of one camera are free
  negatives;
* **the value marginal**: every description counts, so a match on a rare value (green) weighs more
  than a match on a common one (black).

Per slot it keeps two symmetric pair-count tables ``same[a, b]`` and ``diff[a, b]`` and scores a
pair of values by the log-likelihood ratio ``log P(a, b | same) - log P(a, b | different)``,
and two vote distributions by the log of their expected likelihood ratio (:meth:`agreement`).
Priors keep it sane before any pair arrives: the confusion prior gives the values the
vocabulary calls near (``colors_near``, easily confused garment types) a fixed share, any other
value a twentieth of its base rate, and the rest to the value itself; ``P(. | different)`` starts as
the product of the value marginals. Scoring works on
:class:`~robot_runtime.clustering.similarity.AttributeSpace` encodings: one small matrix product
per slot. Counts decay past ``max_pairs`` per slot (pair tables and value marginals alike):
memory and weights are fixed and the tables follow the robot's current light.

The learned tables outlive a restart: :meth:`SlotEvidence.save` gives them as one versioned
blob (the track memory is left out: track ids do not survive a restart) and
:meth:`SlotEvidence.restore` checks one before taking it.

Pure: numpy and the standard library.
"""

from __future__ import annotations

import io
import zipfile
from collections import OrderedDict

import numpy as np

from robot_runtime.clustering.similarity import AttributeSpace
from tdsp_core.errors import InputError

#: Confusion prior: the chance that a second view says one of the near values instead, and how
#: much likelier than chance a far value is (``log 0.05``: a far clash costs 3 nats).
PRIOR_NEAR = 0.06
PRIOR_FAR_RATE = 0.05
#: A slot's LLR is clipped to this many nats either way (one slot never decides alone).
MAX_LLR = 3.0
#: Recompute the matrix after this many new pairs.
REFRESH_EVERY = 32
#: Format of :meth:`SlotEvidence.save`'s blob; bump when the tables' meaning changes.
STATE_VERSION = 1
#: Largest blob :meth:`SlotEvidence.restore` reads [bytes] (the tables take ~0.1 MB).
MAX_STATE_BYTES = 4 << 20


class EvidenceStateError(InputError):
    """A saved evidence blob that cannot be restored: corrupt, or of another version or slot
    layout."""


class SlotEvidence:
    """Learned per-slot log-likelihood ratios in an :class:`AttributeSpace`'s layout.

    Args:
        space: the column layout (and slot weights) of the encoded vote vectors.
        prior_strength: pseudo-pairs of each prior table (how many observed pairs it takes to
            move the ratio half way).
        max_pairs: effective pairs kept per slot and table, and effective views per slot in
            the value marginal; older ones decay.
        max_tracks: tracks whose latest encoded description is remembered (for same-track pairs).
    """

    def __init__(self, space: AttributeSpace, prior_strength: float = 50.0,
                 max_pairs: float = 5000.0, max_tracks: int = 4096) -> None:
        self.space = space
        self.prior_strength = prior_strength
        self.max_pairs = max_pairs
        self.max_tracks = max_tracks
        self._blocks = space.slot_blocks()  # [(name, start, stop, near mask)]
        self._same = [np.zeros((b - a, b - a)) for _, a, b, _ in self._blocks]
        self._diff = [np.zeros((b - a, b - a)) for _, a, b, _ in self._blocks]
        self._values = [np.zeros(b - a) for _, a, b, _ in self._blocks]
        self._latest: OrderedDict[object, np.ndarray] = OrderedDict()
        self._pending = 0
        self.pairs = {"same": 0, "different": 0}
        #: Descriptions learned from (since start or restore): tells a saver what changed.
        self.updates = 0
        self._weights = np.array([space.slot_weight(name) for name, *_ in self._blocks])
        self._ratios = self._build()

    # ------------------------------------------------------------------ learning
    def observe(self, track: object, encoded: np.ndarray,
                co_visible: list[object] | tuple[object, ...] = ()) -> None:
        """Learn from one new description of ``track`` (an ``AttributeSpace`` encoding).

        Pairs it with the track's previous description (same person) and with the latest
        description of each co-visible track (different people), then remembers it.
        """
        vector = np.asarray(encoded, dtype=np.float64)
        self.updates += 1
        for k, (_, a, b, _) in enumerate(self._blocks):
            values = self._values[k]
            values += vector[a:b]
            total = values.sum()
            if total > self.max_pairs:  # decays like the pair tables: recent views dominate
                values *= self.max_pairs / total
        previous = self._latest.get(track)
        if previous is not None:
            self._add(self._same, previous, vector)
            self.pairs["same"] += 1
        for other in co_visible:
            theirs = self._latest.get(other)
            if theirs is not None:
                self._add(self._diff, theirs, vector)
                self.pairs["different"] += 1
        self._latest[track] = vector
        self._latest.move_to_end(track)
        while len(self._latest) > self.max_tracks:
            self._latest.popitem(last=False)
        if self._pending >= REFRESH_EVERY:
            self.refresh()

    def _add(self, tables: list[np.ndarray], u: np.ndarray, v: np.ndarray) -> None:
        for k, (_, a, b, _) in enumerate(self._blocks):
            pu, pv = u[a:b], v[a:b]
            if not pu.any() or not pv.any():
                continue
            pu, pv = pu / pu.sum(), pv / pv.sum()
            table = tables[k]
            table += 0.5 * (np.outer(pu, pv) + np.outer(pv, pu))
            total = table.sum()
            if total > self.max_pairs:
                table *= self.max_pairs / total
        self._pending += 1

    # ------------------------------------------------------------------ scoring
    def _build(self) -> list[np.ndarray]:
        """Per block ``R - 1``: the likelihood ratio of each value pair, minus one."""
        return [(np.exp(self.slot_llr(k)) - 1.0).astype(np.float32)
                for k in range(len(self._blocks))]

    def agreement(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Weighted slot evidence of encoded rows: ``(n, dim)`` x ``(m, dim)`` -> ``(n, m)``.

        Per slot, with ``p``, ``q`` the two rows' value distributions scaled by their vote mass
        ``s <= 1`` (:meth:`AttributeSpace.encode` with ``weighted``): ``log(1 + p (R - 1) q)``,
        the log of the expected likelihood ratio when each side is its distribution with
        probability ``s`` and uninformative otherwise. One-hot views give the pair's LLR; an
        unknown slot gives 0; a mixed vote that includes the other's value is not punished as
        if every minority view were a clash. Summed with the slot weights, divided by their
        total (the scale of :meth:`AttributeSpace.agreement`).
        """
        a, b = np.atleast_2d(a), np.atleast_2d(b)
        out = np.zeros((a.shape[0], b.shape[0]), dtype=np.float32)
        floor = float(np.exp(-MAX_LLR))
        for (_, start, stop, _), ratio, weight in zip(self._blocks, self._ratios, self._weights,
                                                      strict=True):
            left = a[:, start:stop]
            right = b[:, start:stop]
            if not left.any() or not right.any():
                continue
            y = left @ ratio @ right.T
            out += weight * np.log(np.maximum(1.0 + y, floor))
        return out / self.space.total_weight

    def worst_slot(self, a: np.ndarray, b: np.ndarray) -> float:
        """The most negative of :meth:`agreement`'s per-slot terms for two encoded rows (nats,
        unweighted; 0 when no slot speaks against): how hard one slot clashes on its own."""
        worst = 0.0
        floor = float(np.exp(-MAX_LLR))
        for (_, start, stop, _), ratio in zip(self._blocks, self._ratios, strict=True):
            left, right = a[start:stop], b[start:stop]
            if left.any() and right.any():
                worst = min(worst, float(np.log(max(1.0 + float(left @ ratio @ right), floor))))
        return worst

    def slot_llr(self, k: int) -> np.ndarray:
        """``(V, V)`` log-likelihood ratio of slot block ``k``'s value pairs, clipped.

        ``P(a, b | same) = (pi(a) C(b | a) + pi(b) C(a | b)) / 2`` with ``C`` the learned
        confusion (rows of the same-pair table, each with the prior row as ``prior_strength /
        V`` pseudo-pairs) and ``pi`` the value marginal (``prior_strength`` uniform
        pseudo-views); ``P(a, b | different)`` is the co-visible pair table with ``pi pi^T``
        as ``prior_strength`` pseudo-pairs.
        """
        _, a, b, near = self._blocks[k]
        size = b - a
        kappa = self.prior_strength
        marginal = self.marginal(k)
        same = self._same[k]
        row_prior = kappa / size
        confusion = ((same + row_prior * _confusion_prior(near, marginal))
                     / (same.sum(axis=1, keepdims=True) + row_prior))
        joint = marginal[:, None] * confusion
        p_same = 0.5 * (joint + joint.T)
        diff = self._diff[k]
        p_diff = (diff + kappa * np.outer(marginal, marginal)) / (diff.sum() + kappa)
        return np.clip(np.log(p_same) - np.log(p_diff), -MAX_LLR, MAX_LLR)

    def marginal(self, k: int) -> np.ndarray:
        """``(V,)`` value marginal ``pi`` of slot block ``k``: the (decayed) value counts plus
        ``prior_strength`` uniform pseudo-views, normalized."""
        size = self._blocks[k][2] - self._blocks[k][1]
        kappa = self.prior_strength
        return (self._values[k] + kappa / size) / (self._values[k].sum() + kappa)

    def refresh(self) -> None:
        """Recompute the ratios now (otherwise refreshed every ``REFRESH_EVERY`` pairs)."""
        self._ratios = self._build()
        self._pending = 0

    # ------------------------------------------------------------------ persistence
    def _layout(self) -> np.ndarray:
        return np.array([f"{name}:{b - a}" for name, a, b, _ in self._blocks])

    def save(self) -> bytes:
        """The learned tables as one blob (compressed ``.npz``, no pickles): version, slot
        layout, pair counts and per slot the same, different and value tables."""
        arrays: dict[str, np.ndarray] = {
            "version": np.array([STATE_VERSION]), "layout": self._layout(),
            "pairs": np.array([self.pairs["same"], self.pairs["different"]]),
        }
        for k in range(len(self._blocks)):
            arrays[f"same{k}"], arrays[f"diff{k}"] = self._same[k], self._diff[k]
            arrays[f"values{k}"] = self._values[k]
        out = io.BytesIO()
        np.savez_compressed(out, **arrays)  # type: ignore[arg-type]
        return out.getvalue()

    def restore(self, blob: bytes) -> None:
        """Take the tables of a :meth:`save` blob (all or nothing), rescaled to ``max_pairs``.

        Raises:
            EvidenceStateError: not such a blob, another version or slot layout, or tables of
                the wrong shape, negative or not finite. The current tables are kept.
        """
        if len(blob) > MAX_STATE_BYTES:
            raise EvidenceStateError(f"saved evidence: {len(blob)} bytes, at most "
                                     f"{MAX_STATE_BYTES}")
        try:
            with np.load(io.BytesIO(blob), allow_pickle=False) as data:
                arrays = {name: data[name] for name in data.files}
        except (ValueError, OSError, EOFError, KeyError, zipfile.BadZipFile) as error:
            raise EvidenceStateError(f"saved evidence does not decode: {error}") from None
        version = arrays.get("version")
        if version is None or version.shape != (1,) or int(version[0]) != STATE_VERSION:
            raise EvidenceStateError(f"saved evidence: version {version}, expected "
                                     f"{STATE_VERSION}")
        layout = arrays.get("layout")
        if layout is None or layout.shape != self._layout().shape or np.any(
                layout != self._layout()):
            raise EvidenceStateError("saved evidence: another slot layout (vocabulary changed)")
        tables = [[_checked_table(arrays, f"{kind}{k}", like) for k, like in enumerate(held)]
                  for kind, held in (("same", self._same), ("diff", self._diff),
                                     ("values", self._values))]
        pairs = arrays.get("pairs")
        if pairs is None or pairs.shape != (2,):
            raise EvidenceStateError("saved evidence: pair counts missing")
        self._same, self._diff, self._values = (
            [self._bounded(table) for table in kind] for kind in tables)
        self.pairs = {"same": int(pairs[0]), "different": int(pairs[1])}
        self.refresh()

    def _bounded(self, table: np.ndarray) -> np.ndarray:
        total = table.sum()
        return table * (self.max_pairs / total) if total > self.max_pairs else table

    def stats(self) -> dict[str, int]:
        return {"same_pairs": self.pairs["same"], "different_pairs": self.pairs["different"],
                "tracks_remembered": len(self._latest)}


def _checked_table(arrays: dict[str, np.ndarray], name: str, like: np.ndarray) -> np.ndarray:
    """``arrays[name]`` as float64 when it has ``like``'s shape and holds finite counts >= 0."""
    table = arrays.get(name)
    if (table is None or table.shape != like.shape or not np.issubdtype(table.dtype, np.number)
            or not np.all(np.isfinite(table)) or np.any(table < 0)):
        raise EvidenceStateError(f"saved evidence: table {name} is missing, of the wrong shape, "
                                 "negative or not finite")
    return table.astype(np.float64)


def _confusion_prior(near: np.ndarray, marginal: np.ndarray) -> np.ndarray:
    """``(V, V)`` row-stochastic ``C0(b | a)``: a second view of a person says a near value with
    probability ``PRIOR_NEAR`` (shared by the near values), any other value ``b`` at
    ``PRIOR_FAR_RATE`` times its base rate ``pi(b)`` (so a far clash costs ``log
    PRIOR_FAR_RATE`` however rare the values), and repeats the value otherwise."""
    size = near.shape[0]
    confusion = np.zeros((size, size))
    for i in range(size):
        near_row = near[i].copy()
        near_row[i] = False
        far_row = ~near_row
        far_row[i] = False
        confusion[i, far_row] = PRIOR_FAR_RATE * marginal[far_row]
        if near_row.any():
            confusion[i, near_row] = PRIOR_NEAR / near_row.sum()
        confusion[i, i] = 1.0 - confusion[i].sum()
    return confusion
