"""The built-in describer: a person crop -> attributes measured on its pixels, no VLM.

Two ways to find the body parts:

- with a pose model (the default, ``[describer] pose = "blazepose"``): keypoints and a person
  mask locate head, torso, arms, forearms, hips, thighs, knees, shins and feet; every slot is
  measured on its own part's pixels and stated only when that part is in the crop and the slot's
  confidence is high enough (:mod:`.seen`, :mod:`.parts_crop`, :mod:`..body_parts`);
- without one (``pose = "none"``): fixed bands of a standing full-body box (:mod:`.regions`)
  and the decisions below, kept for machines without the pose model. They were tuned on the HIL
  renderer and read some of its drawing conventions (a belt means a shirt, a hem at 0.51 of
  the height a jacket), so they describe real people poorly (docs/results.md, issue 12);
  the pose path reads none of them. Jeans are told from trousers on both paths by
  what real denim shows (:mod:`.denim`), no longer by the renderer's old knee streak.

Band decisions:

- colours: the vote winner of each garment band (:mod:`..colors`): the top's nearest palette
  colour (a striped top's base colour), the lower garment's hue after a white balance;
- sleeves: the top's colour is much narrower at the forearms than at the upper arms when the
  forearms are bare;
- lower type: shins unlike the lower garment are bare legs, bare thighs too make shorts, else a
  skirt; covered legs are jeans when their colour and wear say denim (:mod:`.denim`: a dull
  indigo, knees lighter than the shins), else trousers;
- upper type: a skirt in the top's colour is a dress; the top's colour beside the head is a
  hood; a thin band unlike both garments at the waist is a belt over a tucked-in shirt; short
  sleeves are a t-shirt; a top ending low over the hips, or open at the chest, a jacket;
  otherwise a sweater;
- presentation only from weak cues (long hair, skirt, dress -> woman; short hair with trousers
  -> man), which lowers the confidence instead of pretending to know;
- the four target slots (garment colours, sleeves, lower type) get a confidence from the margin
  of their evidence (:func:`band_confidences`) and are left out below ``min_slot_confidence``.

Everything without evidence stays ``None``; accessories are never guessed.

Adapter module: cv2 for resizing and colour conversion.
"""

from __future__ import annotations

import hashlib
import logging
from dataclasses import dataclass, replace
from typing import Final

import numpy as np

from robot_runtime.perception import colors
from robot_runtime.perception.describers import denim, parts_crop, regions, seen
from robot_runtime.perception.describers.phrasing import Phraser
from robot_runtime.ports import PoseModel
from tdsp_core.attributes import PersonAttributes
from tdsp_core.errors import InputError
from tdsp_core.types import Description

logger = logging.getLogger(__name__)

MIN_CROP_HEIGHT: Final[int] = 24  # below this nothing is said [px]
MIN_SKIN_TONE_HEIGHT: Final[int] = 120  # smaller crops show too few face pixels [px]
FLAT_L_STD: Final[float] = 3.0  # a crop with less L* spread than this shows nothing
SKIRT_FILL: Final[float] = 0.45  # garment share at the thighs above which bare legs mean a skirt
LONG_HAIR_BESIDE_NECK: Final[float] = 0.3  # hair share beside the neck -> long hair
LONG_HAIR_BACK: Final[float] = 0.5  # hair share down the upper back -> long hair
#: Top-colour width at the forearms over that at the upper arms below which sleeves are short
#: (a short sleeve ends above the elbow; skin tests miss pale skin under a colour cast).
SHORT_SLEEVE_RATIO: Final[float] = 0.78
STRIPED_FOREARM_SKIN: Final[float] = 0.3  # forearm skin share: short sleeves on a striped top
SHIN_BARE: Final[float] = 0.7  # shin share unlike the lower garment above which legs are bare
SHORTS_THIGH_BARE: Final[float] = 0.8  # bare thighs too: shorts (a skirt covers them)
LONG_TOP_BOTTOM: Final[float] = 0.51  # a top ending below this height share is a jacket
HOOD_SHARE: Final[float] = 0.4  # share beside the head in the top colour above which: a hood
BELT_DELTA_E: Final[float] = 25.0  # a thin waist band this unlike both garments: a belt
FRONT_OPENING: Final[float] = 0.6  # chest-centre share unlike the top: an open jacket
#: Lower colour's chroma gate rise per L* below navy's (:func:`colors.classify_garment_pixels`):
#: black legs' band pixels keep a tint (HIL tuning seeds 1001, 1003, 1005; pose path: 0).
DARK_CHROMA: Final[float] = 0.5
LEG_DELTA_E: Final[float] = 30.0  # knee and shin pixels this near the lower colour: its cloth
MIN_LEG_PIXELS: Final[int] = 12
#: Band-path evidence at which a target slot's confidence is 0.5 (stated with the default
#: ``min_slot_confidence``) and 1.0: calibrated on HIL tuning seeds 1001-1009 (odd) so that the
#: least sure quarter of each slot is left out (docs/results.md, issue 12).
UPPER_SHARE_CUT: Final[tuple[float, float]] = (0.55, 0.9)  # the colour's vote share
LOWER_SHARE_CUT: Final[tuple[float, float]] = (0.6, 0.9)
SLEEVE_EVIDENCE_CUT: Final[tuple[float, float]] = (0.17, 0.5)  # see :func:`_sleeve_evidence`
LOWER_TYPE_EVIDENCE_CUT: Final[tuple[float, float]] = (0.23, 0.5)  # :func:`_lower_type_evidence`
DENIM_MARGIN: Final[float] = 0.3  # denim evidence -> a lower-type margin (its cues' scale)


