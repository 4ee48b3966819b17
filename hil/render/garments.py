"""Garment details of the drawn figures: what tells look-alike garments apart.

Real garments of the same colour differ in visible ways, and the figures carry the coarse ones
(a few centimetres or more, so they survive at 80 px tall and JPEG):

- shirts are tucked in under a belt (the leather standing out most from both garments), with a
  collar, and a button placket seen from the front;
- sweaters end in a ribbed hem band in a darker shade of the knit;
- hoodies have a hood lying behind the neck (beside it from the front, over the upper back from
  behind), a rim round the neck, a kangaroo pocket and drawstrings;
- jackets reach over the hips and, seen from the front, are open over a contrasting inner layer
  between darker lapels;
- jeans are denim (:mod:`hil.render.denim`): an indigo, black or gray wash, lighter where
  thighs and knees wear, a fine twill grain, ochre seams; trousers are smooth, even cloth.

:class:`GarmentDetails` is a mixin of the figure brush (:mod:`hil.render.figure`): it draws with
the brush's primitives on the brush's canvas.
"""

from __future__ import annotations

import functools

import cv2
import numpy as np

from hil.render.brush_primitives import BrushPrimitives
from hil.render.denim import paint_denim_leg
from robot_runtime.perception.colors import rgb_to_lab

SHIFT = 4  # cv2 fractional bits, as hil.render.figure
AA = cv2.LINE_AA
#: Belt leathers (sRGB): each shirt gets the one standing out most from both garments.
BELTS = ((40, 28, 20), (150, 100, 55), (20, 20, 22))
#: Where each top ends [share of the height]: shirts are tucked in, jackets reach over the hips.
TOP_BOTTOM = {"shirt": 0.515, "sweater": 0.5, "t-shirt": 0.5, "hoodie": 0.5, "jacket": 0.445}


def bgr(rgb: tuple[int, int, int], gain: float) -> tuple[float, float, float, float]:
    return (min(255.0, rgb[2] * gain), min(255.0, rgb[1] * gain), min(255.0, rgb[0] * gain), 255.0)


def _rgb_distance(a: tuple[int, int, int], b: tuple[int, int, int]) -> float:
    """CIE76 distance between two sRGB colours."""
    return float(np.linalg.norm(rgb_to_lab(a) - rgb_to_lab(b)))


@functools.lru_cache(maxsize=256)  # bound: one entry per garment colour pair in a cast
def belt_for(upper: tuple[int, int, int], lower: tuple[int, int, int]) -> tuple[int, int, int]:
    """The belt of :data:`BELTS` farthest (CIE76) from the nearer of the two garments."""
    return max(BELTS, key=lambda rgb: min(_rgb_distance(rgb, upper), _rgb_distance(rgb, lower)))


