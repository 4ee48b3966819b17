"""The built-in attribute describer on synthetic crops, colour naming, and bad input."""

from __future__ import annotations

import numpy as np
import pytest

from robot_runtime.config.describer import DescriberConfig
from robot_runtime.perception import colors
from robot_runtime.perception.describers import AttributeDescriber, build_describer
from robot_runtime.perception.textparse import parse_attributes
from tdsp_core.attributes import COLOR_RGB, COLORS, PersonAttributes
from tdsp_core.errors import InputError
from tests.support.person_crops import draw_person

PEOPLE = [
    PersonAttributes(presentation="woman", skin_tone="light", hair_color="brown",
                     hair_length="long", upper_type="t-shirt", upper_color="green",
                     upper_pattern="plain", sleeves="short", lower_type="jeans",
                     lower_color="blue", shoes_color="white"),
    PersonAttributes(presentation="woman", skin_tone="medium", hair_color="black",
                     hair_length="long", upper_type="shirt", upper_color="red",
                     upper_pattern="plain", sleeves="long", lower_type="skirt",
                     lower_color="black", shoes_color="black"),
    PersonAttributes(presentation="man", skin_tone="dark", hair_color="black",
                     hair_length="short", upper_type="sweater", upper_color="black",
                     upper_pattern="plain", sleeves="long", lower_type="trousers",
                     lower_color="black", shoes_color="black"),
    PersonAttributes(presentation="man", skin_tone="light", hair_color="blonde",
                     hair_length="short", upper_type="t-shirt", upper_color="navy",
                     upper_pattern="striped", sleeves="short", lower_type="shorts",
                     lower_color="gray", shoes_color="white"),
    # (beige shorts on light skin are a known blind spot: the two colours are ~11 dE apart)
]


@pytest.mark.parametrize("name", COLORS)
@pytest.mark.parametrize("gain", [0.8, 1.0, 1.15])
def test_vocabulary_colours_name_themselves(name: str, gain: float) -> None:
    rng = np.random.default_rng(1)
    rgb = np.clip(np.array(COLOR_RGB[name]) * gain + rng.normal(0, 3, (200, 3)), 0, 255)
    pixels = rgb[:, ::-1].astype(np.uint8).reshape(-1, 1, 3)
    assert colors.name_color(colors.to_lab(pixels).reshape(-1, 3))[0] == name


@pytest.mark.parametrize(("rgb", "expected"), [
    ((10, 10, 12), "black"), ((30, 40, 95), "navy"), ((245, 245, 245), "white"),
    ((220, 200, 160), "beige"), ((150, 150, 152), "gray"), ((120, 75, 45), "brown"),
])
def test_achromatic_care(rgb: tuple[int, int, int], expected: str) -> None:
    pixels = np.array([[rgb[::-1]]] * 20, dtype=np.uint8)
    assert colors.name_color(colors.to_lab(pixels).reshape(-1, 3))[0] == expected


@pytest.mark.parametrize("person", PEOPLE, ids=lambda p: f"{p.upper_color}-{p.lower_type}")
def test_known_people_are_described(person: PersonAttributes) -> None:
    crop = draw_person(person, height=150, seed=3)
    found = AttributeDescriber(min_slot_confidence=0.0).analyse(crop)[0]  # every decision
    for key in ("upper_color", "lower_color", "sleeves", "hair_color", "upper_pattern"):
        assert getattr(found, key) == getattr(person, key), key
    if person.lower_type in ("shorts", "skirt"):
        assert found.lower_type == person.lower_type


def test_accuracy_on_a_synthetic_cast() -> None:
    from hil.world.appearance import draw_cast

    cast = draw_cast(80, np.random.default_rng(5))
    describer = AttributeDescriber(min_slot_confidence=0.0)  # every decision, none left out
    hits = {"upper_color": 0, "lower_color": 0, "sleeves": 0}
    for i, person in enumerate(cast):
        crop = draw_person(person, height=90 + i % 100, seed=i, gain=0.85 + 0.075 * (i % 5))
        found = describer.analyse(crop)[0]
        for key in hits:
            hits[key] += getattr(found, key) == getattr(person, key)
    for key, count in hits.items():
        assert count / len(cast) >= 0.9, (key, count)


def test_sentence_matches_the_attributes_and_varies_by_view() -> None:
    canonical = AttributeDescriber()
    varied = build_describer(DescriberConfig(phrasing="varied", seed=4, pose="none"))
    texts = set()
    for seed in range(6):
        crop = draw_person(PEOPLE[0], height=140, seed=seed)
        description = canonical.describe(crop)
        assert description.source == "attributes"
        assert parse_attributes(description.text) == description.attributes
        again = varied.describe(crop)
        assert again.text == varied.describe(crop.copy()).text  # same view, same words
        texts.add(again.text)
        said = parse_attributes(again.text).known()
        assert all(description.attributes.known()[k] == v for k, v in said.items())
    assert len(texts) >= 3