@dataclass(frozen=True, slots=True)
class BodyFeatures:
    """What was measured on one crop (kept for tuning and for the evaluation report)."""

    upper_color: str | None
    upper_share: float
    lower_color: str | None
    lower_share: float
    shoes_color: str | None
    hair_color: str | None
    hair_share: float
    hair_beside_neck: float
    hair_back: float
    face_visible: bool
    forearm_skin: float
    upper_arm_skin: float
    shin_skin: float
    skirt_fill: float
    striped: bool
    sleeve_ratio: float  # upper-colour width at the forearms / at the upper arms
    shin_bare: float  # share of the shins unlike the lower garment
    thigh_bare: float  # share of the thighs unlike the lower garment
    garment_bottom: float | None  # where the upper garment ends [height share]
    hood: float = 0.0  # share beside the neck and head in the top's colour
    belt: float = 0.0  # largest share of a two-row band at the waist unlike both garments
    front_opening: float = 0.0  # share of the chest centre unlike the top
    denim: float = 0.0  # signed denim evidence of covered legs (> 0: jeans), :mod:`.denim`


def _name(lab: np.ndarray, min_pixels: int = 12) -> tuple[str | None, float, np.ndarray | None]:
    """Colour name, vote share and median Lab of a region's ``(N, 3)`` pixels (all vote)."""
    name, share = colors.name_color(lab, min_pixels=min_pixels)
    return name, share, (np.median(lab, axis=0) if name is not None else None)


def _striped_base(lab: np.ndarray, name: str | None) -> str | None:
    """The garment colour of a striped top (stripes are white, or navy on white/beige)."""
    shares = colors.vote(colors.classify_pixels(lab), len(colors.COLORS))
    first, second = (colors.COLORS[i] for i in np.argsort(shares)[::-1][:2])
    pair = {first, second}
    if pair == {"white", "navy"}:
        return first
    if "white" in pair:
        return (pair - {"white"}).pop()
    if "navy" in pair and "beige" in pair:
        return "beige"
    return name


def _denim_evidence(body: regions.BodyCrop, lower_lab: np.ndarray) -> float:
    """:func:`.denim.evidence` of the knee and shin bands' cloth (pixels near the lower
    garment's colour: not floor, not skin); the colour alone when the shins show too little."""
    def cloth(band: regions.Band) -> np.ndarray:
        lab = body.garment(band)
        return lab[colors.lab_distance(lab, lower_lab) < LEG_DELTA_E]

    score = denim.leg_evidence(cloth(regions.KNEES), cloth(regions.SHINS), MIN_LEG_PIXELS)
    return denim.evidence(lower_lab, None) if score is None else score