class GarmentDetails(BrushPrimitives):
    """Garment-specific drawing on top of the base figure (mixin of the figure brush)."""

    upper: tuple[float, float, float, float]
    lower: tuple[float, float, float, float]

    def _denim(self, joints: list[tuple[float, float, float]], widths: list[float]) -> None:
        """Real denim on a jeans leg painted through ``joints`` [m], ``widths`` [m] wide:
        wear over the thighs and knees, the twill's grain, ochre seams (:mod:`.denim`)."""
        right0, right1 = self.pose.right
        points = [(self.ox + (x * right0 + y * right1) * self.scale, self.oy - z * self.scale)
                  for x, y, z in joints]
        paint_denim_leg(self.canvas, points, [w * self.scale / 2 for w in widths], self.light,
                        self.pose.cam[1])

    def _shade(self, factor: float) -> tuple[float, ...]:
        return tuple(min(255.0, c * factor) for c in self.upper[:3]) + (255.0,)

    def _shirt(self, bottom: float) -> None:
        """Tucked in under a belt; a collar, and a button placket seen from the front."""
        pose, h, lift, hw = self.pose, self.pose.h, self.pose.lift, self.pose.hip_half
        belt = belt_for(self.a.upper_rgb, self.a.lower_rgb)
        self._slices([(bottom + 0.012 * h, hw + 0.066, 0.112), (bottom - 0.024 * h, hw + 0.062,
                      0.108)], colour=bgr(belt, self.light))
        collar = self._shade(1.15)
        if pose.cam[1] > 0.3:
            for side in (-1, 1):
                self._limb((side * 0.055, 0.08, 0.835 * h + lift), (side * 0.012, 0.1,
                           0.79 * h + lift), 0.03, collar)
            self._limb((0.0, 0.1, 0.79 * h + lift), (0.0, 0.1, bottom + 0.01 * h), 0.014,
                       self._shade(0.7))
        else:
            self._slices([(0.83 * h + lift, pose.shoulder_half * 0.3, 0.05),
                          (0.815 * h + lift, pose.shoulder_half * 0.35, 0.055)], colour=collar)

    def _sweater(self, bottom: float) -> None:
        """A ribbed hem band in a darker shade of the knit."""
        h, hw = self.pose.h, self.pose.hip_half
        self._slices([(bottom + 0.03 * h, hw + 0.066, 0.111), (bottom, hw + 0.064, 0.11)],
                     colour=self._shade(0.86))

    def _hoodie_front(self, bottom: float) -> None:
        """Seen from the front: the hood's rim round the neck, a kangaroo pocket, drawstrings."""
        pose, h, lift = self.pose, self.pose.h, self.pose.lift
        if pose.cam[1] <= 0.3:
            return
        self._slices([(0.89 * h + lift, 0.095, 0.0), (0.865 * h + lift, 0.14, 0.0),
                      (0.83 * h + lift, 0.155, 0.0)],
                     colour=self._shade(0.92))
        pocket = self._shade(0.8)
        self._slices([(bottom + 0.1 * h, 0.075, 0.0), (bottom + 0.02 * h, 0.1, 0.0)],
                     colour=pocket)
        string = bgr((215, 215, 210), self.light)
        for side in (-1, 1):
            self._limb((side * 0.03, 0.1, 0.815 * h + lift), (side * 0.035, 0.11,
                       0.74 * h + lift), 0.012, string)

    def _jacket(self, bottom: float) -> None:
        """Open front: a contrasting inner layer between dark lapel lines (front views)."""
        pose, h, lift = self.pose, self.pose.h, self.pose.lift
        if pose.cam[1] <= 0.35:
            return
        light = sum(self.a.upper_rgb) / 3.0 > 150
        inner = bgr((60, 62, 68) if light else (228, 228, 222), self.light)
        self._slices([(0.815 * h + lift, 0.05, 0.0), (bottom + 0.02 * h, 0.06, 0.0)],
                     colour=inner)
        lapel = self._shade(0.65)
        for side in (-1, 1):
            self._limb((side * 0.07, 0.1, 0.82 * h + lift), (side * 0.055, 0.11,
                       0.68 * h + lift), 0.018, lapel)

    def _hood(self) -> None:
        """A hood lying down round the back of the neck and over the upper back (below the
        head: a real hood lies on the shoulders, it does not hide the skull)."""
        pose, h, lift = self.pose, self.pose.h, self.pose.lift
        centre = pose.screen_x((0.0, -0.07, 0.0))
        self._slices([(0.885 * h + lift, 0.075, 0.065), (0.86 * h + lift, 0.14, 0.105),
                      (0.8 * h + lift, 0.15, 0.11), (0.76 * h + lift, 0.07, 0.06)],
                     centre=centre, colour=self._shade(0.8))
        self._slices([(0.875 * h + lift, 0.055, 0.045), (0.855 * h + lift, 0.11, 0.08),
                      (0.805 * h + lift, 0.115, 0.085), (0.775 * h + lift, 0.045, 0.04)],
                     centre=centre, colour=self._shade(0.92))
