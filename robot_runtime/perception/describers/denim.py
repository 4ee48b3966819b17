"""Jeans or trousers: the cues real denim shows on covered legs.

- **Colour**: indigo denim is a dull, grayish blue: CIELAB hue about 255-300 deg and a chroma
  under about its lightness (``C* / (L* + 10)``: 0.3-0.65 for the real set's blue jeans, up to
  ~1.15 for its darkest indigo), where dyed cotton or wool in blue or navy is more saturated
  for its lightness (1.4 and up: navy chinos are dark yet clearly blue). Beige, brown, green
  or red legs are almost never denim; black and gray ones may be, and their colour says
  nothing.
- **Wear**: indigo rubs off where the cloth bends and rubs, so worn denim is lighter over the
  thighs and knees than on the shins, broadly; smooth trousers are as light at the knees as on
  the shins (or darker: light from above reaches the shins about as well).

Fine texture (the twill) was measured too and left out: at the describer's working height
(128 px for the whole person) neither rendered nor real denim showed more grain than other
cloth (docs/results.md, issue 12).

Pure: numpy only. The evidence is a signed score, > 0 for jeans; its size gives the slot's
confidence (``EVIDENCE_CUT``, :func:`.seen.calibrated`).
"""

from __future__ import annotations

from typing import Final

import numpy as np

#: Hue window [deg] of blue and navy fabric in CIELAB.
BLUE_HUE: Final[tuple[float, float]] = (240.0, 310.0)
#: Relative chroma ``C* / (L* + 10)`` of the median leg colour: at most the first it counts
#: fully as denim, from the second on fully against it (saturated dyed cloth); below
#: ``NEUTRAL_CHROMA`` the colour is neutral.
DENIM_RATIO: Final[tuple[float, float]] = (0.95, 1.3)
NEUTRAL_CHROMA: Final[float] = 7.0
#: L* the knees are lighter than the shins by at which wear says nothing (``FADE_CUT[0]``) and
#: counts fully for denim (``FADE_CUT[1]``); as far below the first, fully against it.
FADE_CUT: Final[tuple[float, float]] = (1.2, 3.0)
COLOUR_WEIGHT: Final[float] = 1.0
#: Weight of wear for jeans, and of its absence against them: unworn jeans are common, and in
#: real photographs the knees are often in a coat's or the other leg's shadow (the real set's
#: blue jeans: knees 20 L* darker to 32 lighter than the shins), so no fade is weak evidence.
FADE_FOR: Final[float] = 0.7
FADE_AGAINST: Final[float] = 0.35
#: |evidence| at which the decision's confidence is 0.5 and 1.0.
EVIDENCE_CUT: Final[tuple[float, float]] = (0.15, 0.8)


def colour_evidence(lab: np.ndarray) -> float:
    """+1 for a denim-blue ``(3,)`` Lab leg colour, -1 for a saturated blue or a colour jeans
    rarely come in, 0 for black and gray (and in between: linear in the chroma)."""
    chroma = float(np.hypot(lab[1], lab[2]))
    if chroma < NEUTRAL_CHROMA:
        return 0.0
    hue = float(np.degrees(np.arctan2(lab[2], lab[1])) % 360.0)
    if not BLUE_HUE[0] <= hue <= BLUE_HUE[1]:
        return -1.0
    low, high = DENIM_RATIO
    ratio = chroma / (float(lab[0]) + 10.0)
    return float(np.clip(1.0 - 2.0 * (ratio - low) / (high - low), -1.0, 1.0))


def fade_evidence(fade: float) -> float:
    """+1 when the knees are clearly lighter than the shins (worn denim), -1 when they are not
    lighter at all, linear in between."""
    low, high = FADE_CUT
    return float(np.clip((fade - low) / (high - low), -1.0, 1.0))


def evidence(leg_lab: np.ndarray, fade: float | None) -> float:
    """Signed denim evidence from the legs' median ``(3,)`` Lab colour and the knees' lightness
    above the shins' [L*] (None when not measured)."""
    score = COLOUR_WEIGHT * colour_evidence(leg_lab)
    if fade is not None:
        wear = fade_evidence(fade)
        score += (FADE_FOR if wear > 0 else FADE_AGAINST) * wear
    return score


def leg_evidence(knees: np.ndarray, shins: np.ndarray, min_pixels: int) -> float | None:
    """:func:`evidence` of covered legs from their cloth's ``(N, 3)`` Lab pixels: the shins'
    median colour, and the knees' median lightness above it (when the knees show at least
    ``min_pixels``); None when the shins show fewer."""
    if shins.shape[0] < min_pixels:
        return None
    shin_lab = np.median(shins, axis=0)
    fade = (float(np.median(knees[:, 0]) - shin_lab[0]) if knees.shape[0] >= min_pixels
            else None)
    return evidence(shin_lab, fade)
