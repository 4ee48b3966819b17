"""Things the drawn figures carry or wear over their clothes: backpack, handbag, hat.

:class:`AccessoryDetails` is a mixin of the figure brush (:mod:`hil.render.figure`): it draws
with the brush's primitives on the brush's canvas.
"""

from __future__ import annotations

from hil.render.brush_primitives import BrushPrimitives


class AccessoryDetails(BrushPrimitives):
    """Backpack, handbag and hat on top of the base figure (mixin of the figure brush)."""

    extra: tuple[float, float, float, float]

    def _backpack(self) -> None:
        pose, h, lift = self.pose, self.pose.h, self.pose.lift
        centre = pose.screen_x((0.0, -0.19, 0.0))
        # A rounded top and bottom, as a filled bag has.
        self._slices([(0.795 * h + lift, 0.07, 0.05), (0.785 * h + lift, 0.11, 0.08),
                      (0.765 * h + lift, 0.13, 0.09), (0.585 * h + lift, 0.135, 0.1),
                      (0.565 * h + lift, 0.115, 0.085)], centre=centre, colour=self.extra)
        if pose.cam[1] < -0.3:  # seen from behind: straps over the shoulders, a front pocket
            for side in (-1, 1):
                top = (side * pose.shoulder_half * 0.55, -0.05, 0.815 * h + lift)
                end = (side * pose.shoulder_half * 0.6, -0.15, 0.76 * h + lift)
                self._limb(top, end, 0.04, self.extra)
            pocket = tuple(c * 0.75 for c in self.extra[:3]) + (255.0,)
            self._slices([(0.66 * h + lift, 0.09, 0.07), (0.59 * h + lift, 0.095, 0.07)],
                         centre=centre, colour=pocket)
        if pose.cam[1] > 0.2:
            for side in (-1, 1):
                top = (side * pose.shoulder_half * 0.6, 0.1, 0.81 * h + lift)
                end = (side * pose.shoulder_half * 0.7, 0.12, 0.64 * h + lift)
                self._limb(top, end, 0.035, self.extra)

    def _handbag(self) -> None:
        pose, h, lift = self.pose, self.pose.h, self.pose.lift
        x = -(pose.shoulder_half + 0.06)
        self._limb((x * 0.7, 0.0, 0.81 * h + lift), (x, 0.02, 0.5 * h + lift), 0.02, self.extra)
        centre = pose.screen_x((x, 0.02, 0.0))
        self._slices([(0.5 * h + lift, 0.05, 0.13), (0.38 * h + lift, 0.06, 0.15)],
                     centre=centre, colour=self.extra)

    def _hat(self) -> None:
        h, lift = self.pose.h, self.pose.lift
        half_w = self.pose.half_width(0.085, 0.1)
        self._ellipse(0.0, 0.975 * h + lift, half_w, 0.04 * h, self.extra)
        self._ellipse(0.0, 0.955 * h + lift, half_w * 1.35, 0.01 * h, self.extra)
