"""The built-in describer: a person crop -> attributes from colours and body regions, no weights.

The crop is resized to a fixed height, so every step costs the same whatever the box size.
Body regions come from standing-person proportions of the box (head ~13 % of the height, torso
to ~50 %, legs to ~92 %, shoes below). A foreground estimate removes pixels that look like the
background at the crop's left and right borders in the same row (a detector box has a margin of
floor and wall on both sides); where that would remove most of a region (a tight box: the borders
are the person's arms) the region is used whole. Skin is the face colour when a face is visible
(front views), else a generic warm-hue test; exposed skin on the forearms means short sleeves,
on the shins shorts or a skirt. Everything unknown stays ``None``.

Presentation comes only from weak cues (long hair, skirt, dress -> woman; short hair with
trousers -> man), so it lowers the confidence instead of pretending to know.

Adapter module: cv2 for resizing and colour conversion.
"""

from __future__ import annotations

import hashlib
import logging
from dataclasses import dataclass
from typing import Final

import cv2
import numpy as np

from robot_runtime.attributes import PersonAttributes
from robot_runtime.errors import InputError
from robot_runtime.perception import colors
from robot_runtime.perception.describers.phrasing import Phraser
from robot_runtime.types import Description

logger = logging.getLogger(__name__)

WORK_HEIGHT: Final[int] = 128  # crops are resized to this height [px]
MIN_CROP_HEIGHT: Final[int] = 24  # below this nothing is said [px]
BACKGROUND_DELTA_E: Final[float] = 14.0  # farther from both border colours = foreground
#: Regions as (y0, y1, x0, x1) fractions of the box.
HEAD: Final = (0.0, 0.12, 0.3, 0.7)
FACE: Final = (0.05, 0.12, 0.38, 0.62)
NECK_BAND: Final = (0.13, 0.24, 0.22, 0.78)
TORSO: Final = (0.2, 0.46, 0.3, 0.7)
ARMS: Final = ((0.3, 0.5, 0.0, 0.3), (0.3, 0.5, 0.7, 1.0))
THIGHS: Final = (0.54, 0.7, 0.3, 0.7)
SHINS: Final = (0.76, 0.9, 0.25, 0.75)
FEET: Final = (0.93, 1.0, 0.2, 0.8)
FLAT_L_STD: Final[float] = 3.0  # a crop with less L* spread than this shows nothing
STRIPE_MIN_AMPLITUDE: Final[float] = 9.0  # L* peak-to-peak of a striped torso profile


@dataclass(frozen=True, slots=True)
class _Crop:
    """The working crop: Lab pixels, a foreground mask and a skin mask, all ``(H, W)``."""

    lab: np.ndarray  # (H, W, 3) float32
    foreground: np.ndarray  # (H, W) bool
    skin: np.ndarray  # (H, W) bool
    face_visible: bool

    def region(self, box: tuple[float, float, float, float], *, garment: bool = True) -> np.ndarray:
        """Lab pixels ``(N, 3)`` of a region: foreground, and for garments not skin."""
        h, w = self.foreground.shape
        y0, y1, x0, x1 = box
        rows = slice(int(y0 * h), max(int(y0 * h) + 1, int(round(y1 * h))))
        cols = slice(int(x0 * w), max(int(x0 * w) + 1, int(round(x1 * w))))
        lab = self.lab[rows, cols].reshape(-1, 3)
        keep = self.foreground[rows, cols].reshape(-1)
        if keep.mean() < 0.3:  # tight box: the borders are the person
            keep = np.ones_like(keep)
        if garment:
            not_skin = keep & ~self.skin[rows, cols].reshape(-1)
            if not_skin.sum() >= 0.4 * keep.sum():
                keep = not_skin
        return lab[keep]

    def skin_share(self, box: tuple[float, float, float, float]) -> float:
        h, w = self.foreground.shape
        y0, y1, x0, x1 = box
        rows = slice(int(y0 * h), int(round(y1 * h)))
        cols = slice(int(x0 * w), int(round(x1 * w)))
        skin = self.skin[rows, cols]
        return float(skin.mean()) if skin.size else 0.0


