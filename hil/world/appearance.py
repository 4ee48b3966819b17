"""People's appearance: ground-truth attributes from a realistic distribution, and their colours.

Garment colours follow what a conference crowd wears: dark colours (black, navy, gray) are common,
so that among 50 people several look alike. Every cast starts with the paper's three query
people (ids 0, 1, 2, see :data:`QUERY_PEOPLE`); random people never match a query signature
exactly, so each query has exactly one right answer. A dress is recorded as ``upper_type="dress"``
with ``lower_type="skirt"`` in the same colour (the schema has no "none" lower garment).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from hil.world.state import RGB, Appearance
from tdsp_core.attributes import COLOR_RGB, HAIR_RGB, SKIN_RGB, PersonAttributes

#: The paper's three text queries and the person id that answers each.
QUERY_PEOPLE: Mapping[str, int] = {
    "a lady with a green t-shirt": 0,
    "a person with red shirt and black skirt": 1,
    "a person with a black outfit": 2,
}

UPPER_COLORS = {"black": 20, "white": 12, "gray": 12, "navy": 11, "blue": 9, "red": 5,
                "green": 5, "beige": 5, "brown": 4, "purple": 3, "pink": 4, "yellow": 3,
                "orange": 2}
LOWER_COLORS = {"black": 30, "navy": 18, "blue": 18, "gray": 12, "beige": 10, "brown": 6,
                "white": 3, "green": 1, "red": 1, "purple": 1}
SHOE_COLORS = {"black": 38, "white": 28, "gray": 10, "brown": 12, "beige": 4, "navy": 4,
               "red": 2, "blue": 2}
#: Trousers (chinos, slacks, suit trousers) in their own common colours: few are blue.
TROUSERS_COLORS = {"black": 32, "navy": 20, "gray": 18, "beige": 13, "brown": 8, "blue": 5,
                   "white": 2, "green": 1, "red": 1}
JEANS_COLORS = {"blue": 50, "navy": 25, "black": 20, "gray": 5}
#: Denim washes (sRGB) by colour name: indigo from light stone wash to dark rinse and raw
#: denim, black and gray denim. Denim blue is a dull, grayish indigo (CIELAB chroma ~20-35),
#: not the saturated blue of dyed cotton; people call the light and mid washes blue and the
#: darkest navy. :mod:`hil.render.denim` paints the wear, grain and seams.
DENIM_WASHES: dict[str, tuple[RGB, ...]] = {
    "blue": ((125, 150, 185), (95, 122, 165), (72, 100, 148), (55, 80, 128)),
    "navy": ((40, 50, 85), (30, 38, 68)),
    "black": ((40, 40, 46), (55, 55, 62)),
    "gray": ((110, 112, 120), (88, 90, 97)),
}
UPPER_TYPES = {"woman": {"t-shirt": 30, "shirt": 18, "hoodie": 8, "sweater": 15, "jacket": 14,
                         "dress": 15},
               "man": {"t-shirt": 33, "shirt": 25, "hoodie": 12, "sweater": 14, "jacket": 16}}
LOWER_TYPES = {"woman": {"trousers": 35, "jeans": 35, "shorts": 5, "skirt": 25},
               "man": {"trousers": 45, "jeans": 45, "shorts": 10}}
HAIR = {"black": 35, "brown": 38, "blonde": 14, "red": 4, "gray": 9}
SKIN = {"light": 50, "medium": 32, "dark": 18}
ACCESSORY_CHANCE = {"backpack": 0.2, "handbag": 0.12, "hat": 0.06}
PLURAL = {"trousers", "jeans", "shorts"}


def _choice(rng: np.random.Generator, weights: Mapping[str, float]) -> str:
    names = list(weights)
    p = np.array([weights[n] for n in names], dtype=np.float64)
    return names[int(rng.choice(len(names), p=p / p.sum()))]


def random_attributes(rng: np.random.Generator) -> PersonAttributes:
    """One random conference visitor."""
    presentation = "woman" if rng.random() < 0.45 else "man"
    upper_type = _choice(rng, UPPER_TYPES[presentation])
    upper_color = _choice(rng, UPPER_COLORS)
    if upper_type == "dress":
        lower_type, lower_color = "skirt", upper_color
    else:
        lower_type = _choice(rng, LOWER_TYPES[presentation])
        colours = {"jeans": JEANS_COLORS, "trousers": TROUSERS_COLORS}.get(lower_type,
                                                                           LOWER_COLORS)
        lower_color = _choice(rng, colours)
    sleeves = {"t-shirt": "short", "hoodie": "long", "sweater": "long", "jacket": "long"}.get(
        upper_type, "long" if rng.random() < 0.6 else "short")
    pattern = ("striped" if upper_type in ("t-shirt", "shirt", "sweater") and rng.random() < 0.1
               else "plain")
    long_hair = rng.random() < (0.7 if presentation == "woman" else 0.08)
    accessories = frozenset(a for a, p in ACCESSORY_CHANCE.items()
                            if rng.random() < (p if a != "handbag" or presentation == "woman"
                                               else p / 4))
    return PersonAttributes(
        presentation=presentation, skin_tone=_choice(rng, SKIN), hair_color=_choice(rng, HAIR),
        hair_length="long" if long_hair else "short", upper_type=upper_type,
        upper_color=upper_color, upper_pattern=pattern, sleeves=sleeves, lower_type=lower_type,
        lower_color=lower_color, shoes_color=_choice(rng, SHOE_COLORS), accessories=accessories,
    )


def matches_query(attrs: PersonAttributes) -> bool:
    """True for anyone who would also answer one of the paper's three queries."""
    green_tee = (attrs.presentation == "woman" and attrs.upper_type == "t-shirt"
                 and attrs.upper_color == "green")
    red_black = (attrs.upper_type == "shirt" and attrs.upper_color == "red"
                 and attrs.lower_type == "skirt" and attrs.lower_color == "black")
    all_black = attrs.upper_color == attrs.lower_color == "black"
    return green_tee or red_black or all_black


