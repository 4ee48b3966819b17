"""Slot-wise attribute agreement: unknown neutral, colour conflicts strong, near colours neutral."""

from __future__ import annotations

import numpy as np
import pytest

from robot_runtime.clustering.similarity import AttributeSpace, top_attributes
from robot_runtime.perception.textparse import parse_attributes
from tdsp_core.attributes import PersonAttributes as PA
from tdsp_core.votes import add_votes, merge_votes, votes_of

SPACE = AttributeSpace(conflict_penalty=2.0)


def agree(a: PA, b: PA) -> float:
    return float(SPACE.agreement(SPACE.encode_attributes(a), SPACE.encode_attributes(b))[0, 0])


def test_identical_full_description_agrees_fully() -> None:
    full = PA(
        presentation="woman",
        skin_tone="light",
        hair_color="brown",
        hair_length="long",
        upper_type="t-shirt",
        upper_color="green",
        upper_pattern="plain",
        sleeves="short",
        lower_type="skirt",
        lower_color="black",
        shoes_color="white",
        accessories=frozenset({"backpack"}),
    )
    assert agree(full, full) == pytest.approx(1.0, abs=1e-5)


def test_unknown_is_neutral() -> None:
    assert agree(PA(upper_color="green"), PA(lower_color="black")) == 0.0
    assert agree(PA(), PA(upper_color="red")) == 0.0


@pytest.mark.parametrize(
    ("a", "b", "sign"),
    [
        (PA(upper_color="green"), PA(upper_color="green"), 1),
        (PA(upper_color="navy"), PA(upper_color="blue"), 0),  # easily confused: neutral
        (PA(upper_color="green"), PA(upper_color="red"), -1),
        (PA(upper_type="t-shirt"), PA(upper_type="shirt"), 0),  # near garment types
        (PA(upper_type="t-shirt"), PA(upper_type="dress"), -1),
    ],
)
def test_slot_verdicts(a: PA, b: PA, sign: int) -> None:
    assert np.sign(round(agree(a, b), 6)) == sign


def test_colour_conflict_outweighs_a_match() -> None:
    """A red vs green shirt outweighs agreeing on trousers' colour and type."""
    a = PA(upper_color="green", lower_color="black", lower_type="trousers")
    b = PA(upper_color="red", lower_color="black", lower_type="trousers")
    c = PA(upper_color="green", lower_color="black", lower_type="trousers")
    assert agree(a, b) < 0 < agree(a, c)


def test_synonyms_agree_through_the_parser() -> None:
    a = parse_attributes("a lady in a crimson tee and dark jeans")
    b = parse_attributes("a woman wearing a red t-shirt")
    assert agree(a, b) > 0


def test_votes_are_weighted_distributions() -> None:
    votes = votes_of(PA(upper_color="red"), 1.0)
    add_votes(votes, PA(upper_color="red"), 1.0)
    add_votes(votes, PA(upper_color="green"), 1.0)
    encoded = SPACE.encode(votes)
    red_score = float(
        SPACE.agreement(encoded, SPACE.encode_attributes(PA(upper_color="red")))[0, 0]
    )
    green_score = float(
        SPACE.agreement(encoded, SPACE.encode_attributes(PA(upper_color="green")))[0, 0]
    )
    assert red_score > green_score
    assert top_attributes(votes).upper_color == "red"


def test_accessories_votes_and_consensus() -> None:
    votes = votes_of(PA(accessories=frozenset({"backpack"})))
    add_votes(votes, PA(accessories=frozenset({"backpack", "hat"})))
    add_votes(votes, PA(accessories=frozenset()))
    assert top_attributes(votes).accessories == frozenset({"backpack"})
    assert top_attributes(votes_of(PA())).accessories is None


def test_merge_votes_sums_and_leaves_inputs() -> None:
    a = votes_of(PA(upper_color="red"))
    b = votes_of(PA(upper_color="red", lower_color="black"))
    merged = merge_votes(a, b)
    assert merged["upper_color"]["red"] == 2.0 and merged["lower_color"]["black"] == 1.0
    assert a == {"upper_color": {"red": 1.0}}


def test_explain_names_matched_and_conflicted_slots() -> None:
    query = votes_of(PA(presentation="woman", upper_color="green", upper_type="t-shirt"))
    cluster = votes_of(PA(presentation="woman", upper_color="red", upper_type="t-shirt"))
    matched, conflicted = SPACE.explain(query, cluster)
    assert {v.slot for v in matched} == {"presentation", "upper_type"}
    assert [(v.slot, v.value, v.cluster_value) for v in conflicted] == [
        ("upper_color", "green", "red")
    ]


def test_explain_does_not_call_mixed_votes_that_lead_alike_a_conflict() -> None:
    """Mixed votes that lead with the same value may score below 0 (every minority vote
    counts against), but "differ hair_color brown/brown" would tell the user nothing."""
    query = {"hair_color": {"brown": 0.6, "black": 0.4}, "upper_color": {"red": 1.0}}
    cluster = {"hair_color": {"brown": 0.6, "gray": 0.4}, "upper_color": {"green": 1.0}}
    matched, conflicted = SPACE.explain(query, cluster)
    assert [(v.slot, v.value, v.cluster_value) for v in conflicted] == [
        ("upper_color", "red", "green")
    ]
    assert "hair_color" not in {v.slot for v in matched}


def test_agreement_is_vectorized_and_symmetric() -> None:
    rows = np.stack(
        [SPACE.encode_attributes(PA(upper_color=c)) for c in ("red", "green", "navy", "blue")]
    )
    matrix = SPACE.agreement(rows, rows)
    assert matrix.shape == (4, 4)
    assert np.allclose(matrix, matrix.T)
