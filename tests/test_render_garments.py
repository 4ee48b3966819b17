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
    ({"lower_type": "jeans"}, (0.6, 0.85)),  # denim: its wash, worn at the thighs and knees
])
def test_look_alikes_differ_where_the_cue_is(garment: dict, rows: tuple[float, float],
                                             view: str) -> None:
    plain, other = _paint(BASE, view), _paint(_with(**garment), view)
    assert plain.shape == other.shape
    changed = _changed_rows(plain, other)
    inside = changed[(changed >= rows[0]) & (changed <= rows[1])]
    assert inside.size >= 3, (garment, view, changed)


def _rows_brightness(bgra: np.ndarray, lo: float, hi: float) -> float:
    rows = bgra[int(lo * bgra.shape[0]):int(hi * bgra.shape[0])]
    opaque = rows[:, :, 3] == 255
    return float(rows[:, :, :3].astype(np.float32).mean(axis=2)[opaque].mean())


@pytest.mark.parametrize("view", ["front", "back"])
def test_jeans_wear_broadly_at_the_knees_trousers_are_even(view: str) -> None:
    """Denim in one wash painted as jeans and as trousers: the jeans are lighter over the lower
    thighs and knees than on the shins (worn indigo), the trousers are not; the seat, where
    the fading has not reached, keeps the wash's colour."""
    jeans_look = make_appearance(_with(lower_type="jeans"), np.random.default_rng(5))
    trousers_look = dataclasses.replace(jeans_look, attributes=_with(lower_type="trousers"))
    painter = FigurePainter(np.random.default_rng(0))
    jeans, trousers = (painter.paint(look, VIEWS[view], 0.0, 0.0, 120.0, 1.0).bgra
                       for look in (jeans_look, trousers_look))

    def wear(bgra: np.ndarray) -> float:  # knees over shins
        return _rows_brightness(bgra, 0.62, 0.72) / _rows_brightness(bgra, 0.8, 0.88)

    assert wear(jeans) > wear(trousers) + 0.05
    seat = (_rows_brightness(jeans, 0.5, 0.56), _rows_brightness(trousers, 0.5, 0.56))
    assert abs(seat[0] - seat[1]) < 0.05 * seat[1]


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