def query_attributes(rng: np.random.Generator) -> list[PersonAttributes]:
    """The three query people, in :data:`QUERY_PEOPLE` order; free slots drawn from ``rng``."""
    base = [random_attributes(rng) for _ in range(3)]
    green = PersonAttributes(**{**_slots(base[0]), "presentation": "woman",
                                "upper_type": "t-shirt", "upper_color": "green",
                                "upper_pattern": "plain", "sleeves": "short",
                                "lower_type": "jeans", "lower_color": "blue"})
    red = PersonAttributes(**{**_slots(base[1]), "presentation": "woman", "upper_type": "shirt",
                              "upper_color": "red", "upper_pattern": "plain", "lower_type": "skirt",
                              "lower_color": "black"})
    upper = ("t-shirt", "hoodie", "sweater", "jacket")[int(rng.integers(4))]
    black = PersonAttributes(**{**_slots(base[2]), "upper_type": upper, "upper_color": "black",
                                "upper_pattern": "plain", "lower_type": "trousers",
                                "lower_color": "black", "shoes_color": "black",
                                "sleeves": "short" if upper == "t-shirt" else "long"})
    return [green, red, black]


def _slots(attrs: PersonAttributes) -> dict[str, Any]:
    return {key: getattr(attrs, key) for key in attrs.to_dict()}


def draw_cast(count: int, rng: np.random.Generator,
              exclude: frozenset[PersonAttributes] = frozenset()) -> list[PersonAttributes]:
    """``count`` (>= 3) people: the three query people first, then random non-query people.

    Nobody in ``exclude`` is drawn (the evaluation casts, for a world that is not evaluated:
    :mod:`hil.seeds`); with nothing excluded the draws are those of every earlier version.
    """
    cast = query_attributes(rng)
    while any(person in exclude for person in cast):
        cast = query_attributes(rng)
    while len(cast) < count:
        attrs = random_attributes(rng)
        if not matches_query(attrs) and attrs not in exclude:
            cast.append(attrs)
    return cast[:count]


def describe(attrs: PersonAttributes) -> str:
    """The canonical reference sentence, e.g. ``"a woman with long brown hair in a green t-shirt,
    blue jeans and white shoes"``."""
    hair = f"{attrs.hair_length} {attrs.hair_color} hair"
    pattern = "striped " if attrs.upper_pattern == "striped" else ""
    sleeves = ""
    if attrs.upper_type in ("shirt", "dress"):
        sleeves = "short-sleeved " if attrs.sleeves == "short" else "long-sleeved "
    upper = f"a {sleeves}{pattern}{attrs.upper_color} {attrs.upper_type}"
    parts = [upper]
    if attrs.upper_type != "dress":
        lower = f"{attrs.lower_color} {attrs.lower_type}"
        parts.append(lower if attrs.lower_type in PLURAL else f"a {lower}")
    parts.append(f"{attrs.shoes_color} shoes")
    text = f"a {attrs.presentation} with {hair} in {', '.join(parts[:-1])} and {parts[-1]}"
    extras = sorted(attrs.accessories or ())
    carried = [f"a {a}" for a in extras if a != "hat"]
    if carried:
        text += f", carrying {' and '.join(carried)}"
    if "hat" in extras:
        text += ", wearing a hat"
    return text


