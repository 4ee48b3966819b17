"""Jeans painted as real denim looks, not with a marker.

What tells jeans from trousers on a real person, and what is painted here on each jeans leg
(trousers stay smooth, even cloth):

- the wash: indigo blue from dark rinse to light stone wash, some black and gray denim
  (:data:`hil.world.appearance.DENIM_WASHES`, the colour of the whole garment);
- wear: indigo rubs off where the cloth bends and rubs, so the front of the thighs and the knees
  are lighter and greyer than the seat and the hems, in a broad patch that fades out towards the
  leg's edges (the back of the legs wears less);
- the twill: a fine diagonal weave of indigo warp over white weft, a mottled grain at the
  pixel scale of a camera a few metres away;
- the seams down the legs' sides, sewn in a contrasting ochre thread, seen only close up.

Adapter module: numpy and cv2 only; the figure brush (:mod:`hil.render.figure`) calls
:func:`paint_denim_leg` after painting the leg's shape.
"""

from __future__ import annotations

import math
from typing import Final

import numpy as np

#: Wear: strongest fading (share of the faded colour) on the front / back of the legs, where
#: along the leg it is strongest (0 hip, 1 ankle; the knee is at ~0.5) and how far it reaches.
FADE_FRONT, FADE_BACK = 0.45, 0.25
FADE_CENTRE, FADE_SPREAD = 0.42, 0.22
#: What faded indigo turns to: the yarn's white core (BGR, before the light).
FADED_CORE: Final[tuple[float, float, float]] = (215.0, 208.0, 200.0)
FADED_KEEP = 0.45  # share of the wash kept in fully faded cloth
TWILL_AMPLITUDE = 0.07  # relative brightness swing of the weave's grain
OCHRE: Final[tuple[float, float, float]] = (55.0, 135.0, 190.0)  # seam thread (BGR)
SEAM_AT, SEAM_BLEND, SEAM_MIN_RADIUS_PX = 0.82, 0.35, 7.0


def _twill_tile(size: int = 64) -> np.ndarray:
    """``(size, size)`` float32 grain in [-1, 1]: noise smeared along the 45 deg diagonal
    (a twill's wales) over a faint diagonal rib 3 px apart."""
    rng = np.random.default_rng(20260101)
    noise = rng.standard_normal((size, size)).astype(np.float32)
    grain = (noise + np.roll(noise, (1, 1), (0, 1)) + np.roll(noise, (-1, -1), (0, 1))) / 3
    ys, xs = np.mgrid[0:size, 0:size]
    rib = np.sin(2 * math.pi * (xs + ys) / 3.0).astype(np.float32)
    tile = 0.7 * grain / max(float(np.abs(grain).max()), 1e-6) + 0.3 * rib
    return np.clip(tile, -1.0, 1.0)


TWILL: Final[np.ndarray] = _twill_tile()


def _leg_coordinates(xs: np.ndarray, ys: np.ndarray, points: list[tuple[float, float]],
                     radii: list[float]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For pixel centres ``xs, ys`` (flat arrays): position along the leg ``t`` (0 hip, 1
    ankle), signed distance across it ``u`` (-1..1 at its edges) and the local radius [px]."""
    lengths = [math.dist(points[k], points[k + 1]) for k in range(len(points) - 1)]
    total = max(sum(lengths), 1e-6)
    best_u = np.full(xs.shape, np.inf, np.float32)
    t = np.zeros(xs.shape, np.float32)
    u = np.zeros(xs.shape, np.float32)
    radius = np.ones(xs.shape, np.float32)
    start = 0.0
    for k, length in enumerate(lengths):
        (ax, ay), (bx, by) = points[k], points[k + 1]
        dx, dy = bx - ax, by - ay
        along = np.clip(((xs - ax) * dx + (ys - ay) * dy) / max(length * length, 1e-6), 0, 1)
        across = ((xs - ax) * -dy + (ys - ay) * dx) / max(length, 1e-6)
        local = radii[k] + along * (radii[k + 1] - radii[k])
        distance = np.hypot(xs - (ax + along * dx), ys - (ay + along * dy)) / local
        nearer = distance < best_u
        best_u[nearer] = distance[nearer]
        t[nearer] = (start + along[nearer] * length) / total
        u[nearer] = np.sign(across[nearer]) * distance[nearer]
        radius[nearer] = local[nearer]
        start += length
    return t, u, radius


def paint_denim_leg(canvas: np.ndarray, points: list[tuple[float, float]], radii: list[float],
                    light: float, facing: float) -> None:
    """Wear, twill grain and seams on one jeans leg already painted on ``canvas``.

    Args:
        canvas: ``(H, W, 4)`` uint8 BGRA, changed in place under the leg's outline only.
        points: the leg's joints hip, knee, calf, ankle on the canvas [px].
        radii: the leg's half-widths at those joints [px].
        light: the person's illuminance (~0.6-1.3), for the faded colour.
        facing: how much the leg's front faces the camera (1 front view, -1 back view).
    """
    reach = max(radii) + 1.0
    x0 = max(0, int(min(p[0] for p in points) - reach))
    x1 = min(canvas.shape[1], int(math.ceil(max(p[0] for p in points) + reach)))
    y0 = max(0, int(min(p[1] for p in points) - reach))
    y1 = min(canvas.shape[0], int(math.ceil(max(p[1] for p in points) + reach)))
    if x1 <= x0 or y1 <= y0:
        return
    ys, xs = np.mgrid[y0:y1, x0:x1]
    t, u, radius = _leg_coordinates(xs.ravel() + 0.5, ys.ravel() + 0.5, points, radii)
    inside = (np.abs(u) <= 1.0) & (canvas[y0:y1, x0:x1, 3].ravel() > 0)
    if not inside.any():
        return
    region = canvas[y0:y1, x0:x1, :3].reshape(-1, 3)
    colour = region[inside].astype(np.float32)
    t, u, radius = t[inside], u[inside], radius[inside]
    strength = FADE_BACK + (FADE_FRONT - FADE_BACK) * (0.5 + 0.5 * facing)
    fade = strength * np.exp(-(((t - FADE_CENTRE) / FADE_SPREAD) ** 2)) * (1.0 - u * u)
    faded = FADED_KEEP * colour + (1 - FADED_KEEP) * np.array(FADED_CORE, np.float32) * light
    colour += fade[:, None] * (faded - colour)
    grain = TWILL[(ys.ravel()[inside]) % TWILL.shape[0], (xs.ravel()[inside]) % TWILL.shape[1]]
    colour *= (1.0 + TWILL_AMPLITUDE * grain)[:, None]
    seam = np.clip(1.0 - np.abs(np.abs(u) - SEAM_AT) * radius / 0.6, 0.0, 1.0) * SEAM_BLEND
    seam[radius < SEAM_MIN_RADIUS_PX] = 0.0
    colour += seam[:, None] * (np.array(OCHRE, np.float32) * light - colour)
    region[inside] = np.clip(colour, 0, 255).astype(np.uint8)
    canvas[y0:y1, x0:x1, :3] = region.reshape(y1 - y0, x1 - x0, 3)
