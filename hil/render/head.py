"""Heads of the drawn figures: neck, skull, hair, ears and face.

A real head seen at 100-300 px is a skin-coloured oval under a darker cap of hair, on a neck in
the shadow of the chin, with two ears at eye level; from the front the eyes and brows are dark
spots on a lighter face, the nose casts a small shadow and the mouth is a darker line; from behind
the hair covers the skull down to the nape. The features are drawn at every scale the figure is
drawn at: below a pixel they blur into the darker eye band and mouth a real face shows at that
size.

:class:`HeadDetails` is a mixin of the figure brush (:mod:`hil.render.figure`).
"""

from __future__ import annotations

from hil.render.brush_primitives import BrushPrimitives
from hil.render.garments import bgr as _bgr

#: Scale below which a figure (under ~70 px tall) gets no rims, ears or facial features, and
#: plain round-capped limbs: they would be under a pixel [px/m].
SMALL_SCALE = 40.0
#: Skull half-extents [m]: across, front to back; and half-height as a share of the stature.
SKULL_LATERAL_M, SKULL_DEPTH_M, SKULL_HALF_HEIGHT = 0.075, 0.095, 0.066


def _mix(a: tuple[float, ...], b: tuple[float, ...], share: float) -> tuple[float, ...]:
    """``share`` of ``b`` mixed into ``a`` (BGR), opaque."""
    return tuple((1 - share) * x + share * y for x, y in zip(a[:3], b[:3], strict=True)) + (255.0,)


class HeadDetails(BrushPrimitives):
    """Neck, head, hair and face on top of the base figure (mixin of the figure brush)."""

    skin: tuple[float, float, float, float]
    hair: tuple[float, float, float, float]
    extra: tuple[float, float, float, float]
    long_hair: bool

    def _head(self) -> None:
        pose, h, lift = self.pose, self.pose.h, self.pose.lift
        shadow = _mix(self.skin, (0.0, 0.0, 0.0), 0.22)
        self._tapered([(0, 0, 0.815 * h + lift), (0, 0, 0.875 * h + lift)], [0.1, 0.085], shadow,
                      rim=0.85)
        zc = 0.925 * h + lift
        half_w = pose.half_width(SKULL_LATERAL_M, SKULL_DEPTH_M)
        half_h = SKULL_HALF_HEIGHT * h
        facing = pose.cam[1]  # 1 front, -1 back
        forward_x = pose.right[1]  # screen x of the person's forward axis
        dark_hair = _mix(self.hair, (0.0, 0.0, 0.0), 0.25)
        if facing < -0.3:  # from behind: hair down to the nape, a lighter crown
            self._ellipse(0.0, zc, half_w + 0.004, half_h + 0.002, dark_hair)
            self._ellipse(0.0, zc + 0.01, half_w * 0.8, half_h * 0.8, self.hair)
            if facing > -0.85:  # three-quarter back: the cheek and jaw at the edge of the
                # head on the face's side (a sliver, not a spot inside the hair)
                self._ellipse(forward_x * (half_w - 0.02), zc - 0.036, 0.022, 0.042, shadow)
            if not self.long_hair and self.scale >= SMALL_SCALE:
                self._ears(zc, half_w, facing, forward_x)
            return
        self._ellipse(0.0, zc + 0.006, half_w + 0.006, half_h + 0.002, dark_hair)
        self._ellipse(0.0, zc + 0.012, half_w * 0.85, half_h * 0.85, self.hair)
        if not self.long_hair and self.scale >= SMALL_SCALE:
            self._ears(zc, half_w, facing, forward_x)
        face_x = 0.03 * forward_x
        face_w = half_w * (0.62 + 0.25 * max(0.0, facing))
        self._ellipse(face_x, zc - 0.016, face_w, half_h * 0.78, _mix(self.skin, shadow, 0.5))
        self._ellipse(face_x, zc - 0.012, face_w * 0.85, half_h * 0.7, self.skin)
        if self.scale < SMALL_SCALE:
            return
        if facing > 0.25:
            self._face(face_x, zc, facing)
        elif abs(forward_x) > 0.7:  # profile: the nose and the eye socket's shadow
            self._ellipse(face_x + 0.045 * forward_x, zc - 0.02, 0.012, 0.014, self.skin)
            self._ellipse(face_x + 0.02 * forward_x, zc - 0.002, 0.01, 0.007,
                          _mix(self.skin, (40.0, 30.0, 30.0), 0.6))

    def _ears(self, zc: float, half_w: float, facing: float, forward_x: float) -> None:
        """The ears on the side of the head facing the camera: edge-on beside the skull seen
        from the front or the back, flat on it seen from the side."""
        pose = self.pose
        ear = _mix(self.skin, (0.0, 0.0, 0.0), 0.15)
        for side in (-1, 1):
            toward = side * pose.cam[0]  # the ear's outward normal . the camera direction
            if toward < -0.2:
                continue  # on the far side of the head
            x = pose.screen_x((side * (SKULL_LATERAL_M + 0.004), -0.008, 0.0))
            width = 0.007 + 0.008 * max(0.0, toward)
            self._ellipse(x * (1.0 if abs(facing) > 0.5 else 0.9), zc - 0.014, width, 0.023,
                          ear)

    def _face(self, face_x: float, zc: float, facing: float) -> None:
        """Eyes, brows, nose shadow and mouth of a face turned toward the camera."""
        eye = _mix(self.skin, _bgr((40, 30, 28), 1.0), 0.75)
        brow = _mix(self.hair, (0.0, 0.0, 0.0), 0.3)
        spread = 0.03 * facing
        for dx in (-spread, spread):
            self._ellipse(face_x + dx, zc - 0.006, 0.01, 0.0065, eye)
            self._ellipse(face_x + dx, zc + 0.012, 0.015, 0.0045, brow)
        nose = _mix(self.skin, (0.0, 0.0, 0.0), 0.2)
        self._ellipse(face_x, zc - 0.03, 0.009, 0.012, nose)
        self._ellipse(face_x, zc - 0.052, 0.02, 0.006, _bgr((150, 80, 80), self.light))

    def _long_hair(self) -> None:
        h, lift = self.pose.h, self.pose.lift
        half = self.pose.half_width(0.09, 0.08)
        # Falls from under the crown (the skull's hair gives the top its round outline, so no
        # square corners stand beside the head) down the back, the ends tapering.
        self._slices([(0.925 * h + lift, half * 0.95, 0.0), (0.8 * h + lift, half * 1.05, 0.0),
                      (0.755 * h + lift, half * 0.9, 0.0), (0.735 * h + lift, half * 0.55, 0.0)],
                     colour=self.hair)