def _srgb_to_lab(rgb: np.ndarray) -> np.ndarray:
    c = rgb.astype(np.float64) / 255.0
    lin = np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)
    m = np.array([[0.4124, 0.3576, 0.1805], [0.2126, 0.7152, 0.0722], [0.0193, 0.1192, 0.9505]])
    xyz = lin @ m.T / np.array([0.95047, 1.0, 1.08883])
    f = np.where(xyz > 216 / 24389, np.cbrt(xyz), (24389 / 27 * xyz + 16) / 116)
    return np.stack([116 * f[..., 1] - 16, 500 * (f[..., 0] - f[..., 1]),
                     200 * (f[..., 1] - f[..., 2])], axis=-1)


_NAMES = list(COLOR_RGB)
_LAB = _srgb_to_lab(np.array([COLOR_RGB[n] for n in _NAMES]))


def nearest_color_name(rgb: Sequence[int] | np.ndarray) -> str:
    """The garment colour name nearest to ``rgb`` in CIELAB (what a describer would say)."""
    lab = _srgb_to_lab(np.asarray(rgb)[None, :])
    return _NAMES[int(np.argmin(((_LAB - lab) ** 2).sum(axis=1)))]


def garment_rgb(name: str, rng: np.random.Generator, jitter: int = 14) -> RGB:
    """A shade of the named colour that is still nearest to that name."""
    base = np.array(COLOR_RGB[name])
    for _ in range(8):
        shade = np.clip(base + rng.integers(-jitter, jitter + 1, size=3), 0, 255)
        if nearest_color_name(shade) == name:
            return (int(shade[0]), int(shade[1]), int(shade[2]))
    return (int(base[0]), int(base[1]), int(base[2]))


def denim_rgb(name: str, rng: np.random.Generator, jitter: int = 8) -> RGB:
    """A denim wash of the named jeans colour (:data:`DENIM_WASHES`), a little varied. Not
    checked against the palette: a mid-blue wash is nearest the palette's navy, yet blue is
    what people call it (and what a describer should say)."""
    washes = DENIM_WASHES[name]
    return _tone(washes[int(rng.integers(len(washes)))], rng, jitter)


def _lower_rgb(attrs: PersonAttributes, upper: RGB, rng: np.random.Generator) -> RGB:
    """The lower garment's colour: the dress's, a denim wash for jeans, else a shade."""
    if attrs.upper_type == "dress":
        return upper
    if attrs.lower_type == "jeans" and attrs.lower_color in DENIM_WASHES:
        return denim_rgb(attrs.lower_color, rng)
    return garment_rgb(attrs.lower_color or "black", rng)


def _tone(base: tuple[int, int, int], rng: np.random.Generator, jitter: int) -> RGB:
    shade = np.clip(np.array(base) + rng.integers(-jitter, jitter + 1, size=3), 0, 255)
    return (int(shade[0]), int(shade[1]), int(shade[2]))


def make_appearance(attrs: PersonAttributes, rng: np.random.Generator) -> Appearance:
    """Exact colours, height and build for a person with ``attrs``."""
    woman = attrs.presentation == "woman"
    height = float(np.clip(rng.normal(1.65 if woman else 1.77, 0.065), 1.5, 1.95))
    stripe = None
    if attrs.upper_pattern == "striped":
        light_garment = attrs.upper_color in ("white", "beige")
        stripe = garment_rgb("navy" if light_garment else "white", rng)
    accessory = garment_rgb(_choice(rng, {"black": 5, "brown": 2, "navy": 2, "red": 1}), rng)
    if not (attrs.upper_color and attrs.lower_color and attrs.shoes_color and attrs.skin_tone
            and attrs.hair_color):
        raise ValueError(f"ground-truth attributes must be complete, got {attrs}")
    upper = garment_rgb(attrs.upper_color, rng)
    build = float(rng.uniform(0.85, 1.15)) * (0.93 if woman else 1.0)
    return Appearance(
        attributes=attrs, height_m=height, build=build,
        skin_rgb=_tone(SKIN_RGB[attrs.skin_tone], rng, 10),
        hair_rgb=_tone(HAIR_RGB[attrs.hair_color], rng, 10),
        upper_rgb=upper, stripe_rgb=stripe,
        lower_rgb=_lower_rgb(attrs, upper, rng),
        shoes_rgb=garment_rgb(attrs.shoes_color, rng), accessory_rgb=accessory,
    )