def measure(body: regions.BodyCrop) -> BodyFeatures:
    """Every measurement the decisions need, from a prepared crop."""
    torso = body.garment(regions.TORSO)
    upper_color, upper_share, _ = _name(torso)
    is_striped = regions.striped(body)
    if is_striped and torso.shape[0]:
        upper_color = _striped_base(torso, upper_color)
    lower_color, lower_share, lower_lab = _name(body.garment(regions.PELVIS))
    if lower_color is not None:  # by hue, under the background's light: as the pose path
        lower_color, lower_share = colors.name_garment(
            body.garment(regions.PELVIS, balanced=True), dark_chroma=DARK_CHROMA)
    shoes_color, _, _ = _name(body.pixels(regions.FEET, skin=None), min_pixels=6)
    crown = body.pixels(regions.CROWN, skin=False)
    hair_color, hair_share = colors.name_hair(regions.lit_pixels(crown, 0.8))
    hair_lab = np.median(crown, axis=0) if hair_color is not None else None
    beside = back = 0.0
    if hair_lab is not None:
        beside = body.share_near(regions.BESIDE_NECK, hair_lab, 12.0)
        back = body.share_near(regions.BACK_HAIR, hair_lab, 12.0)
    skirt_fill = body.share_near(regions.THIGHS, lower_lab) if lower_lab is not None else 0.0
    core = body.pixels(regions.TORSO_CORE, skin=None)
    upper_lab = np.median(core, axis=0) if core.shape[0] >= 5 else None
    sleeve_ratio, bottom = 1.0, None
    if upper_lab is not None and upper_color is not None:
        index: tuple[int, ...] = (colors.COLORS.index(upper_color),)
        if is_striped:  # count the stripes as the garment too
            shares = colors.vote(colors.classify_pixels(torso), len(colors.COLORS))
            index = tuple(int(i) for i in np.argsort(shares)[::-1][:2])
        upper_arms = regions.colour_width(body, regions.UPPER_ARMS_ROWS, index)
        forearms = regions.colour_width(body, regions.FOREARMS_ROWS, index)
        sleeve_ratio = forearms / max(upper_arms, 1e-3)
    hood = belt = opening = denim_score = shin_bare = thigh_bare = 0.0
    if torso.shape[0] >= 12:
        # The whole torso band's colour: the chest centre may be a jacket's inner layer.
        top_lab = np.median(torso, axis=0)
        hood = regions.hood_share(body, top_lab)
        opening = regions.unlike_share(body, regions.FRONT_OPENING, [top_lab])
        if lower_lab is not None:
            belt = max(regions.thin_band(body, part, top_lab, lower_lab)
                       for part in regions.BELT_PARTS)
            if upper_color is not None:
                bottom = regions.garment_bottom(body, top_lab, lower_lab)
    if lower_lab is not None:
        denim_score = _denim_evidence(body, lower_lab)
        shin_bare = 1.0 - body.share_near(regions.SHINS, lower_lab, 20.0)
        thigh_bare = 1.0 - body.share_near(regions.THIGHS, lower_lab, 20.0)
    return BodyFeatures(
        upper_color=upper_color, upper_share=upper_share, lower_color=lower_color,
        lower_share=lower_share, shoes_color=shoes_color, hair_color=hair_color,
        hair_share=hair_share, hair_beside_neck=beside, hair_back=back,
        face_visible=body.face is not None, forearm_skin=body.skin_share(regions.FOREARMS),
        upper_arm_skin=body.skin_share(regions.UPPER_ARMS),
        shin_skin=body.skin_share(regions.SHINS),
        skirt_fill=skirt_fill, striped=is_striped, sleeve_ratio=sleeve_ratio,
        shin_bare=shin_bare, thigh_bare=thigh_bare, garment_bottom=bottom, hood=hood,
        belt=belt, front_opening=opening, denim=denim_score,
    )


def _upper_type(f: BodyFeatures, sleeves: str, lower_type: str | None) -> str:
    """Garment type from the garment cues, in order of how specific they are.

    A dress is a skirt in the top's colour; a hood makes a hoodie and a belt a (tucked-in)
    shirt, whatever the sleeves; then short sleeves are a t-shirt; a top ending low over the
    hips or open at the chest a jacket; a long-sleeved top with no cue a sweater (a shirt whose
    belt is hidden reads as a sweater or a t-shirt).
    """
    if lower_type == "skirt" and f.upper_color == f.lower_color:
        return "dress"
    if f.hood > HOOD_SHARE:
        return "hoodie"
    if f.belt > BELT_DELTA_E:
        return "shirt"
    if sleeves == "short":
        return "t-shirt"
    long_top = f.garment_bottom is not None and f.garment_bottom >= LONG_TOP_BOTTOM
    if long_top or f.front_opening > FRONT_OPENING:
        return "jacket"
    return "sweater"


