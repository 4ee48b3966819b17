"""What a person crop shows, measured on body parts found by a keypoint model and a person mask.

Every slot is decided from the pixels of the part that carries it, under the person mask, and
gets a confidence in [0, 1]; a slot whose part is outside the crop or occluded is not measured at
all. The cues are those of real garments:

- colours: the garment's own pixels (person mask, skin removed) after a partial white
  balance on the background around the person, named by hue, chroma and lightness
  (:func:`robot_runtime.perception.colors.name_garment`);
- sleeves: the share of skin between elbow and wrist;
- lower garment: skin on the shins (bare legs) and thighs; a skirt fills the gap between the
  thighs with fabric where shorts and trousers leave background; covered legs are jeans or
  trousers by denim's dull indigo colour and its wear, lighter at the knees than on the shins
  (:mod:`.denim`);
- a dress: a skirt in the top's colour (one garment over torso and hips);
- hair: non-skin pixels of the head disc; long when hair-coloured pixels fall beside the neck;
- presentation: only a skirt or a dress counts as strong evidence (long hair alone does not).

Numpy only, plus the colour naming of :mod:`robot_runtime.perception.colors` (its cv2 import
serves the Lab conversion, which the caller does: :mod:`.parts_crop`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Final

import numpy as np

from robot_runtime.perception import colors
from robot_runtime.perception.body_parts import LEFT_EYE, NOSE, RIGHT_EYE, Parts
from robot_runtime.perception.describers import denim
from tdsp_core.attributes import PersonAttributes

PERSON: Final[float] = 0.5  # mask probability above which a pixel is the person's
MIN_GARMENT_PIXELS: Final[int] = 20  # fewer garment pixels than this: colour not measured
MIN_PART_PIXELS: Final[int] = 8  # a part with fewer person pixels than this is not measured
SHORT_SLEEVE_SKIN: Final[float] = 0.35  # forearm skin share above which sleeves are short
SMALL_CROP_PX: Final[int] = 100  # smaller crops state bare skin only with a visible face
LONG_SLEEVE_SKIN: Final[float] = 0.12  # ... below which they are long
BARE_SKIN: Final[float] = 0.35  # shin or thigh skin share above which it is bare
COVERED_SKIN: Final[float] = 0.12  # ... below which it is covered
SKIRT_GAP: Final[float] = 0.7  # person share of the thigh gap above which: a skirt
SHORTS_GAP: Final[float] = 0.3  # ... below which: shorts
LONG_HAIR: Final[float] = 0.3  # hair share beside the neck above which hair is long
SHORT_HAIR: Final[float] = 0.1  # ... below which it is short
SLEEVE_DELTA_E: Final[float] = 20.0  # forearm pixels this close to the top's colour: its sleeve
#: Forearm share like the top above which short sleeves (skin) are doubtful: a sleeve is the
#: top's own fabric (tuned on HIL seeds 1001-1009, odd; the converse test on long sleeves
#: cost more right statements than wrong ones).
SLEEVE_LIKE_TOP: Final[float] = 0.5
SLEEVE_DOUBT: Final[float] = 0.6  # confidence factor when the fabric cue contradicts the skin
HAIR_DELTA_E: Final[float] = 15.0  # pixels this close to the hair colour are hair
#: Garment colour vote share at which its confidence is 0.5 and 1.0 (below 0.6 the crop's
#: pixels name two colours about as often: HIL tuning seeds 1001-1009, odd, and the real set).
COLOUR_SHARE_CUT: Final[tuple[float, float]] = (0.6, 1.0)


@dataclass
class Seen:
    """Attributes and a confidence per stated slot."""

    values: dict[str, str] = field(default_factory=dict)
    confidence: dict[str, float] = field(default_factory=dict)

    def state(self, slot: str, value: str | None, confidence: float) -> None:
        if value is not None:
            self.values[slot] = value
            self.confidence[slot] = round(float(np.clip(confidence, 0.0, 1.0)), 3)

    def attributes(self, min_confidence: float) -> PersonAttributes:
        """The slots stated with at least ``min_confidence``."""
        return PersonAttributes(**{k: v for k, v in self.values.items()  # type: ignore[arg-type]
                                   if self.confidence[k] >= min_confidence})


def _ramp(value: float, low: float, high: float) -> float:
    """0 at ``low``, 1 at ``high`` (either order), clipped."""
    return float(np.clip((value - low) / (high - low), 0.0, 1.0))


def calibrated(evidence: float, cut: tuple[float, float]) -> float:
    """A confidence in [0, 1] from evidence: 0.5 at ``cut[0]`` (stated with the default
    ``min_slot_confidence``), 1.0 at ``cut[1]``, linear in between and from 0 below."""
    low, high = cut
    if evidence < low:
        return round(0.5 * max(evidence, 0.0) / low, 3)
    return round(0.5 + 0.5 * _ramp(evidence, low, high), 3)


@dataclass(frozen=True, slots=True)
class Crop:
    """A crop prepared for measuring: ``lab`` ``(H, W, 3)``, boolean ``(H, W)`` ``person`` and
    ``skin``, the body parts."""

    lab: np.ndarray
    person: np.ndarray
    skin: np.ndarray
    parts: Parts
    skin_measurable: bool = True  # False for a grey-scale image: skin cannot be told by colour
    face_visible: bool = False  # skin is then this person's own, not the generic test
    height_px: int = 0  # the original crop's height [px]


def _garment(crop: Crop, part: str) -> np.ndarray:
    """Lab pixels ``(N, 3)`` of a part: the person's, skin removed."""
    region = crop.parts.masks[part] & crop.person
    clothed = region & ~crop.skin
    # A beige or brown garment passes the skin test: then all of the part is the garment.
    if int(clothed.sum()) < 0.3 * int(region.sum()):
        return crop.lab[region]
    return crop.lab[clothed]