def _prepare(crop: np.ndarray) -> _Crop:
    h, w = crop.shape[:2]
    width = int(np.clip(round(w * WORK_HEIGHT / h), 8, 2 * WORK_HEIGHT))
    small = cv2.resize(crop, (width, WORK_HEIGHT), interpolation=cv2.INTER_AREA)
    lab = colors.to_lab(small)
    edge = max(1, width // 16)
    left = lab[:, :edge].mean(axis=1, keepdims=True)
    right = lab[:, -edge:].mean(axis=1, keepdims=True)
    d_left = np.linalg.norm(lab - left, axis=2)
    d_right = np.linalg.norm(lab - right, axis=2)
    foreground = (d_left > BACKGROUND_DELTA_E) & (d_right > BACKGROUND_DELTA_E)
    flat = lab.reshape(-1, 3)
    generic = colors.skin_like(flat).reshape(WORK_HEIGHT, width)
    fy0, fy1 = int(FACE[0] * WORK_HEIGHT), int(FACE[1] * WORK_HEIGHT) + 1
    fx0, fx1 = int(FACE[2] * width), int(FACE[3] * width) + 1
    face = lab[fy0:fy1, fx0:fx1].reshape(-1, 3)
    face_skin = face[generic[fy0:fy1, fx0:fx1].reshape(-1)]
    face_visible = face_skin.shape[0] >= 0.35 * max(1, face.shape[0])
    if face_visible:
        reference = np.median(face_skin, axis=0)
        skin = (np.linalg.norm(lab - reference, axis=2) < 12.0) & generic
    else:
        skin = generic
    return _Crop(lab=lab, foreground=foreground | skin, skin=skin, face_visible=face_visible)


def _striped(crop: _Crop) -> bool:
    """Periodic luminance down the torso: several alternations of a large ``L*`` swing."""
    h, w = crop.foreground.shape
    rows = crop.lab[int(TORSO[0] * h) : int(TORSO[1] * h), int(0.38 * w) : int(0.62 * w), 0]
    if rows.shape[0] < 8:
        return False
    profile = np.median(rows, axis=1)
    profile = profile - np.convolve(profile, np.ones(9) / 9, mode="same")
    core = profile[4:-4]
    if core.size < 6 or np.ptp(core) < STRIPE_MIN_AMPLITUDE:
        return False
    signs = np.sign(core[np.abs(core) > STRIPE_MIN_AMPLITUDE / 4])
    return int(np.count_nonzero(np.diff(signs))) >= 4


def _upper_color(crop: _Crop, striped: bool) -> tuple[str | None, float]:
    pixels = crop.region(TORSO)
    name, share = colors.name_color(pixels)
    if not striped or name is None:
        return name, share
    shares = colors.vote(colors.classify_pixels(pixels), len(colors.COLORS))
    first, second = (colors.COLORS[i] for i in np.argsort(shares)[::-1][:2])
    pair = {first, second}
    # Stripes are white, or navy on a white/beige garment: the other colour is the garment's.
    if pair == {"white", "navy"}:
        base = first
    elif "white" in pair:
        base = (pair - {"white"}).pop()
    elif "navy" in pair and pair & {"beige"}:
        base = "beige"
    else:
        base = first
    return base, share


def _hair(crop: _Crop) -> tuple[str | None, str | None, float]:
    """``(colour, length, share)`` from the top of the head and the band below it."""
    h, w = crop.foreground.shape
    top = crop.region((0.0, 0.05, 0.35, 0.65), garment=True)
    color, share = colors.name_hair(top)
    if color is None:
        return None, None, 0.0
    reference = np.median(top, axis=0)
    y0, y1, x0, x1 = NECK_BAND
    band = crop.lab[int(y0 * h) : int(y1 * h), int(x0 * w) : int(x1 * w)]
    near = np.linalg.norm(band - reference, axis=2) < 12.0
    length = "long" if float(near.mean()) > 0.22 else "short"
    return color, length, share


def _lower_type(crop: _Crop, lower_color: str | None, shins_skin: float) -> str | None:
    if lower_color is None:
        return None
    if shins_skin > 0.2:
        h, w = crop.foreground.shape
        gap = crop.lab[int(0.6 * h) : int(0.7 * h), int(0.46 * w) : int(0.54 * w)]
        garment = colors.COLOR_LAB[colors.COLORS.index(lower_color)]
        filled = float((np.linalg.norm(gap - garment, axis=2) < 25.0).mean())
        return "skirt" if filled > 0.6 else "shorts"
    return "jeans" if lower_color in ("blue", "navy") else "trousers"


class AttributeDescriber:
    """Describer port implementation: colours and body regions, no model weights.

    Args:
        phrasing: ``"canonical"`` or ``"varied"`` (see :mod:`.phrasing`).
        seed: seed of the varied phrasing.
    """

    name = "attributes"

    def __init__(self, phrasing: str = "canonical", seed: int = 0) -> None:
        self.phraser = Phraser(phrasing, seed)

    def describe(self, crop: np.ndarray) -> Description:
        """One sentence, attributes and a confidence in [0, 1] for a BGR person crop."""
        attributes, confidence = self.analyse(crop)
        view_key = hashlib.blake2b(np.ascontiguousarray(crop).data, digest_size=8).digest()
        text = self.phraser.phrase(attributes, view_key)
        return Description(text=text, attributes=attributes, confidence=confidence,
                           source=self.name)

    def analyse(self, crop: np.ndarray) -> tuple[PersonAttributes, float]:
        """Attributes of a crop and their confidence, without a sentence.

        Raises:
            InputError: ``crop`` is not an ``(H, W, 3)`` uint8 image with ``H, W >= 1``.
        """
        check_crop(crop)
        if crop.shape[0] < MIN_CROP_HEIGHT or crop.shape[1] < 4:
            return PersonAttributes(), 0.0
        prepared = _prepare(crop)
        if float(prepared.lab[..., 0].std()) < FLAT_L_STD:
            return PersonAttributes(), 0.0  # a flat patch: no person to describe
        striped = _striped(prepared)
        upper_color, upper_share = _upper_color(prepared, striped)
        lower_color, lower_share = colors.name_color(prepared.region(THIGHS))
        shoes_color, _ = colors.name_color(prepared.region(FEET), min_pixels=6)
        hair_color, hair_length, hair_share = _hair(prepared)
        arms = max(prepared.skin_share(box) for box in ARMS)
        sleeves = "short" if arms > 0.12 else "long"
        lower_type = _lower_type(prepared, lower_color, prepared.skin_share(SHINS))
        upper_type = _upper_type(sleeves, upper_color, lower_color, lower_type)
        if upper_type == "dress":
            lower_type = "skirt"
        presentation = _presentation(hair_length, lower_type, upper_type)
        skin_tone = None
        if prepared.face_visible:
            skin_tone = colors.name_skin(np.median(prepared.region(FACE, garment=False), axis=0))
        attributes = PersonAttributes(
            presentation=presentation, skin_tone=skin_tone, hair_color=hair_color,
            hair_length=hair_length, upper_type=upper_type, upper_color=upper_color,
            upper_pattern="striped" if striped else "plain", sleeves=sleeves,
            lower_type=lower_type, lower_color=lower_color, shoes_color=shoes_color,
        )
        size = min(1.0, crop.shape[0] / 160.0)
        confidence = size * float(np.mean([upper_share, lower_share, max(hair_share, 0.3)]))
        if presentation is not None:
            confidence *= 0.9  # presentation is a weak cue
        return attributes, round(confidence, 3)


def _upper_type(sleeves: str, upper: str | None, lower: str | None, lower_type: str | None) -> str:
    if lower_type == "skirt" and upper is not None and upper == lower:
        return "dress"
    return "t-shirt" if sleeves == "short" else "sweater"


def _presentation(hair_length: str | None, lower_type: str | None, upper_type: str) -> str | None:
    if hair_length == "long" or lower_type == "skirt" or upper_type == "dress":
        return "woman"
    if hair_length == "short" and lower_type in ("trousers", "jeans", "shorts"):
        return "man"
    return None


def check_crop(crop: object) -> None:
    """Raise :class:`InputError` unless ``crop`` is an ``(H, W, 3)`` uint8 image."""
    if not isinstance(crop, np.ndarray):
        raise InputError(f"crop: expected a numpy image, got {type(crop).__name__}")
    if crop.ndim != 3 or crop.shape[2] != 3 or crop.dtype != np.uint8:
        raise InputError(f"crop: expected (H, W, 3) uint8 BGR, got {crop.shape} {crop.dtype}")
    if crop.shape[0] < 1 or crop.shape[1] < 1:
        raise InputError(f"crop: empty image {crop.shape}")