def _sleeve_evidence(f: BodyFeatures, sleeves: str) -> float:
    """How far the forearm/upper-arm width ratio is from the cut, plus agreeing skin: more skin
    on the forearms than on the upper arms for short sleeves, less for long ones."""
    margin = abs(f.sleeve_ratio - SHORT_SLEEVE_RATIO)
    if sleeves == "short":
        return margin + 0.3 * (f.forearm_skin - f.upper_arm_skin)
    return margin + 0.3 * (f.upper_arm_skin - f.forearm_skin + 0.3)


def _lower_type_evidence(f: BodyFeatures, lower_type: str) -> float:
    """The smallest margin of the decision's cues to their cuts, plus a fifth of the lower
    garment's colour share (a split colour means the legs' garment was not found cleanly)."""
    if lower_type in ("shorts", "skirt"):
        margin = 2.0 * min(f.shin_bare - SHIN_BARE, abs(f.thigh_bare - SHORTS_THIGH_BARE))
    else:
        margin = min(SHIN_BARE - f.shin_bare, DENIM_MARGIN * abs(f.denim))
    return margin + 0.2 * f.lower_share


def band_confidences(f: BodyFeatures, attributes: PersonAttributes) -> dict[str, float]:
    """Confidences of the band path's target slots (the other slots get none)."""
    slots: dict[str, float] = {}
    if attributes.upper_color is not None:
        slots["upper_color"] = seen.calibrated(f.upper_share, UPPER_SHARE_CUT)
    if attributes.lower_color is not None:
        slots["lower_color"] = seen.calibrated(f.lower_share, LOWER_SHARE_CUT)
    if attributes.sleeves is not None:
        slots["sleeves"] = seen.calibrated(_sleeve_evidence(f, attributes.sleeves),
                                       SLEEVE_EVIDENCE_CUT)
    if attributes.lower_type is not None:
        slots["lower_type"] = seen.calibrated(_lower_type_evidence(f, attributes.lower_type),
                                          LOWER_TYPE_EVIDENCE_CUT)
    return slots


def decide(features: BodyFeatures, skin_tone: str | None) -> PersonAttributes:
    """Attributes from measurements; slots without evidence stay ``None``."""
    f = features
    hair_length = None
    if f.hair_color is not None:
        long_hair = f.hair_beside_neck > LONG_HAIR_BESIDE_NECK or (
            f.hair_back > LONG_HAIR_BACK and f.upper_color is not None and not f.face_visible
        )
        hair_length = "long" if long_hair else "short"
    short = f.sleeve_ratio < SHORT_SLEEVE_RATIO
    if f.striped:  # stripes blur the width measure: bare forearms must then show as skin
        short = short or f.forearm_skin > STRIPED_FOREARM_SKIN
    sleeves = "short" if short else "long"
    lower_type = None
    if f.lower_color is not None:
        if f.shin_bare > SHIN_BARE:
            lower_type = "shorts" if f.thigh_bare > SHORTS_THIGH_BARE else "skirt"
        else:
            lower_type = "jeans" if f.denim > 0 else "trousers"
    presentation = None
    if hair_length == "long" or lower_type == "skirt":
        presentation = "woman"
    elif hair_length == "short" and lower_type in ("trousers", "jeans", "shorts"):
        presentation = "man"
    upper_type = None
    if f.upper_color is not None:
        upper_type = _upper_type(f, sleeves, lower_type)
    return PersonAttributes(
        presentation=presentation, skin_tone=skin_tone, hair_color=f.hair_color,
        hair_length=hair_length, upper_type=upper_type, upper_color=f.upper_color,
        upper_pattern=None if f.upper_color is None else ("striped" if f.striped else "plain"),
        sleeves=sleeves if f.upper_color is not None else None, lower_type=lower_type,
        lower_color=f.lower_color, shoes_color=f.shoes_color,
    )


