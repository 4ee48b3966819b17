"""Colour naming in CIELAB onto the shared vocabulary (``COLOR_RGB``, ``HAIR_RGB``, ``SKIN_RGB``).

Pixels are named one by one and a region's colour is the vote winner, which is robust to shading,
small occluders and leftover background. A pixel takes the nearest vocabulary colour in CIELAB
(CIE76), the same rule the HIL world uses to decide what a garment shade is called, so "navy vs
black" and "beige vs white" are settled by distance to those references rather than by ad-hoc
thresholds. Neutral pixels (chroma below ``NEUTRAL_CHROMA``) are black / gray / white by ``L*``
alone, so sensor noise on a gray never turns it navy or beige. (Measured on rendered HIL crops:
plain CIE76 named upper/lower garments right 85 % / 87 % of the time, versus 74 % / 72 % for an
earlier scheme that decided achromatic pixels first by relative chroma.)

Garments measured on body parts (the pose describer, :mod:`.describers.seen`) are named by
:func:`name_garment` instead: hue angle, chroma and lightness bins, the way people name colours,
not the distance to a palette the HIL world also renders from.

Adapter module: uses cv2 for the colour conversion.
The light's colour is discounted first by :func:`white_balance` (both describer paths).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Final

import cv2
import numpy as np

from tdsp_core.attributes import COLOR_RGB, COLORS, HAIR_RGB, SKIN_RGB

ACHROMATIC: Final[tuple[str, ...]] = ("black", "gray", "white")
#: Chroma below which a pixel is neutral: named black / gray / white by ``L*`` alone.
NEUTRAL_CHROMA: Final[float] = 4.0
#: Relative chroma ``C*/(L*+10)`` under which hair is gray or black (hair has no white).
ACHROMATIC_RATIO: Final[float] = 0.13
#: ``L*`` bounds of gray for neutral pixels: midway between black/gray and gray/white references.
BLACK_MAX_L: Final[float] = 31.0
WHITE_MIN_L: Final[float] = 73.0
#: Skin: hue angle [deg] and relative chroma windows (pale skin under bright light is ~0.08).
SKIN_HUE: Final[tuple[float, float]] = (15.0, 85.0)
SKIN_RATIO: Final[tuple[float, float]] = (0.07, 0.75)
#: Weight of ``L*`` in colour distances (1: plain CIE76, the world's own naming rule).
L_WEIGHT: Final[float] = 1.0
#: White balance on the background around a person (:func:`white_balance`).
MIN_BACKGROUND_PIXELS: Final[int] = 200  # fewer: no white balance
MAX_WB_GAIN: Final[float] = 1.3  # per-channel gain limit either way (camera casts reach 25 %)
#: Share of the estimated cast that is removed (gains raised to this power): a background is
#: seldom truly gray (warm walls, a tinted floor), so a full gray-world correction paints the
#: garments in the background's complementary colour; chromatic adaptation in vision is
#: incomplete too (CIECAM02's degree of adaptation). 0.5 was best of 0.35-1.0 on HIL tuning
#: seeds 1001-1009 (odd), the real set unchanged (the pose describer).
ADAPTATION: Final[float] = 0.5
#: Minkowski norm of the background pixels estimating the light (1: gray world, large: the
#: brightest pixels): 3 weighs lit wall and floor more than shadows.
LIGHT_NORM: Final[float] = 3.0
MAX_BACKGROUND_CHROMA: Final[float] = 25.0  # a more colourful background (grass) is not gray


def to_lab(bgr: np.ndarray) -> np.ndarray:
    """BGR uint8 ``(..., 3)`` -> float32 CIELAB ``(..., 3)``, ``L*`` in [0, 100]."""
    shape = bgr.shape
    flat = np.ascontiguousarray(bgr.reshape(-1, 1, 3), dtype=np.uint8)
    lab = cv2.cvtColor(flat.astype(np.float32) * (1.0 / 255.0), cv2.COLOR_BGR2Lab)
    return lab.reshape(shape).astype(np.float32)


def lab_distance(lab: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """CIE76 distance of Lab pixels ``(..., 3)`` to a colour broadcast against them ``(..., 3)``
    -> ``(...)``: ``np.linalg.norm(lab - reference, axis=-1)``, bit for bit (the same squares
    summed in the same order), three times faster on a crop (no reduction over a length-3 axis).
    """
    diff = lab - reference
    diff *= diff
    total = diff[..., 0] + diff[..., 1]
    total += diff[..., 2]
    return np.sqrt(total, out=total)


def white_balance(image: np.ndarray, background: np.ndarray) -> np.ndarray:
    """Discount the light's colour, estimated on the background around a person.

    Gains from the background pixels (their ``LIGHT_NORM`` Minkowski mean per channel), green
    fixed, clamped to ``MAX_WB_GAIN`` and applied to the power ``ADAPTATION``; none when the
    background is itself coloured (``MAX_BACKGROUND_CHROMA``) or too small.

    Args:
        image: ``(H, W, 3)`` uint8 BGR; background: ``(H, W)`` bool.

    Returns:
        ``(H, W, 3)`` uint8 BGR (``image`` itself when nothing is corrected).
    """
    pixels = image[background].astype(np.float32)
    if pixels.shape[0] < MIN_BACKGROUND_PIXELS:
        return image
    mean = np.maximum((pixels**LIGHT_NORM).mean(axis=0) ** (1.0 / LIGHT_NORM), 8.0)
    tint = to_lab(mean.astype(np.uint8)[None, :])[0]
    if float(np.hypot(tint[1], tint[2])) > MAX_BACKGROUND_CHROMA:
        return image  # a coloured background (grass, a painted wall) is no gray reference
    gains = np.clip(mean[1] / mean, 1.0 / MAX_WB_GAIN, MAX_WB_GAIN) ** ADAPTATION
    return np.clip(image.astype(np.float32) * gains, 0, 255).astype(np.uint8)


def rgb_to_lab(rgb: tuple[int, int, int]) -> np.ndarray:
    """One sRGB triple -> ``(3,)`` float32 CIELAB."""
    return to_lab(np.array([[rgb[::-1]]], dtype=np.uint8))[0, 0]


def _table(colors: Mapping[str, tuple[int, int, int]]) -> np.ndarray:
    return np.stack([rgb_to_lab(rgb) for rgb in colors.values()])


COLOR_LAB: Final[np.ndarray] = _table(COLOR_RGB)  # (13, 3), rows in COLORS order
HAIR_NAMES: Final[tuple[str, ...]] = tuple(HAIR_RGB)
HAIR_LAB: Final[np.ndarray] = _table(HAIR_RGB)
SKIN_NAMES: Final[tuple[str, ...]] = tuple(SKIN_RGB)
SKIN_LAB: Final[np.ndarray] = _table(SKIN_RGB)
_BLACK, _GRAY, _WHITE = (COLORS.index(n) for n in ACHROMATIC)


def relative_chroma(lab: np.ndarray) -> np.ndarray:
    """``C* / (L* + 10)`` of ``(N, 3)`` Lab pixels -> ``(N,)``."""
    return np.hypot(lab[:, 1], lab[:, 2]) / (lab[:, 0] + 10.0)


def squared_distances(lab: np.ndarray, table: np.ndarray, l_weight: float = 1.0) -> np.ndarray:
    """Squared CIE76 distances, ``L*`` differences weighted: ``(N, 3)`` pixels x ``(K, 3)``
    references -> ``(N, K)``.

    Channel by channel on ``(N, K)`` arrays, summed L, a, b in that order: the numbers of
    ``einsum`` over an ``(N, K, 3)`` difference, bit for bit, four times faster.
    """
    light = (lab[:, 0:1] - table[:, 0]) * l_weight
    a = lab[:, 1:2] - table[:, 1]
    b = lab[:, 2:3] - table[:, 2]
    light *= light
    a *= a
    b *= b
    light += a
    light += b
    return light


def classify_pixels(lab: np.ndarray) -> np.ndarray:
    """Name every pixel: ``(N, 3)`` Lab -> ``(N,)`` int indices into ``COLORS``.

    Nearest reference in CIELAB (CIE76), except that neutral pixels (chroma below
    ``NEUTRAL_CHROMA``) are black / gray / white by lightness alone, so noise on a gray never
    makes it navy or beige.
    """
    lab = lab.reshape(-1, 3)
    if lab.shape[0] == 0:
        return np.zeros(0, dtype=np.int64)
    nearest = np.argmin(squared_distances(lab, COLOR_LAB, L_WEIGHT), axis=1)
    light = lab[:, 0]
    gray_level = np.where(light < BLACK_MAX_L, _BLACK, np.where(light > WHITE_MIN_L, _WHITE, _GRAY))
    neutral = np.hypot(lab[:, 1], lab[:, 2]) < NEUTRAL_CHROMA
    return np.where(neutral, gray_level, nearest)


def _achromatic(lab: np.ndarray) -> np.ndarray:
    chroma = np.hypot(lab[:, 1], lab[:, 2])
    return (chroma < NEUTRAL_CHROMA) | (chroma / (lab[:, 0] + 10.0) < ACHROMATIC_RATIO)


def vote(labels: np.ndarray, size: int) -> np.ndarray:
    """Share of each label: ``(N,)`` ints in ``[0, size)`` -> ``(size,)`` floats summing to 1."""
    counts = np.bincount(labels, minlength=size).astype(np.float64)
    total = counts.sum()
    return counts / total if total else counts


def name_color(lab: np.ndarray, min_pixels: int = 12) -> tuple[str | None, float]:
    """The garment colour of a region.

    Args:
        lab: ``(N, 3)`` Lab pixels of the region (foreground only, ideally).
        min_pixels: fewer pixels than this give ``(None, 0.0)``: too little to say.

    Returns:
        ``(name, share)``: the winning name and the share of pixels that voted for it.
    """
    lab = lab.reshape(-1, 3)
    if lab.shape[0] < min_pixels:
        return None, 0.0
    shares = vote(classify_pixels(lab), len(COLORS))
    best = int(np.argmax(shares))
    return COLORS[best], float(shares[best])


def name_hair(lab: np.ndarray, min_pixels: int = 8) -> tuple[str | None, float]:
    """Hair colour of ``(N, 3)`` Lab pixels (``HAIR_RGB`` names) and the winner's share."""
    lab = lab.reshape(-1, 3)
    if lab.shape[0] < min_pixels:
        return None, 0.0
    labels = np.argmin(squared_distances(lab, HAIR_LAB, 0.7), axis=1)
    gray_idx = HAIR_NAMES.index("gray")
    achromatic = _achromatic(lab)
    labels = np.where(achromatic & (lab[:, 0] > 45), gray_idx, labels)
    labels = np.where(achromatic & (lab[:, 0] <= 45), HAIR_NAMES.index("black"), labels)
    shares = vote(labels, len(HAIR_NAMES))
    best = int(np.argmax(shares))
    return HAIR_NAMES[best], float(shares[best])


