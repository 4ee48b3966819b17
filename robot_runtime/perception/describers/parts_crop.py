"""A person crop and its pose -> the :class:`~.seen.Crop` the slot measurements run on.

The crop is resized to ``WORK_HEIGHT`` rows (every measurement costs the same whatever the box),
white-balanced on the background around the person (pixels the mask says are not the person;
:func:`~robot_runtime.perception.colors.white_balance`: gains clamped and only half applied, so a
coloured wall cannot repaint the garments), converted to CIELAB.
Skin is this person's own skin when a face is visible (the face's colour under this light), else
the generic warm-hue test.

Adapter module: cv2 for resizing and colour conversion.
"""

from __future__ import annotations

from typing import Final

import cv2
import numpy as np

from robot_runtime.perception import colors
from robot_runtime.perception.body_parts import LEFT_EYE, RIGHT_EYE, Pose, part_masks
from robot_runtime.perception.describers.seen import PERSON, Crop, face_visible

WORK_HEIGHT: Final[int] = 128  # crops are measured at this height [px]
BACKGROUND: Final[float] = 0.2  # mask probability below which a pixel is background
FACE_DELTA_E: Final[float] = 16.0  # skin = this close to a visible face's colour
MIN_FACE_PIXELS: Final[int] = 6
MIN_FACE_CROP_PX: Final[int] = 100  # in smaller crops the face is a few blurred pixels [px]
LIMB_DELTA_E: Final[float] = 30.0  # skin-like pixels this close to the face: limbs in shade
LIMB_DELTA_L: Final[float] = 12.0  # ... and at most this much darker than it
GREY_CHROMA: Final[float] = 2.0  # the crop's 95th-percentile chroma below this: grey-scale


def prepare(crop: np.ndarray, pose: Pose) -> tuple[Crop, np.ndarray | None, float | None]:
    """The measured crop, the Lab colour of a visible face and the eyes' row [px of the
    measured crop] (both None when no face is seen).

    Args:
        crop: ``(H, W, 3)`` uint8 BGR person crop; pose: its pose (crop pixels).
    """
    h, w = crop.shape[:2]
    width = int(np.clip(round(w * WORK_HEIGHT / h), 8, 3 * WORK_HEIGHT))
    small = cv2.resize(crop, (width, WORK_HEIGHT), interpolation=cv2.INTER_AREA)
    mask = cv2.resize(pose.mask, (width, WORK_HEIGHT), interpolation=cv2.INTER_LINEAR)
    lab = colors.to_lab(colors.white_balance(small, mask < BACKGROUND))
    person = mask > PERSON
    # A grey-scale picture has no chroma anywhere (a person in black has none on the clothes).
    measurable = float(np.percentile(np.hypot(lab[..., 1], lab[..., 2]), 95)) >= GREY_CHROMA
    generic = colors.skin_like(lab.reshape(-1, 3)).reshape(lab.shape[:2]) & person
    parts = part_masks(pose, WORK_HEIGHT, width)
    face, eyes_row = None, None
    if face_visible(pose.visibility) and parts.seen["head"] and h >= MIN_FACE_CROP_PX:
        points = pose.scaled(WORK_HEIGHT, width)
        eyes_row = float((points[LEFT_EYE, 1] + points[RIGHT_EYE, 1]) / 2)
        face_pixels = lab[parts.masks["head"] & generic]
        if face_pixels.shape[0] >= MIN_FACE_PIXELS:
            face = np.median(face_pixels, axis=0)
    skin = generic
    if face is not None:
        # This person's skin under this light: catches pale skin under a cool cast, and keeps
        # out a brown jacket that the generic test would take for skin.
        to_face = np.linalg.norm(lab - face, axis=2)
        as_light = lab[..., 0] > face[0] - LIMB_DELTA_L  # a dark brown sleeve is darker
        skin = person & ((to_face < FACE_DELTA_E) | (generic & as_light & (to_face < LIMB_DELTA_E)))
    prepared = Crop(lab=lab, person=person, skin=skin, parts=parts, skin_measurable=measurable,
                    face_visible=face is not None, height_px=h)
    return prepared, face, eyes_row