@pytest.mark.parametrize("crop", [
    np.zeros((0, 10, 3), np.uint8), np.zeros((50, 20), np.uint8), np.zeros((50, 20, 3), np.float32),
    "not an image", None,
])
def test_bad_crops_are_input_errors(crop: object) -> None:
    with pytest.raises(InputError):
        AttributeDescriber().describe(crop)  # type: ignore[arg-type]


@pytest.mark.parametrize("crop", [np.full((120, 50, 3), 128, np.uint8),
                                  np.zeros((10, 4, 3), np.uint8), np.zeros((200, 1, 3), np.uint8)])
def test_nothing_to_see_stays_unknown(crop: np.ndarray) -> None:
    description = AttributeDescriber().describe(crop)
    assert description.attributes == PersonAttributes()
    assert description.confidence == 0.0


def test_confidence_is_lower_for_small_crops() -> None:
    describer = AttributeDescriber()
    big = describer.analyse(draw_person(PEOPLE[2], height=200, seed=1))[1]
    small = describer.analyse(draw_person(PEOPLE[2], height=60, seed=1))[1]
    assert 0.0 < small < big <= 1.0


def test_never_raises_on_odd_but_valid_crops() -> None:
    rng = np.random.default_rng(0)
    describer = AttributeDescriber(phrasing="varied", seed=1)
    shapes = [(1, 1), (1, 300), (300, 1), (24, 4), (25, 5), (30, 200), (500, 20), (97, 41)]
    for h, w in shapes + [tuple(rng.integers(1, 400, 2)) for _ in range(20)]:
        for crop in (rng.integers(0, 256, (h, w, 3), dtype=np.uint8),
                     np.zeros((h, w, 3), np.uint8), np.full((h, w, 3), 255, np.uint8)):
            description = describer.describe(crop)
            assert 0.0 <= description.confidence <= 1.0
            assert parse_attributes(description.text).known().keys() <= \
                description.attributes.known().keys()


@pytest.mark.parametrize(("rgb", "expected"), [
    ((225, 225, 150), "beige"), ((210, 215, 120), "yellow"), ((200, 210, 140), "beige"),
    ((150, 200, 90), "green"), ((40, 140, 60), "green"),
])
def test_yellowish_garments_are_not_green(rgb: tuple[int, int, int], expected: str) -> None:
    """Yellow gives way to green midway between the sRGB yellow and green hues (~119 deg)."""
    pixels = np.array([[rgb[::-1]]] * 30, dtype=np.uint8)
    assert colors.name_garment(colors.to_lab(pixels).reshape(-1, 3))[0] == expected


def test_a_split_colour_is_not_confident() -> None:
    """Half navy, half blue pixels: either name is a guess (near colours add no support)."""
    navy = colors.to_lab(np.array([[(85, 35, 25)]] * 30, np.uint8)).reshape(-1, 3)
    blue = colors.to_lab(np.array([[(200, 90, 40)]] * 30, np.uint8)).reshape(-1, 3)
    name, share = colors.name_garment(np.concatenate([navy, blue]))
    assert name in ("navy", "blue") and share == pytest.approx(0.5, abs=0.05)


def test_band_path_leaves_out_unsure_target_slots() -> None:
    from hil.world.appearance import draw_cast

    describer = AttributeDescriber()
    everything = AttributeDescriber(min_slot_confidence=0.0)
    left_out = 0
    for i, person in enumerate(draw_cast(40, np.random.default_rng(7))):
        crop = draw_person(person, height=90 + 3 * i, seed=i)
        found, _, slots = describer.analyse_slots(crop)
        every, _, every_slots = everything.analyse_slots(crop)
        for slot in ("upper_color", "lower_color", "sleeves", "lower_type"):
            if getattr(found, slot) is not None:
                assert slots[slot] >= 0.5 and getattr(found, slot) == getattr(every, slot)
            elif getattr(every, slot) is not None:
                assert every_slots[slot] < 0.5
                left_out += 1
    assert left_out > 0  # some evidence is always weak among 40 people


@pytest.mark.parametrize(("evidence", "expected"), [
    (0.0, 0.0), (0.3, 0.25), (0.6, 0.5), (0.8, 0.75), (1.0, 1.0), (1.5, 1.0),
])
def test_calibrated_confidence(evidence: float, expected: float) -> None:
    from robot_runtime.perception.describers.seen import calibrated

    assert calibrated(evidence, (0.6, 1.0)) == pytest.approx(expected)