def name_skin(lab_median: np.ndarray) -> str:
    """Skin tone (``SKIN_RGB`` names) nearest to a ``(3,)`` Lab skin colour."""
    return SKIN_NAMES[int(np.argmin(((SKIN_LAB - lab_median[None, :]) ** 2).sum(axis=1)))]


def skin_like(lab: np.ndarray) -> np.ndarray:
    """Generic skin test on ``(N, 3)`` Lab: warm hue, moderate chroma -> ``(N,)`` bool."""
    hue = np.degrees(np.arctan2(lab[:, 2], lab[:, 1]))
    ratio = relative_chroma(lab)
    return (hue > SKIN_HUE[0]) & (hue < SKIN_HUE[1]) & (ratio > SKIN_RATIO[0]) & (
        ratio < SKIN_RATIO[1]) & (lab[:, 0] > 20)


#: Garment naming by hue angle, chroma and lightness (CIELAB), the way people name colours,
#: not by distance to a palette. Hue bins [deg], in order around the circle; a bin's colour
#: is split by lightness and chroma in :func:`_name_hue`.
GARMENT_NEUTRAL_CHROMA: Final[float] = 10.0  # below: black / gray / white by lightness
GARMENT_BLACK_L: Final[float] = 30.0
GARMENT_WHITE_L: Final[float] = 72.0
#: Blue hues darker than this are navy: dark indigo denim (L* 26-45 under daylight) is "blue".
GARMENT_NAVY_L: Final[float] = 25.0
#: Hue angle [deg] where yellow gives way to green: midway between the sRGB primaries' yellow
#: (102 deg) and green (136 deg) in CIELAB.
YELLOW_GREEN_HUE: Final[float] = 119.0


