"""Garment cues of the drawn figures: look-alike garments differ in the pixels, in every view."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from hil.render.figure import FigurePainter
from hil.render.garments import BELTS, belt_for
from hil.world.appearance import make_appearance
from tdsp_core.attributes import PersonAttributes

BASE = PersonAttributes(
    presentation="man", skin_tone="light", hair_color="brown", hair_length="short",
    upper_type="sweater", upper_color="red", upper_pattern="plain", sleeves="long",
    lower_type="trousers", lower_color="navy", shoes_color="black", accessories=frozenset())
VIEWS = {"front": (0.0, 1.0), "back": (0.0, -1.0), "side": (1.0, 0.0)}


def _paint(attributes: PersonAttributes, view: str, scale: float = 120.0) -> np.ndarray:
    appearance = make_appearance(attributes, np.random.default_rng(5))
    painter = FigurePainter(np.random.default_rng(0))
    return painter.paint(appearance, VIEWS[view], 0.0, 0.0, scale, 1.0).bgra


def _with(**slots: object) -> PersonAttributes:
    return dataclasses.replace(BASE, **slots)


def _changed_rows(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Canvas rows (as shares of the canvas height) where two paintings differ clearly."""
    diff = np.abs(a.astype(np.int16) - b.astype(np.int16)).max(axis=2) > 40
    return np.flatnonzero(diff.sum(axis=1) >= 2) / a.shape[0]


@pytest.mark.parametrize("view", sorted(VIEWS))
@pytest.mark.parametrize(("garment", "rows"), [
    ({"upper_type": "hoodie"}, (0.05, 0.25)),  # the hood: beside / behind the neck
    ({"upper_type": "shirt"}, (0.4, 0.55)),  # tucked in under a belt
    ({"upper_type": "jacket"}, (0.45, 0.62)),  # reaches over the hips
    ({"lower_type": "jeans"}, (0.6, 0.85)),  # faded denim at the knees
])
def test_look_alikes_differ_where_the_cue_is(garment: dict, rows: tuple[float, float],
                                             view: str) -> None:
    plain, other = _paint(BASE, view), _paint(_with(**garment), view)
    assert plain.shape == other.shape
    changed = _changed_rows(plain, other)
    inside = changed[(changed >= rows[0]) & (changed <= rows[1])]
    assert inside.size >= 3, (garment, view, changed)


def test_trousers_and_jeans_keep_their_colour_at_the_seat() -> None:
    """The fade starts below the seat: the pelvis, where the colour is named, is unchanged.

    Compared where both paintings are opaque: jeans are a little slimmer than trousers, so the
    legs' outlines differ by a pixel (no longer behind the hands), which is no change of colour."""
    trousers, jeans = _paint(BASE, "front"), _paint(_with(lower_type="jeans"), "front")
    rows = slice(int(0.5 * trousers.shape[0]), int(0.56 * trousers.shape[0]))
    a, b = trousers[rows].astype(np.int16), jeans[rows].astype(np.int16)
    both = (a[:, :, 3] == 255) & (b[:, :, 3] == 255)
    diff = np.abs(a[:, :, :3] - b[:, :, :3]).max(axis=2)
    assert both.mean() > 0.3  # the seat is in these rows
    assert (diff[both] > 40).mean() < 0.01


@pytest.mark.parametrize(("upper", "lower"), [
    ((15, 15, 18), (30, 40, 90)), ((240, 240, 240), (15, 15, 18)), ((150, 100, 55), (20, 20, 22)),
])
def test_belt_stands_out_from_both_garments(upper: tuple, lower: tuple) -> None:
    belt = belt_for(upper, lower)
    assert belt in BELTS
    assert belt != upper and belt != lower


def test_garment_painting_is_deterministic() -> None:
    for garment in ("shirt", "hoodie", "jacket"):
        a = _paint(_with(upper_type=garment), "front")
        b = _paint(_with(upper_type=garment), "front")
        assert a.tobytes() == b.tobytes()