class AttributeDescriber:
    """Describer port implementation: garment cues measured on the crop's pixels.

    With a pose model, body parts come from its keypoints and mask (:mod:`.seen`) and each slot
    is stated only when its part is in the crop and its confidence reaches
    ``min_slot_confidence``. Without one (``pose=None``), the older fixed bands of a standing
    full-body box are used (:func:`measure`, :func:`decide`); there the four target slots
    (garment colours, sleeves, lower type) are left out below ``min_slot_confidence``
    (:func:`band_confidences`) and the others are stated as decided.

    Args:
        phrasing: ``"canonical"`` or ``"varied"`` (see :mod:`.phrasing`).
        seed: seed of the varied phrasing.
        pose: keypoint + person-mask model (the ``PoseModel`` port), or None.
        min_slot_confidence: slots less confident than this are left out [0, 1].
    """

    name = "attributes"

    def __init__(self, phrasing: str = "canonical", seed: int = 0,
                 pose: PoseModel | None = None, min_slot_confidence: float = 0.5) -> None:
        self.phraser = Phraser(phrasing, seed)
        self.pose = pose
        self.min_slot_confidence = min_slot_confidence

    def describe(self, crop: np.ndarray) -> Description:
        """One sentence, attributes and a confidence in [0, 1] for a BGR person crop."""
        attributes, confidence, slots = self.analyse_slots(crop)
        view_key = hashlib.blake2b(np.ascontiguousarray(crop).data, digest_size=8).digest()
        text = self.phraser.phrase(attributes, view_key)
        return Description(text=text, attributes=attributes, confidence=confidence,
                           source=self.name, slot_confidence=slots)

    def analyse(self, crop: np.ndarray) -> tuple[PersonAttributes, float]:
        """Attributes of a crop and their confidence, without a sentence.

        Raises:
            InputError: ``crop`` is not an ``(H, W, 3)`` uint8 image with ``H, W >= 1``.
        """
        attributes, confidence, _ = self.analyse_slots(crop)
        return attributes, confidence

    def analyse_slots(self, crop: np.ndarray) -> tuple[PersonAttributes, float, dict[str, float]]:
        """Attributes, overall confidence and the confidence of each stated slot.

        Raises:
            InputError: ``crop`` is not an ``(H, W, 3)`` uint8 image with ``H, W >= 1``.
        """
        check_crop(crop)
        if crop.shape[0] < MIN_CROP_HEIGHT or crop.shape[1] < 4:
            return PersonAttributes(), 0.0, {}
        if self.pose is not None:
            return self._analyse_pose(crop, self.pose)
        body = regions.prepare(crop)
        if float(body.lab[..., 0].std()) < FLAT_L_STD:
            return PersonAttributes(), 0.0, {}  # a flat patch: no person to describe
        features = measure(body)
        skin_tone = colors.name_skin(body.face) if body.face is not None else None
        attributes = decide(features, skin_tone)
        size = min(1.0, crop.shape[0] / 160.0)
        shares = [features.upper_share, features.lower_share, max(features.hair_share, 0.3)]
        confidence = size * float(np.mean(shares))
        if attributes.presentation is not None:
            confidence *= 0.9  # presentation is a weak cue
        slots = band_confidences(features, attributes)
        unsure = {k: None for k, v in slots.items() if v < self.min_slot_confidence}
        return replace(attributes, **unsure), round(confidence, 3), {
            k: v for k, v in slots.items() if k not in unsure}

    def _analyse_pose(self, crop: np.ndarray, pose_model: PoseModel
                      ) -> tuple[PersonAttributes, float, dict[str, float]]:
        pose = pose_model.estimate(crop)
        if pose is None:
            return PersonAttributes(), 0.0, {}  # no person found: nothing is said
        prepared, face, eyes_row = parts_crop.prepare(crop, pose)
        seen_slots = seen.measure(prepared, pose.score, eyes_row)
        if face is not None and crop.shape[0] >= MIN_SKIN_TONE_HEIGHT:
            seen_slots.state("skin_tone", colors.name_skin(face), 0.6)
        attributes = seen_slots.attributes(self.min_slot_confidence)
        slots = {k: v for k, v in seen_slots.confidence.items()
                 if getattr(attributes, k) is not None}
        size = min(1.0, crop.shape[0] / 160.0)
        confidence = size * float(np.mean(list(slots.values()))) if slots else 0.0
        return attributes, round(confidence, 3), slots


def check_crop(crop: object) -> None:
    """Raise :class:`InputError` unless ``crop`` is an ``(H, W, 3)`` uint8 image."""
    if not isinstance(crop, np.ndarray):
        raise InputError(f"crop: expected a numpy image, got {type(crop).__name__}")
    if crop.ndim != 3 or crop.shape[2] != 3 or crop.dtype != np.uint8:
        raise InputError(f"crop: expected (H, W, 3) uint8 BGR, got {crop.shape} {crop.dtype}")
    if crop.shape[0] < 1 or crop.shape[1] < 1:
        raise InputError(f"crop: empty image {crop.shape}")

