"""Body parts of a person crop from keypoints and a person mask (BlazePose's 33-point topology).

A :class:`Pose` holds what a keypoint model saw on one crop; :func:`part_masks` turns it into
boolean masks of the parts the describer measures, on an image of any size: head, torso, upper
arms, forearms, hips, thighs, shins and feet, plus the gap between the thighs (a skirt fills it,
shorts and trousers leave it to the background). Limbs are capsules around their bone (width
in proportion to the torso), the torso is the shoulder-hip quadrilateral. A part is *seen* when
its end keypoints lie inside the crop and the model is confident they are there; for the limbs,
one side seen is enough.

Pure: numpy only.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final

import numpy as np

KEYPOINT_COUNT: Final[int] = 33
NOSE, LEFT_EYE, RIGHT_EYE, LEFT_EAR, RIGHT_EAR = 0, 2, 5, 7, 8
LEFT_SHOULDER, RIGHT_SHOULDER, LEFT_ELBOW, RIGHT_ELBOW = 11, 12, 13, 14
LEFT_WRIST, RIGHT_WRIST, LEFT_HIP, RIGHT_HIP = 15, 16, 23, 24
LEFT_KNEE, RIGHT_KNEE, LEFT_ANKLE, RIGHT_ANKLE = 25, 26, 27, 28
LEFT_FOOT, RIGHT_FOOT = 31, 32

#: Limb bones (start, end keypoint) per part, left side first.
LIMBS: Final[dict[str, tuple[tuple[int, int], ...]]] = {
    "upper_arms": ((LEFT_SHOULDER, LEFT_ELBOW), (RIGHT_SHOULDER, RIGHT_ELBOW)),
    "forearms": ((LEFT_ELBOW, LEFT_WRIST), (RIGHT_ELBOW, RIGHT_WRIST)),
    "thighs": ((LEFT_HIP, LEFT_KNEE), (RIGHT_HIP, RIGHT_KNEE)),
    "shins": ((LEFT_KNEE, LEFT_ANKLE), (RIGHT_KNEE, RIGHT_ANKLE)),
    "feet": ((LEFT_ANKLE, LEFT_FOOT), (RIGHT_ANKLE, RIGHT_FOOT)),
}
#: Capsule radius of each limb part as a share of the torso length (shoulders to hips).
LIMB_RADIUS: Final[dict[str, float]] = {
    "upper_arms": 0.11, "forearms": 0.09, "thighs": 0.15, "shins": 0.11, "feet": 0.09,
}
#: Limb parts trimmed at both ends by this share of the bone: the joints mix two garments.
LIMB_TRIM: Final[float] = 0.15
#: Share of the bone trimmed at the far end instead, per part: the hand is skin whatever the
#: sleeves, and a small crop's hand spreads over the wrist end of the forearm.
END_TRIM: Final[dict[str, float]] = {"forearms": 0.35}
MIN_PRESENCE: Final[float] = 0.7  # a keypoint less likely than this to be in the image: unseen
MIN_VISIBILITY: Final[float] = 0.5  # ... or less likely than this to be unoccluded
GAP_CLEARANCE: Final[float] = 0.7  # the thigh gap keeps this share of a thigh radius off a bone
MAX_KNEE_SPREAD: Final[float] = 1.6  # knees farther apart than this x the hips: legs spread
INSIDE_MARGIN: Final[float] = 0.02  # keypoints this far outside the crop still count [share]
#: A thigh or shin counts as seen only when its lower joint is at least this share of the torso
#: length below its upper one. Standing and walking people's legs point down; a model that
#: puts the knees above the hips on an upper-body crop is guessing legs that are not there.
MIN_LEG_DROP: Final[float] = 0.25
#: The leg bones a part rests on: a shin needs its thigh to point down, a foot its whole leg.
LEG_CHAIN: Final[dict[str, tuple[tuple[tuple[int, int], ...], ...]]] = {
    "thighs": (((LEFT_HIP, LEFT_KNEE),), ((RIGHT_HIP, RIGHT_KNEE),)),
    "shins": (((LEFT_HIP, LEFT_KNEE), (LEFT_KNEE, LEFT_ANKLE)),
              ((RIGHT_HIP, RIGHT_KNEE), (RIGHT_KNEE, RIGHT_ANKLE))),
    "feet": (((LEFT_HIP, LEFT_KNEE), (LEFT_KNEE, LEFT_ANKLE)),
             ((RIGHT_HIP, RIGHT_KNEE), (RIGHT_KNEE, RIGHT_ANKLE))),
}


@dataclass(frozen=True, slots=True)
class Pose:
    """A keypoint model's output on one crop.

    Attributes:
        keypoints: ``(33, 2)`` float32 ``(x, y)`` in the crop's pixels (may lie outside it).
        visibility: ``(33,)`` probability that each keypoint is visible (not occluded).
        presence: ``(33,)`` probability that each keypoint is inside the model's input.
        mask: ``(H, W)`` float32 person probability per crop pixel.
        score: probability that the crop shows a person at all.
    """

    keypoints: np.ndarray
    visibility: np.ndarray
    presence: np.ndarray
    mask: np.ndarray
    score: float

    @property
    def shape(self) -> tuple[int, int]:
        """The crop's ``(H, W)``."""
        return int(self.mask.shape[0]), int(self.mask.shape[1])

    def seen(self, index: int) -> bool:
        """Keypoint inside the crop (within ``INSIDE_MARGIN``) and confidently there."""
        h, w = self.shape
        x, y = self.keypoints[index]
        inside = (-INSIDE_MARGIN * w <= x <= (1 + INSIDE_MARGIN) * w
                  and -INSIDE_MARGIN * h <= y <= (1 + INSIDE_MARGIN) * h)
        return bool(inside and self.presence[index] >= MIN_PRESENCE
                    and self.visibility[index] >= MIN_VISIBILITY)

    def scaled(self, height: int, width: int) -> np.ndarray:
        """Keypoints ``(33, 2)`` in the pixels of the crop resized to ``(height, width)``."""
        h, w = self.shape
        return self.keypoints * np.array([width / w, height / h], np.float32)