def classify_garment_pixels(lab: np.ndarray, dark_chroma: float = 0.0) -> np.ndarray:
    """Name every pixel a garment colour: ``(N, 3)`` Lab -> ``(N,)`` indices into ``COLORS``.

    Neutral pixels (chroma below ``GARMENT_NEUTRAL_CHROMA``, or below 12 % of ``L*`` for light
    pixels, whose chroma a slight cast inflates) are black / gray / white by lightness; with
    ``dark_chroma`` the chroma gate rises by that much per ``L*`` below ``GARMENT_NAVY_L``
    (a black garment's shadows keep a cast's tint at a hue that means nothing there). Others
    by hue: pink-red-orange-yellow-green-blue-purple around the circle, with lightness and
    chroma splitting red/pink, orange/brown/beige, yellow/beige and blue/navy. Yellow ends at
    ``YELLOW_GREEN_HUE``: a pale yellow or beige shirt under a slightly green light is not green.
    """
    lab = lab.reshape(-1, 3).astype(np.float32)
    light, a, b = lab[:, 0], lab[:, 1], lab[:, 2]
    chroma = np.hypot(a, b)
    hue = np.degrees(np.arctan2(b, a)) % 360.0
    index = {name: i for i, name in enumerate(COLORS)}
    out = np.full(lab.shape[0], index["gray"], dtype=np.int64)
    gate = GARMENT_NEUTRAL_CHROMA + dark_chroma * np.maximum(0.0, GARMENT_NAVY_L - light)
    neutral = (chroma < gate) | (chroma < 0.12 * light)
    out[neutral & (light < GARMENT_BLACK_L)] = index["black"]
    out[neutral & (light > GARMENT_WHITE_L)] = index["white"]
    chromatic = ~neutral
    dark = light < GARMENT_NAVY_L
    rules = [
        # (hue from, hue to, name, extra condition)
        ((hue >= 335) | (hue < 20)) & (light >= 55), "pink",
        ((hue >= 335) | (hue < 20)) & (light < 55), "red",
        (hue >= 20) & (hue < 45) & (chroma >= 35), "red",
        (hue >= 20) & (hue < 75) & (chroma < 35) & (light < 60), "brown",
        (hue >= 20) & (hue < 75) & (chroma < 35) & (light >= 60), "beige",
        (hue >= 45) & (hue < 75) & (chroma >= 35) & (light >= 45), "orange",
        (hue >= 45) & (hue < 75) & (chroma >= 35) & (light < 45), "brown",
        (hue >= 75) & (hue < YELLOW_GREEN_HUE) & (chroma >= 40), "yellow",
        (hue >= 75) & (hue < YELLOW_GREEN_HUE) & (chroma < 40) & (light >= 55), "beige",
        (hue >= 75) & (hue < YELLOW_GREEN_HUE) & (chroma < 40) & (light < 55), "brown",
        (hue >= YELLOW_GREEN_HUE) & (hue < 200), "green",
        (hue >= 200) & (hue < 305) & ~dark, "blue",
        (hue >= 200) & (hue < 305) & dark, "navy",
        (hue >= 305) & (hue < 335) & (light >= 60), "pink",
        (hue >= 305) & (hue < 335) & (light < 60), "purple",
    ]
    for condition, name in zip(rules[::2], rules[1::2], strict=True):
        out[chromatic & condition] = index[name]
    return out