def _skin_share(crop: Crop, part: str) -> float | None:
    """Skin share of the person's pixels in a part, None when too few pixels."""
    region = crop.parts.masks[part] & crop.person
    total = int(region.sum())
    if total < MIN_PART_PIXELS:
        return None
    return float((region & crop.skin).sum() / total)


def _colour(crop: Crop, parts: tuple[str, ...], min_pixels: int = MIN_GARMENT_PIXELS
            ) -> tuple[str | None, float]:
    """Garment colour of the union of parts and its confidence (vote share)."""
    if not all(crop.parts.seen[p] for p in parts[:1]):
        return None, 0.0
    pixels = np.concatenate([_garment(crop, p) for p in parts if crop.parts.seen[p]])
    if pixels.shape[0] < min_pixels:
        return None, 0.0
    name, share = colors.name_garment(pixels)
    return name, share


def measure(crop: Crop, pose_score: float, eyes_row: float | None) -> Seen:
    """Every slot the crop shows, with its confidence.

    Args:
        crop: the prepared crop; pose_score: the keypoint model's person score [0, 1];
        eyes_row: the eyes' row [px of ``crop``] when the face is visible, else None.
    """
    seen = Seen()
    upper, upper_share = _colour(crop, ("torso",))
    seen.state("upper_color", upper, calibrated(upper_share, COLOUR_SHARE_CUT))
    lower, lower_share = _lower_colour(crop)
    seen.state("lower_color", lower, calibrated(lower_share, COLOUR_SHARE_CUT))
    shoes, shoes_share = _colour(crop, ("feet",), min_pixels=MIN_PART_PIXELS)
    seen.state("shoes_color", shoes, shoes_share * 0.9)
    if crop.parts.seen["torso"] and upper is not None:
        striped = colors.striped_rows(crop.lab, crop.parts.masks["torso"] & crop.person
                                      & ~crop.skin)
        if striped is not None:
            seen.state("upper_pattern", "striped" if striped else "plain", 0.7)
    if crop.skin_measurable:  # a grey-scale image shows no skin by colour
        sleeves = _sleeves(crop)
        if sleeves is not None:
            seen.state("sleeves", *sleeves)
        lower_type = _lower_type(crop, lower)
        if lower_type is not None:
            seen.state("lower_type", *lower_type)
    _upper_type(seen)
    _hair(crop, seen, eyes_row)
    if seen.values.get("lower_type") == "skirt" or seen.values.get("upper_type") == "dress":
        seen.state("presentation", "woman", seen.confidence["lower_type"])
    for slot in list(seen.confidence):
        seen.confidence[slot] = round(seen.confidence[slot] * min(1.0, 0.5 + pose_score / 2), 3)
    return seen


def _lower_colour(crop: Crop) -> tuple[str | None, float]:
    """The lower garment's colour where no long top or coat hides it: the shins when they are
    covered, else (shorts, a skirt, shins unseen) the hips and thighs."""
    shins = _skin_share(crop, "shins") if crop.parts.seen["shins"] else None
    if shins is not None and shins <= COVERED_SKIN:
        name, share = _colour(crop, ("shins",))
        if name is not None:
            return name, share
    return _colour(crop, ("hips", "thighs"))


def _sleeves(crop: Crop) -> tuple[str, float] | None:
    if not crop.parts.seen["forearms"]:
        return None
    skin = _skin_share(crop, "forearms")
    if skin is None:
        return None
    like_top = _like_top(crop, "forearms")
    if skin >= SHORT_SLEEVE_SKIN:
        if not crop.face_visible and crop.height_px < SMALL_CROP_PX:
            return None  # a hand or a brown sleeve passes the generic skin test there
        doubt = SLEEVE_DOUBT if like_top is not None and like_top > SLEEVE_LIKE_TOP else 1.0
        return "short", doubt * (0.6 + 0.4 * _ramp(skin, SHORT_SLEEVE_SKIN, 0.7))
    if skin <= LONG_SLEEVE_SKIN:
        return "long", (0.6 + 0.4 * _ramp(skin, LONG_SLEEVE_SKIN, 0.0))
    return None