def _segment_distance(xs: np.ndarray, ys: np.ndarray, a: np.ndarray, b: np.ndarray,
                      trim: float, end_trim: float | None = None) -> np.ndarray:
    """Distance of every grid point to segment ``a``-``b`` trimmed by ``trim`` at ``a`` and by
    ``end_trim`` (default ``trim``) at ``b``."""
    far = trim if end_trim is None else end_trim
    start, end = a + trim * (b - a), b - far * (b - a)
    span = end - start
    length2 = max(float(span @ span), 1e-6)
    t = np.clip(((xs - start[0]) * span[0] + (ys - start[1]) * span[1]) / length2, 0.0, 1.0)
    return np.hypot(xs - (start[0] + t * span[0]), ys - (start[1] + t * span[1]))


def _inside_polygon(xs: np.ndarray, ys: np.ndarray, corners: np.ndarray) -> np.ndarray:
    """Grid points inside a convex polygon given by ``(K, 2)`` corners in either winding."""
    signs = []
    for i in range(len(corners)):
        (x0, y0), (x1, y1) = corners[i], corners[(i + 1) % len(corners)]
        signs.append((x1 - x0) * (ys - y0) - (y1 - y0) * (xs - x0))
    stacked = np.stack(signs)
    return np.all(stacked >= 0, axis=0) | np.all(stacked <= 0, axis=0)


@dataclass(frozen=True, slots=True)
class Parts:
    """Boolean ``(H, W)`` masks per part name and whether each part was seen."""

    masks: dict[str, np.ndarray]
    seen: dict[str, bool]
    torso_length: float  # shoulders to hips [px of the part masks' image]


