"""Learned slot evidence: priors, what same-track and co-visible pairs teach, bounds, and the
engine using it (a confusion the describer makes often stops fragmenting a person)."""

from __future__ import annotations

import numpy as np

from robot_runtime.clustering.evidence import MAX_LLR, SlotEvidence
from robot_runtime.clustering.similarity import AttributeSpace
from tdsp_core.attributes import PersonAttributes as PA
from tdsp_core.votes import votes_of

SPACE = AttributeSpace()
COLORS = SPACE.slot_blocks()


def _llr(evidence: SlotEvidence, slot: str, a: str, b: str) -> float:
    from tdsp_core.attributes import VOCABULARY

    k = next(i for i, block in enumerate(evidence._blocks) if block[0] == slot)
    values = VOCABULARY[slot]
    return float(evidence.slot_llr(k)[values.index(a), values.index(b)])


def _encoded(**slots: str) -> np.ndarray:
    return SPACE.encode(votes_of(PA(**slots)))  # type: ignore[arg-type]


def test_the_prior_rewards_equal_values_and_punishes_far_colours_more_than_near_ones() -> None:
    evidence = SlotEvidence(SPACE)
    same = _llr(evidence, "upper_color", "green", "green")
    near = _llr(evidence, "upper_color", "navy", "black")
    far = _llr(evidence, "upper_color", "green", "red")
    assert same > 1.0
    assert far < near
    assert far < -1.5
    assert -MAX_LLR <= far and same <= MAX_LLR


def test_same_track_pairs_teach_a_confusion_and_it_stops_costing() -> None:
    evidence = SlotEvidence(SPACE, prior_strength=20.0)
    before = _llr(evidence, "upper_color", "gray", "beige")
    assert before < -1.5  # gray / beige are not near in the vocabulary
    for track in range(60):  # this robot's describer calls one shirt gray, then beige
        evidence.observe(("r1", track), _encoded(upper_color="gray"))
        evidence.observe(("r1", track), _encoded(upper_color="beige"))
    after = _llr(evidence, "upper_color", "gray", "beige")
    assert after > 0.0
    # A clash it never saw stays strong evidence against.
    assert _llr(evidence, "upper_color", "green", "red") < -1.5
    assert evidence.stats()["same_pairs"] == 60


def test_co_visible_pairs_make_a_common_value_weak_evidence() -> None:
    evidence = SlotEvidence(SPACE, prior_strength=20.0)
    for track in range(0, 200, 2):  # many different people in black, two at a time
        evidence.observe(("r1", track), _encoded(upper_color="black"))
        evidence.observe(("r1", track + 1), _encoded(upper_color="black"),
                         co_visible=[("r1", track)])
    # A rare value shared is still strong evidence; the common one says little.
    assert _llr(evidence, "upper_color", "black", "black") < 0.5
    assert _llr(evidence, "upper_color", "green", "green") > 1.5
    assert evidence.stats()["different_pairs"] == 100


def test_memory_is_bounded() -> None:
    evidence = SlotEvidence(SPACE, max_pairs=100.0, max_tracks=8)
    for track in range(500):
        evidence.observe(("r1", track % 50), _encoded(upper_color="red", lower_color="blue"),
                         co_visible=[("r1", (track + 1) % 50)])
    assert evidence.stats()["tracks_remembered"] == 8
    assert all(table.sum() <= 100.0 + 1e-6 for table in evidence._same + evidence._diff)


def _block(evidence: SlotEvidence, slot: str) -> int:
    return next(i for i, block in enumerate(evidence._blocks) if block[0] == slot)


def test_the_value_marginal_is_bounded_and_follows_recent_views() -> None:
    from tdsp_core.attributes import VOCABULARY

    evidence = SlotEvidence(SPACE, prior_strength=10.0, max_pairs=200.0)
    k = _block(evidence, "upper_color")
    black, green = (VOCABULARY["upper_color"].index(v) for v in ("black", "green"))
    for track in range(5_000):  # a long day of black shirts
        evidence.observe(("r1", track), _encoded(upper_color="black"))
    assert all(values.sum() <= 200.0 + 1e-6 for values in evidence._values)
    assert evidence.marginal(k)[black] > 0.9
    for track in range(600):  # then the light (or the crowd) changes: green everywhere
        evidence.observe(("r2", track), _encoded(upper_color="green"))
    marginal = evidence.marginal(k)
    assert marginal[green] > 0.8  # without the decay: 600 / 5,600 views, about 0.11
    assert marginal[black] < 0.1
    assert evidence._values[k].sum() <= 200.0 + 1e-6


def test_one_view_each_scores_the_pair_llr_and_unknown_slots_nothing() -> None:
    evidence = SlotEvidence(SPACE)
    a, b = _encoded(upper_color="green"), _encoded(upper_color="green", lower_color="blue")
    expected = (SPACE.slot_weight("upper_color") * _llr(evidence, "upper_color", "green", "green")
                / SPACE.total_weight)
    assert np.isclose(float(evidence.agreement(a, b)[0, 0]), expected, rtol=1e-4)


def test_a_mixed_vote_that_holds_the_other_value_is_not_a_clash() -> None:
    evidence = SlotEvidence(SPACE)
    mixed = SPACE.encode({"upper_color": {"green": 3.0, "red": 1.0, "black": 1.0}})
    green, blue = _encoded(upper_color="green"), _encoded(upper_color="blue")
    assert float(evidence.agreement(mixed, green)[0, 0]) > 0.0
    assert float(evidence.agreement(mixed, blue)[0, 0]) < 0.0
    pairwise_mean = 0.6 * _llr(evidence, "upper_color", "green", "green") + 0.4 * _llr(
        evidence, "upper_color", "red", "green")  # the expectation of LLRs: far lower
    assert float(evidence.agreement(mixed, green)[0, 0]) * SPACE.total_weight > pairwise_mean


def test_a_weighted_encoding_scales_an_unsure_slot() -> None:
    votes = votes_of(PA(upper_color="red", lower_color="blue"), 1.0,
                     {"upper_color": 0.4, "lower_color": 1.0})
    vector = SPACE.encode(votes, weighted=True)
    assert np.isclose(vector.max(), 1.0) and np.isclose(sorted(set(vector.tolist()))[-2], 0.4)