def _like_top(crop: Crop, part: str) -> float | None:
    """Share of a part's person pixels within ``SLEEVE_DELTA_E`` of the top's median colour
    (None when the torso is not seen or the part is empty)."""
    if not crop.parts.seen["torso"]:
        return None
    torso = _garment(crop, "torso")
    region = crop.parts.masks[part] & crop.person
    if torso.shape[0] < MIN_GARMENT_PIXELS or int(region.sum()) < MIN_PART_PIXELS:
        return None
    distance = np.linalg.norm(crop.lab[region] - np.median(torso, axis=0), axis=1)
    return float((distance < SLEEVE_DELTA_E).mean())


def _lower_type(crop: Crop, lower_color: str | None) -> tuple[str, float] | None:
    """Shorts, skirt, jeans or trousers from the skin at the knees and on the shins and the
    fabric between the thighs."""
    if lower_color is None or not crop.parts.seen["knees"]:
        return None
    knees = _skin_share(crop, "knees")
    shins = _skin_share(crop, "shins") if crop.parts.seen["shins"] else None
    if knees is None:
        return None
    if knees <= COVERED_SKIN and shins is not None and shins <= COVERED_SKIN:
        covered = 0.6 + 0.4 * _ramp(max(knees, shins), COVERED_SKIN, 0.0)
        knee_pixels, shin_pixels = _garment(crop, "knees"), _garment(crop, "shins")
        score = denim.leg_evidence(knee_pixels, shin_pixels, MIN_PART_PIXELS)
        if score is None:
            return None
        confidence = calibrated(abs(score), denim.EVIDENCE_CUT)
        return ("jeans" if score > 0 else "trousers"), min(covered, confidence)
    legs_bare = max(knees, shins or 0.0)
    if legs_bare < BARE_SKIN:
        return None
    bare = 0.6 + 0.4 * _ramp(legs_bare, BARE_SKIN, 0.7)
    gap_region = crop.parts.masks["thigh_gap"]
    if not crop.parts.seen["thigh_gap"] or int(gap_region.sum()) < MIN_PART_PIXELS:
        return None
    gap = float((gap_region & crop.person).sum() / gap_region.sum())
    if gap >= SKIRT_GAP:
        return "skirt", bare * (0.6 + 0.4 * _ramp(gap, SKIRT_GAP, 0.9))
    if gap <= SHORTS_GAP:
        return "shorts", bare * (0.6 + 0.4 * _ramp(gap, SHORTS_GAP, 0.0))
    return None


def _upper_type(seen: Seen) -> None:
    """Only the types the measured cues show: a dress (a skirt in the top's colour) and a
    t-shirt (short sleeves). Hoods, collars, buttons and zips are not measured, so a long-sleeved
    top stays untyped."""
    upper = seen.values.get("upper_color")
    if seen.values.get("lower_type") == "skirt" and upper == seen.values.get("lower_color"):
        seen.state("upper_type", "dress", min(seen.confidence["lower_type"],
                                              seen.confidence["upper_color"]))
    elif seen.values.get("sleeves") == "short" and upper is not None:
        seen.state("upper_type", "t-shirt", 0.8 * seen.confidence["sleeves"])


def _hair(crop: Crop, seen: Seen, eyes_row: float | None) -> None:
    """Hair colour from the head's non-skin pixels (above the eyes when the face is seen);
    length from hair-coloured pixels beside the neck, only when the hair's colour differs from
    the top's (a dark collar beside the neck is not hair)."""
    if not crop.parts.seen["head"]:
        return
    region = crop.parts.masks["head"] & crop.person & ~crop.skin
    if eyes_row is not None:
        region[int(eyes_row):] = False
    head = crop.lab[region]
    if head.shape[0] < MIN_PART_PIXELS:
        return
    hair_color, share = colors.name_hair(head)
    seen.state("hair_color", hair_color, share * 0.9)
    if hair_color is None or not crop.parts.seen["hair_sides"]:
        return
    reference = np.median(head, axis=0)
    torso = _garment(crop, "torso")
    if torso.shape[0] and np.linalg.norm(np.median(torso, axis=0) - reference) < 2 * HAIR_DELTA_E:
        return
    sides = crop.parts.masks["hair_sides"] & crop.person
    if int(sides.sum()) < MIN_PART_PIXELS:
        return
    near = np.linalg.norm(crop.lab[sides] - reference, axis=1) < HAIR_DELTA_E
    hair = float(near.mean())
    if hair >= LONG_HAIR:
        seen.state("hair_length", "long", 0.5 + 0.5 * _ramp(hair, LONG_HAIR, 0.6))
    elif hair <= SHORT_HAIR:
        seen.state("hair_length", "short", 0.6 + 0.4 * _ramp(hair, SHORT_HAIR, 0.0))


def face_visible(pose_visibility: np.ndarray) -> bool:
    """Nose and both eyes visible: the crop shows a face, not the back of the head."""
    return bool(min(pose_visibility[NOSE], pose_visibility[LEFT_EYE],
                    pose_visibility[RIGHT_EYE]) > 0.8)