def name_garment(lab: np.ndarray, min_pixels: int = 12, dark_chroma: float = 0.0
                 ) -> tuple[str | None, float]:
    """The colour of a garment's ``(N, 3)`` Lab pixels and the share that voted for it.

    The lit 70 % of the pixels vote (folds and the shaded side are darker than the fabric). The
    share is the winner's alone: a navy-blue or gray-white split is a guess between two names,
    and its low share keeps it from being stated (near colours once added half their votes,
    which made such guesses look sure: issue 12). ``dark_chroma``: see
    :func:`classify_garment_pixels`.
    """
    lab = lab.reshape(-1, 3)
    if lab.shape[0] < min_pixels:
        return None, 0.0
    lit = lit_share(lab, 0.7)
    shares = vote(classify_garment_pixels(lit, dark_chroma), len(COLORS))
    best = int(np.argmax(shares))
    return COLORS[best], float(shares[best])


def lit_share(lab: np.ndarray, keep: float) -> np.ndarray:
    """The brightest ``keep`` share of ``(N, 3)`` Lab pixels (all of them when fewer than 8)."""
    if lab.shape[0] < 8:
        return lab
    threshold = np.quantile(lab[:, 0], 1.0 - keep)
    return lab[lab[:, 0] >= threshold]


def striped_rows(lab: np.ndarray, mask: np.ndarray, min_amplitude: float = 9.0,
                 min_rows: int = 10) -> bool | None:
    """Periodic lightness down a garment: at least 4 alternations of a large swing.

    Args:
        lab: ``(H, W, 3)`` Lab image; mask: ``(H, W)`` the garment's pixels.

    Returns:
        True (striped), False (plain), or None when the garment spans fewer than ``min_rows``.
    """
    counts = mask.sum(axis=1)
    rows = counts >= 3
    if int(rows.sum()) < min_rows:
        return None
    profile = (lab[:, :, 0] * mask).sum(axis=1)[rows] / counts[rows]
    detrended = profile - np.convolve(profile, np.ones(7) / 7, mode="same")
    core = detrended[3:-3]
    if core.size < 4 or np.ptp(core) < min_amplitude:
        return False
    signs = np.sign(core[np.abs(core) > min_amplitude / 4])
    return int(np.count_nonzero(np.diff(signs))) >= 4
