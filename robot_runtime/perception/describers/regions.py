"""Body regions of a person crop and the measurements the attribute describer decides on.

The crop is resized to ``WORK_HEIGHT`` rows so every measurement costs the same whatever the box
size. A foreground mask keeps pixels unlike the background at the crop's left and right borders in
the same row (a detector box has a margin of floor and wall on both sides); the person's vertical
extent is then found from that mask, so box margins do not shift the regions. Regions are bands
of standing-person proportions of that extent, measured from the top of the head:

======  ===========  =================================================
rows    region       used for
======  ===========  =================================================
0-4 %   crown        hair colour (front views show only a cap of hair)
0-14 %  head         face visible? (skin share), skin tone
10-17 % beside head  a hood (the top's colour beside the neck and the head)
13-17 % beside neck  long hair (front), 18-26 % centre: long hair (back)
19-47 % torso, arms  upper colour, stripes
22-40 % centre       an open front (a jacket over a contrasting layer)
36-62 % centre       a belt (unlike both garments): a tucked-in shirt
36-50 % forearms     exposed skin = short sleeves
52-62 % pelvis       lower colour
62-69 % thighs       skirt hem (garment) vs shorts (skin)
63-76 % knees        denim wear (knees lighter than the shins): jeans
75-90 % shins        exposed skin = shorts or skirt
95-100% feet         shoes colour
======  ===========  =================================================

Adapter module: cv2 for resizing and colour conversion.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final

import cv2
import numpy as np

from robot_runtime.perception import colors

WORK_HEIGHT: Final[int] = 128  # crops are resized to this height [px]
BACKGROUND_DELTA_E: Final[float] = 12.0  # farther from both border colours = foreground
SKIN_DELTA_E: Final[float] = 5.0  # skin-coloured pixels this far from the border are foreground
MAX_MARGIN: Final[float] = 0.08  # largest box margin above the head / below the feet [share]
MIN_FOREGROUND: Final[float] = 0.12  # below this share the border model failed: use all pixels
SAME_DELTA_E: Final[float] = 16.0  # two colours this close are "the same garment"
LOWER_ROW_SHARE: Final[float] = 0.75  # a row this much like the lower garment is below the top
FACE_DELTA_E: Final[float] = 18.0  # skin = within this of the face colour, when a face is seen
SAME_FACE: Final[float] = 12.0  # face band this close to the crown colour: the back of the head


@dataclass(frozen=True, slots=True)
class Band:
    """Rows ``y0..y1`` (fractions of the person's height) and columns ``x0..x1`` (of the crop)."""

    y0: float
    y1: float
    x0: float = 0.0
    x1: float = 1.0


CROWN = Band(0.0, 0.045, 0.2, 0.8)
HEAD = Band(0.0, 0.14, 0.15, 0.85)
FACE = Band(0.05, 0.13, 0.35, 0.65)
BESIDE_NECK = Band(0.135, 0.175)
BACK_HAIR = Band(0.19, 0.26, 0.35, 0.65)
TORSO = Band(0.19, 0.47)
TORSO_CORE = Band(0.22, 0.45, 0.38, 0.62)
UPPER_ARMS = Band(0.2, 0.3)
FOREARMS = Band(0.36, 0.5)
WAIST = Band(0.4, 0.64, 0.3, 0.7)
UPPER_ARMS_ROWS = Band(0.24, 0.3)
FOREARMS_ROWS = Band(0.36, 0.44)
PELVIS = Band(0.52, 0.62, 0.25, 0.75)
NECK_SIDES = (Band(0.1, 0.17, 0.18, 0.38), Band(0.1, 0.17, 0.62, 0.82))
BELT = Band(0.36, 0.62, 0.35, 0.65)
#: The waist in three column groups: a hand or forearm often hides one part of a belt.
BELT_PARTS = (Band(0.36, 0.62, 0.18, 0.42), BELT, Band(0.36, 0.62, 0.58, 0.82))
FRONT_OPENING = Band(0.22, 0.4, 0.44, 0.56)
KNEES = Band(0.63, 0.76, 0.15, 0.85)
THIGHS = Band(0.63, 0.69)
SHINS = Band(0.75, 0.9)
FEET = Band(0.92, 0.97)


@dataclass(frozen=True, slots=True)
class BodyCrop:
    """A prepared crop: ``lab`` ``(H, W, 3)`` float32, boolean ``(H, W)`` masks, person rows."""

    lab: np.ndarray
    foreground: np.ndarray
    skin: np.ndarray
    top: int  # first row of the person
    bottom: int  # one past the last row
    face: np.ndarray | None = None  # (3,) Lab skin colour of a visible face
    #: ``(H, W, 3)`` Lab of the crop white-balanced on its background
    #: (:func:`~robot_runtime.perception.colors.white_balance`); None: as ``lab``.
    balanced: np.ndarray | None = None

    def garment(self, band: Band, *, balanced: bool = False) -> np.ndarray:
        """Foreground non-skin Lab pixels of a band, or all of its foreground when skin-coloured
        pixels dominate (a beige or brown garment the skin test also accepts); ``balanced``:
        from the white-balanced crop."""
        clothed = self.pixels(band, skin=False, balanced=balanced)
        everything = self.pixels(band, skin=None, balanced=balanced)
        return clothed if clothed.shape[0] >= 0.3 * everything.shape[0] else everything

    def _slices(self, band: Band) -> tuple[slice, slice]:
        h = self.bottom - self.top
        w = self.lab.shape[1]
        y0 = self.top + int(band.y0 * h)
        y1 = max(y0 + 1, self.top + int(round(band.y1 * h)))
        x0 = int(band.x0 * w)
        x1 = max(x0 + 1, int(round(band.x1 * w)))
        return slice(y0, min(y1, self.bottom)), slice(x0, x1)

    def pixels(self, band: Band, *, skin: bool | None = False, balanced: bool = False
               ) -> np.ndarray:
        """Foreground Lab pixels ``(N, 3)`` of a band; ``skin`` False: not skin, True: only skin,
        None: both; ``balanced``: from the white-balanced crop."""
        rows, cols = self._slices(band)
        keep = self.foreground[rows, cols]
        if skin is not None:
            keep = keep & (self.skin[rows, cols] if skin else ~self.skin[rows, cols])
        lab = self.balanced if balanced and self.balanced is not None else self.lab
        return lab[rows, cols][keep]

    def skin_share(self, band: Band) -> float:
        """Share of the band's foreground pixels that are skin."""
        rows, cols = self._slices(band)
        foreground = self.foreground[rows, cols]
        total = int(foreground.sum())
        return float((self.skin[rows, cols] & foreground).sum() / total) if total else 0.0

    def share_near(self, band: Band, reference: np.ndarray, delta_e: float = SAME_DELTA_E) -> float:
        """Share of the band's foreground pixels within ``delta_e`` of a ``(3,)`` Lab colour."""
        lab = self.pixels(band, skin=None)
        if lab.shape[0] == 0:
            return 0.0
        return float((colors.lab_distance(lab, reference) < delta_e).mean())

    def row_lightness(self, band: Band) -> np.ndarray:
        """Mean ``L*`` of each row of a band's clothed foreground: ``(rows,)`` (NaN if empty)."""
        rows, cols = self._slices(band)
        keep = self.foreground[rows, cols] & ~self.skin[rows, cols]
        counts = keep.sum(axis=1)
        sums = (self.lab[rows, cols, 0] * keep).sum(axis=1)
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(counts > 0, sums / np.maximum(counts, 1), np.nan)


def prepare(crop: np.ndarray) -> BodyCrop:
    """Resize, convert to Lab, estimate foreground, skin and the person's vertical extent, and
    white-balance a copy on the background (``BodyCrop.balanced``).

    The masks and most measurements use the crop as it is; the lower garment's colour is named
    on the balanced copy, by hue as the pose path does. Balancing everything cost the upper
    colour, still named by its nearest palette colour, 6 points on HIL tuning seed 1001
    (docs/results.md, issue 12).

    Args:
        crop: ``(H, W, 3)`` uint8 BGR person crop.
    """
    h, w = crop.shape[:2]
    width = int(np.clip(round(w * WORK_HEIGHT / h), 8, 2 * WORK_HEIGHT))
    small = cv2.resize(crop, (width, WORK_HEIGHT), interpolation=cv2.INTER_AREA)
    lab = colors.to_lab(small)
    edge = max(1, width // 20)
    left = np.median(lab[:, :edge], axis=1, keepdims=True)
    right = np.median(lab[:, -edge:], axis=1, keepdims=True)
    distance = np.minimum(colors.lab_distance(lab, left), colors.lab_distance(lab, right))
    generic_skin = colors.skin_like(lab.reshape(-1, 3)).reshape(lab.shape[:2])
    foreground = (distance > BACKGROUND_DELTA_E) | (generic_skin & (distance > SKIN_DELTA_E))
    foreground[:, :edge] = False
    foreground[:, -edge:] = False
    if foreground.mean() < MIN_FOREGROUND:  # no usable border model (tight box, flat scene)
        foreground = np.ones_like(foreground)
    rows = np.flatnonzero(foreground[:, width // 4 : width - width // 4].mean(axis=1) > 0.08)
    top, bottom = (int(rows[0]), int(rows[-1]) + 1) if rows.size >= 8 else (0, WORK_HEIGHT)
    top = min(top, int(MAX_MARGIN * WORK_HEIGHT))  # a missed head must not shift every band
    bottom = max(bottom, WORK_HEIGHT - int(MAX_MARGIN * WORK_HEIGHT))
    skin = generic_skin & foreground
    balanced = colors.white_balance(small, ~foreground)
    balanced_lab = lab if balanced is small else colors.to_lab(balanced)
    body = BodyCrop(lab=lab, foreground=foreground, skin=skin, top=top, bottom=bottom,
                    balanced=balanced_lab)
    reference = _face_colour(body)
    if reference is None:
        return body
    # A visible face gives this person's skin under this camera's colour cast: it replaces the
    # generic test, which misses pale skin under a cool or green cast.
    skin = foreground & (colors.lab_distance(lab, reference) < FACE_DELTA_E)
    return BodyCrop(lab=lab, foreground=foreground, skin=skin, top=top, bottom=bottom,
                    face=reference, balanced=balanced_lab)


def _face_colour(body: BodyCrop) -> np.ndarray | None:
    """Median Lab of the face band when it shows a face, not the back of the head.

    A back view shows hair in the face band: the same colour as the crown. A face differs from
    the crown and is warm-ish (a relaxed skin test: any hue from red to yellow-green).
    """
    face = body.pixels(FACE, skin=None)
    crown = body.pixels(CROWN, skin=None)
    if face.shape[0] < 8:
        return None
    reference = np.median(face, axis=0)
    if crown.shape[0] >= 4 and np.linalg.norm(reference - np.median(crown, axis=0)) < SAME_FACE:
        return None
    hue = float(np.degrees(np.arctan2(reference[2], reference[1])))
    ratio = float(np.hypot(reference[1], reference[2]) / (reference[0] + 10.0))
    if not (0.0 < hue < 115.0 and 0.03 < ratio < 0.8 and reference[0] > 25.0):
        return None
    return reference


def colour_width(body: BodyCrop, band: Band, color_indices: tuple[int, ...]) -> float:
    """Mean number of pixels per row of a band named one of ``COLORS[color_indices]``.

    Naming (rather than a distance to one shade) keeps the shaded edges of a sleeve counted.
    """
    rows, cols = body._slices(band)
    lab = body.lab[rows, cols]
    if lab.size == 0:
        return 0.0
    names = colors.classify_pixels(lab.reshape(-1, 3)).reshape(lab.shape[:2])
    return float(np.isin(names, color_indices).sum(axis=1).mean())


def garment_bottom(body: BodyCrop, upper: np.ndarray, lower: np.ndarray) -> float | None:
    """Where the upper garment gives way to the lower one down the body centre [height share].

    ``None`` when the two garments are too alike to tell (``SAME_DELTA_E`` apart or closer).
    """
    if float(np.linalg.norm(upper - lower)) <= SAME_DELTA_E:
        return None
    rows, cols = body._slices(WAIST)
    lab = body.lab[rows, cols]
    to_lower = colors.lab_distance(lab, lower)
    # Lower-like rather than not upper-like: an open jacket's inner layer is neither.
    lower_like = (to_lower < colors.lab_distance(lab, upper)) & (to_lower < 2 * SAME_DELTA_E)
    below = np.flatnonzero(lower_like.mean(axis=1) >= LOWER_ROW_SHARE)
    if below.size == 0:
        return None
    return (rows.start + int(below[0]) - body.top) / max(1, body.bottom - body.top)


def lit_pixels(lab: np.ndarray, keep: float = 0.6) -> np.ndarray:
    """The brightest ``keep`` share of ``(N, 3)`` pixels: the lit side of a shaded garment."""
    if lab.shape[0] < 8 or keep >= 1.0:  # keep 1: every pixel is at or above the minimum
        return lab
    threshold = np.quantile(lab[:, 0], 1.0 - keep)
    return lab[lab[:, 0] >= threshold]


def striped(body: BodyCrop, min_amplitude: float = 9.0) -> bool:
    """Periodic luminance down the torso centre: at least 4 alternations of a large swing."""
    profile = body.row_lightness(TORSO_CORE)
    profile = profile[~np.isnan(profile)]
    if profile.size < 10:
        return False
    detrended = profile - np.convolve(profile, np.ones(7) / 7, mode="same")
    core = detrended[3:-3]
    if np.ptp(core) < min_amplitude:
        return False
    signs = np.sign(core[np.abs(core) > min_amplitude / 4])
    return int(np.count_nonzero(np.diff(signs))) >= 4


def unlike_share(body: BodyCrop, band: Band, references: list[np.ndarray],
                 delta_e: float = 20.0, by_row: bool = False) -> float:
    """Share of a band's non-skin foreground farther than ``delta_e`` from every reference.

    With ``by_row`` the largest share over any two adjacent rows (a thin horizontal band such
    as a belt), else the share over the whole band.
    """
    rows, cols = body._slices(band)
    keep = body.foreground[rows, cols] & ~body.skin[rows, cols]
    lab = body.lab[rows, cols]
    unlike = np.ones(keep.shape, dtype=bool)
    for reference in references:
        unlike &= colors.lab_distance(lab, reference) > delta_e
    unlike &= keep
    if not by_row:
        total = int(keep.sum())
        return float(unlike.sum() / total) if total else 0.0
    counts, hits = keep.sum(axis=1), unlike.sum(axis=1)
    if counts.size < 2:
        return 0.0
    pair_counts = counts[1:] + counts[:-1]
    pair_hits = hits[1:] + hits[:-1]
    shares = np.where(pair_counts > 0, pair_hits / np.maximum(pair_counts, 1), 0.0)
    return float(shares.max())


def lighter_share(body: BodyCrop, band: Band, reference: np.ndarray, delta_l: float = 10.0,
                  delta_e: float = 45.0) -> float:
    """Share of a band's non-skin foreground ``delta_l`` lighter than a ``(3,)`` Lab colour
    yet within ``delta_e`` of it: faded fabric of the same garment, not background or skin."""
    lab = body.pixels(band, skin=False)
    if lab.shape[0] == 0:
        return 0.0
    near = colors.lab_distance(lab, reference) < delta_e
    lighter = lab[:, 0] > reference[0] + delta_l
    return float((near & lighter).mean())


def thin_band(body: BodyCrop, band: Band, upper: np.ndarray, lower: np.ndarray,
              delta_e: float = 18.0, max_rows: int = 6) -> float:
    """Strength of a thin horizontal band (a belt) between the upper and the lower garment.

    Each row of the band is reduced to its median Lab colour (robust to arms and edges); a run of
    at most ``max_rows`` rows unlike both garments, with upper-garment rows above it and
    lower-garment rows below it, is a belt. Returns the run's smallest distance to the Lab
    segment between the garments [Delta E] (0 when there is no such run): where the garments
    meet, rows blur into mixtures of both, which lie near that segment.
    """
    rows, cols = body._slices(band)
    keep = body.foreground[rows, cols]  # skin too: a brown belt passes the skin test
    counts = keep.sum(axis=1)
    if (counts >= 3).sum() < 6:
        return 0.0
    medians = _row_medians(body.lab[rows, cols], keep, counts)
    medians[counts < 3] = np.nan
    to_upper = colors.lab_distance(medians, upper)
    to_lower = colors.lab_distance(medians, lower)
    # Rows where the two garments meet blur into a mix of both: measure from the segment.
    span = lower - upper
    along = np.clip((medians - upper) @ span / max(float(span @ span), 1e-6), 0.0, 1.0)
    unlike = colors.lab_distance(medians, upper + along[:, None] * span)
    n = unlike.shape[0]
    unlike = np.where(unlike >= delta_e, unlike, -np.inf)  # NaN and like rows end a run
    upper_rows = np.concatenate([[0], np.cumsum(to_upper < delta_e)])
    lower_rows = np.concatenate([[0], np.cumsum(to_lower < delta_e)])
    starts = np.arange(n)
    framed_above = upper_rows[starts] - upper_rows[np.maximum(0, starts - 4)] > 0
    framed_below = lower_rows[np.minimum(n, starts + 4)] - lower_rows[starts] > 0
    run_min = np.full(n, np.inf)
    best = 0.0
    for length in range(1, max_rows + 1):  # runs [start, start + length), start >= 1
        start = np.arange(1, n - length)
        if start.size == 0:
            break
        run_min[start] = np.minimum(run_min[start], unlike[start + length - 1])
        ok = (run_min[start] >= delta_e) & framed_above[start] & framed_below[start + length]
        if ok.any():
            best = max(best, float(run_min[start][ok].max()))
    return best


def _row_medians(lab: np.ndarray, keep: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """Median Lab of each row's kept pixels: ``(R, C, 3)``, ``(R, C)`` bool and its row sums
    ``(R,)`` -> ``(R, 3)`` (NaN for an empty row).

    The same numbers as ``np.nanmedian`` over the masked rows (the mean of the two middle values
    for an even count), by one sort: NaN sorts last, so each row's kept values come first.
    ``np.nanmedian`` takes a masked-array path per call, 7x slower on these small bands.
    """
    ordered = np.sort(np.where(keep[:, :, None], lab, np.nan), axis=1)
    low = np.take_along_axis(ordered, (np.maximum(counts - 1, 0) // 2)[:, None, None], axis=1)
    high = np.take_along_axis(ordered, (counts // 2)[:, None, None], axis=1)
    return (low[:, 0] + high[:, 0]) / 2


def hood_share(body: BodyCrop, top: np.ndarray, delta_e: float = SAME_DELTA_E) -> float:
    """Share of all pixels beside the lower head and the neck within ``delta_e`` of the top's
    ``(3,)`` Lab colour: a hood lying behind the neck sticks out on both sides of the head,
    where otherwise there is background (the head, with hair maybe as dark as the top, is
    left out)."""
    shares = []
    for band in NECK_SIDES:
        rows, cols = body._slices(band)
        near = colors.lab_distance(body.lab[rows, cols], top) < delta_e
        shares.append(float((near & body.foreground[rows, cols]).mean()) if near.size else 0.0)
    return max(shares)