def part_masks(pose: Pose, height: int, width: int) -> Parts:
    """Masks of the body parts on the crop resized to ``(height, width)``.

    Parts: ``head``, ``torso``, ``hips``, ``knees``, ``thigh_gap`` and the limb parts of
    :data:`LIMBS`; ``hair_sides`` is the band beside the neck from ear to shoulder height (long
    hair falls there). Masks are geometric only: combine them with the person mask to keep the
    person's pixels.
    """
    points = pose.scaled(height, width)
    ys, xs = np.mgrid[0:height, 0:width].astype(np.float32)
    shoulders = (points[LEFT_SHOULDER] + points[RIGHT_SHOULDER]) / 2
    hips = (points[LEFT_HIP] + points[RIGHT_HIP]) / 2
    torso_length = max(float(np.linalg.norm(hips - shoulders)), 4.0)
    masks: dict[str, np.ndarray] = {}
    seen: dict[str, bool] = {}
    for part, bones in LIMBS.items():
        radius = LIMB_RADIUS[part] * torso_length
        mask = np.zeros((height, width), bool)
        sides = []
        for side, (a, b) in enumerate(bones):
            side_seen = pose.seen(a) and pose.seen(b)
            if side_seen and part in LEG_CHAIN:
                side_seen = all(points[lower][1] - points[upper][1]
                                >= MIN_LEG_DROP * torso_length
                                for upper, lower in LEG_CHAIN[part][side])
            sides.append(side_seen)
            if side_seen:
                mask |= _segment_distance(xs, ys, points[a], points[b], LIMB_TRIM,
                                          END_TRIM.get(part)) < radius
        masks[part], seen[part] = mask, any(sides)
    # The torso: the shoulder-hip quadrilateral pulled in from the arms and the neck.
    quad = np.stack([points[LEFT_SHOULDER], points[RIGHT_SHOULDER], points[RIGHT_HIP],
                     points[LEFT_HIP]])
    centre = quad.mean(axis=0)
    inner = centre + 0.8 * (quad - centre)
    inner[:2] += 0.1 * (hips - shoulders)  # leave the neck and collar out
    masks["torso"] = _inside_polygon(xs, ys, inner)
    # Shoulders and a hip; or, on an upper-body crop, hips below its bottom edge (the torso
    # then shows down to that edge). Hips inside the crop but unsure mean an unsure pose.
    hips_below = bool(np.all(pose.keypoints[[LEFT_HIP, RIGHT_HIP], 1] > pose.shape[0]))
    seen["torso"] = (pose.seen(LEFT_SHOULDER) and pose.seen(RIGHT_SHOULDER)
                     and (pose.seen(LEFT_HIP) or pose.seen(RIGHT_HIP) or hips_below))
    # The hips: from the hip line a fifth of the torso down, as wide as the hips plus a margin.
    half = (points[LEFT_HIP] - points[RIGHT_HIP]) / 2
    down = (hips - shoulders) / torso_length
    lateral = half * 1.3
    masks["hips"] = _inside_polygon(xs, ys, np.stack([
        hips + lateral, hips - lateral, hips - lateral + 0.28 * torso_length * down,
        hips + lateral + 0.28 * torso_length * down]))
    seen["hips"] = pose.seen(LEFT_HIP) and pose.seen(RIGHT_HIP)
    # Between the thighs: from below the crotch down to above the knees.
    knees = (points[LEFT_KNEE] + points[RIGHT_KNEE]) / 2
    gap = _inside_polygon(xs, ys, np.stack([
        hips + 0.4 * (knees - hips), points[LEFT_KNEE] + 0.3 * (hips - knees),
        points[RIGHT_KNEE] + 0.3 * (hips - knees)]))
    thigh_radius = GAP_CLEARANCE * LIMB_RADIUS["thighs"] * torso_length
    for a, b in LIMBS["thighs"]:
        gap &= _segment_distance(xs, ys, points[a], points[b], 0.0) >= thigh_radius
    masks["thigh_gap"] = gap
    # Legs spread wide (a stride, a kick): the gap shows the other leg, not what covers it.
    hip_width = float(np.linalg.norm(points[LEFT_HIP] - points[RIGHT_HIP]))
    knee_width = float(np.linalg.norm(points[LEFT_KNEE] - points[RIGHT_KNEE]))
    legs_together = knee_width <= MAX_KNEE_SPREAD * max(hip_width, 1.0)
    # The knees: the lower third of the thighs and the top fifth of the shins (bare knees mean
    # shorts or a skirt even when socks cover the shins).
    knee_radius = LIMB_RADIUS["shins"] * torso_length
    knees_mask = np.zeros((height, width), bool)
    for (hip, knee), (_, ankle) in zip(LIMBS["thighs"], LIMBS["shins"], strict=True):
        if pose.seen(knee) and pose.seen(hip):
            above = points[knee] + 0.3 * (points[hip] - points[knee])
            below = points[knee] + 0.2 * (points[ankle] - points[knee])
            knees_mask |= _segment_distance(xs, ys, above, below, 0.0) < knee_radius
    masks["knees"] = knees_mask
    seen["knees"] = bool(knees_mask.any())
    seen["thigh_gap"] = legs_together and all(
        pose.seen(i) for i in (LEFT_HIP, RIGHT_HIP, LEFT_KNEE, RIGHT_KNEE))
    masks["head"], seen["head"] = _head(pose, points, xs, ys, torso_length)
    masks["hair_sides"] = _hair_sides(points, xs, ys, torso_length)
    seen["hair_sides"] = seen["head"] and pose.seen(LEFT_SHOULDER) and pose.seen(RIGHT_SHOULDER)
    return Parts(masks=masks, seen=seen, torso_length=torso_length)


def _head(pose: Pose, points: np.ndarray, xs: np.ndarray, ys: np.ndarray,
          torso_length: float) -> tuple[np.ndarray, bool]:
    """A disc over the head: centred between the ears (the nose when they are unseen), radius
    from the ear distance or a share of the torso, moved up to cover the crown."""
    ears = [points[i] for i in (LEFT_EAR, RIGHT_EAR) if pose.seen(i)]
    centre = np.mean(ears, axis=0) if ears else points[NOSE]
    ear_span = float(np.linalg.norm(points[LEFT_EAR] - points[RIGHT_EAR]))
    radius = max(0.6 * ear_span, 0.2 * torso_length, 2.0)
    centre = centre - np.array([0.0, 0.3 * radius], np.float32)
    seen = pose.seen(NOSE) or bool(ears)
    return np.hypot(xs - centre[0], ys - centre[1]) < radius, seen


def _hair_sides(points: np.ndarray, xs: np.ndarray, ys: np.ndarray,
                torso_length: float) -> np.ndarray:
    """Beside and behind the neck, from ear height down to the shoulder line."""
    ears = (points[LEFT_EAR] + points[RIGHT_EAR]) / 2
    shoulders = (points[LEFT_SHOULDER] + points[RIGHT_SHOULDER]) / 2
    top = ears[1] + 0.05 * torso_length
    bottom = shoulders[1] - 0.02 * torso_length
    half_width = max(0.5 * float(abs(points[LEFT_SHOULDER][0] - points[RIGHT_SHOULDER][0])),
                     0.15 * torso_length)
    neck = 0.1 * torso_length  # the neck itself is left out
    band = (ys >= top) & (ys <= bottom) & (np.abs(xs - ears[0]) <= 0.75 * half_width)
    return band & (np.abs(xs - ears[0]) >= neck)
