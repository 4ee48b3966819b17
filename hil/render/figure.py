"""People as drawn figures: a jointed 2.5-D puppet painted on a small BGRA canvas.

The body is a handful of 3-D joints in the person's own frame (x to the person's right, y forward,
z up [m]): hips, knees, ankles, shoulders, elbows, wrists, neck and head. Legs and arms swing with
``gait_phase`` (amplitude grows with walking speed), and the pelvis bobs so the stance foot stays
on the floor. The joints are projected orthographically onto the plane facing the camera, so one
code path gives front, back, side and every view in between; parts are painted far-to-near along
the view direction. A per-canvas shading template (cylindrical fall-off, light from above, fabric
noise) gives the flat colours some relief. The canvas alpha channel is the person's silhouette.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from hil.render.garments import TOP_BOTTOM, GarmentDetails
from hil.render.garments import bgr as _bgr
from hil.world.state import Appearance

SHIFT = 4  # cv2 fractional bits for sub-pixel drawing
ONE = 1 << SHIFT
CANVAS_WIDTH_M = 1.0  # canvas width in the person's image plane [m]
MARGIN_M = 0.06  # canvas margin above the head and below the feet [m]
LEG_SWING_RAD = 0.36  # peak thigh swing at full walking speed
AA = cv2.LINE_AA
#: Shin thickness by lower garment [m] (bare legs 0.095). Slimmer jeans cost detector recall.
SHIN_M = {"trousers": 0.11, "jeans": 0.11}


@dataclass(frozen=True, slots=True)
class Sprite:
    """A painted person: BGRA canvas and the canvas pixel that sits on the floor under them."""

    bgra: np.ndarray  # (h, w, 4) uint8, alpha = silhouette
    foot_x: float  # [px] in the canvas
    foot_y: float


def _shading_template(rng: np.random.Generator) -> np.ndarray:
    """(192, 96, 4) uint8 multiplier: cylindrical fall-off, top light, fabric noise; alpha 255."""
    rows, cols = 192, 96
    sx = (np.arange(cols) + 0.5) / cols - 0.5  # [-0.5, 0.5] canvas widths = metres
    across = 0.74 + 0.3 * np.cos(np.clip((sx + 0.03) / 0.32, -1, 1) * math.pi / 2)
    down = np.linspace(1.05, 0.84, rows)
    shade = down[:, None] * across[None, :] * (1 + 0.04 * rng.standard_normal((rows, cols)))
    template = np.empty((rows, cols, 4), dtype=np.uint8)
    template[:, :, :3] = np.clip(shade * 230, 0, 255).astype(np.uint8)[:, :, None]
    template[:, :, 3] = 255
    return template


class FigurePainter:
    """Paints :class:`Appearance` figures; holds the shared shading template."""

    def __init__(self, rng: np.random.Generator) -> None:
        self.template = _shading_template(rng)

    @staticmethod
    def canvas_size(appearance: Appearance, scale: float) -> tuple[int, int, float, float]:
        """Full canvas ``(width, rows)`` [px] and its foot point ``(x, y)`` at ``scale`` [px/m]."""
        width = max(8, int(round(CANVAS_WIDTH_M * scale)))
        rows = max(8, int(round((appearance.height_m + 2 * MARGIN_M) * scale)))
        return width, rows, width / 2.0, rows - MARGIN_M * scale

    def paint(
        self, appearance: Appearance, toward_camera: tuple[float, float], gait_phase: float,
        speed: float, scale: float, illuminance: float,
        window: tuple[int, int, int, int] | None = None,
    ) -> Sprite:
        """Paint one person.

        Args:
            appearance: what to draw.
            toward_camera: unit vector from the person to the camera in the person's frame
                ``(right, forward)``: ``(0, 1)`` is a front view, ``(0, -1)`` a back view.
            gait_phase: [rad]; speed: walking speed [m/s] (0 = standing still).
            scale: image scale at the person's distance [px/m].
            illuminance: relative light at the person's position (~0.6-1.3).
            window: ``(x0, y0, x1, y1)`` part of the full canvas to paint [px] (people cut by
                the image border only need the part inside it); None paints all of it.
        """
        width, rows, foot_x, foot_y = self.canvas_size(appearance, scale)
        x0, y0, x1, y1 = window if window is not None else (0, 0, width, rows)
        canvas = np.zeros((y1 - y0, x1 - x0, 4), dtype=np.uint8)
        pose = _Pose(appearance, toward_camera, gait_phase, speed)
        _Brush(canvas, pose, scale, foot_x - x0, foot_y - y0, appearance, illuminance).paint()
        tr, tc = self.template.shape[:2]
        crop = self.template[
            int(y0 * tr / rows) : max(int(y0 * tr / rows) + 1, int(math.ceil(y1 * tr / rows))),
            int(x0 * tc / width) : max(int(x0 * tc / width) + 1, int(math.ceil(x1 * tc / width))),
        ]
        shade = cv2.resize(crop, (x1 - x0, y1 - y0), interpolation=cv2.INTER_LINEAR)
        cv2.multiply(canvas, shade, dst=canvas, scale=1 / 230.0)
        return Sprite(canvas, foot_x - x0, foot_y - y0)


class _Pose:
    """Joint positions (person frame, metres) for one instant of the gait."""

    def __init__(
        self, appearance: Appearance, toward_camera: tuple[float, float], phase: float,
        speed: float,
    ) -> None:
        h = appearance.height_m
        woman = appearance.attributes.presentation == "woman"
        self.h = h
        self.cam = toward_camera
        cx, cy = toward_camera
        self.right = (-cy, cx)  # screen-right axis expressed in the person frame
        self.shoulder_half = (0.165 if woman else 0.185) * appearance.build
        self.hip_half = (0.1 if woman else 0.095) * appearance.build
        amplitude = LEG_SWING_RAD * min(1.0, speed / 1.1)
        swing = amplitude * math.sin(phase)
        thigh, shin = 0.245 * h, 0.235 * h
        hip_z = 0.52 * h
        legs = []
        for side, angle, flex_sign in ((-1, swing, 1.0), (1, -swing, -1.0)):
            flex = 1.3 * amplitude * max(0.0, flex_sign * math.cos(phase))
            knee = (side * self.hip_half, thigh * math.sin(angle), -thigh * math.cos(angle))
            shin_angle = angle - flex
            ankle = (side * self.hip_half * 0.9, knee[1] + shin * math.sin(shin_angle),
                     knee[2] - shin * math.cos(shin_angle))
            legs.append((side, knee, ankle))
        # Pelvis height so the lower foot touches the floor: ankles sit 0.045 h above it.
        lowest = min(a[2] for _, _, a in legs)
        self.hip_z = 0.045 * h - lowest
        self.legs = [
            (side, (side * self.hip_half, 0.0, self.hip_z),
             (knee[0], knee[1], knee[2] + self.hip_z), (ankle[0], ankle[1], ankle[2] + self.hip_z))
            for side, knee, ankle in legs
        ]
        self.lift = self.hip_z - hip_z  # <= 0: how much the upper body drops while striding
        self.arms = []
        shoulder_z = 0.815 * h + self.lift
        for side, sign in ((-1, -1.0), (1, 1.0)):
            arm_swing = 0.9 * sign * swing
            shoulder = (side * self.shoulder_half, 0.0, shoulder_z - 0.02)
            upper, fore = 0.185 * h, 0.16 * h
            elbow = (shoulder[0] + side * 0.03, shoulder[1] + upper * math.sin(arm_swing),
                     shoulder[2] - upper * math.cos(arm_swing))
            bend = arm_swing + 0.25 + 0.4 * max(0.0, arm_swing)
            wrist = (elbow[0] + side * 0.01, elbow[1] + fore * math.sin(bend),
                     elbow[2] - fore * math.cos(bend))
            hand = (wrist[0], wrist[1] + 0.06 * math.sin(bend), wrist[2] - 0.07 * math.cos(bend))
            self.arms.append((side, shoulder, elbow, wrist, hand))

    def depth(self, point: tuple[float, float, float]) -> float:
        """How far ``point`` is toward the camera (bigger = nearer) [m]."""
        return point[0] * self.cam[0] + point[1] * self.cam[1]

    def screen_x(self, point: tuple[float, float, float]) -> float:
        return point[0] * self.right[0] + point[1] * self.right[1]

    def half_width(self, lateral: float, depth: float) -> float:
        """Screen half-width of a body slice with half-extents ``lateral`` and ``depth`` [m]."""
        return abs(self.right[0]) * lateral + abs(self.right[1]) * depth


class _Brush(GarmentDetails):
    """Turns a pose and an appearance into cv2 drawing calls on the canvas."""

    def __init__(
        self, canvas: np.ndarray, pose: _Pose, scale: float, foot_x: float, foot_y: float,
        appearance: Appearance, illuminance: float,
    ) -> None:
        self.canvas = canvas
        self.pose = pose
        self.scale = scale
        self.ox, self.oy = foot_x, foot_y
        self.a = appearance
        self.light = illuminance
        attributes = appearance.attributes
        self.skin = _bgr(appearance.skin_rgb, illuminance)
        self.upper = _bgr(appearance.upper_rgb, illuminance)
        self.lower = _bgr(appearance.lower_rgb, illuminance)
        self.shoes = _bgr(appearance.shoes_rgb, illuminance)
        self.hair = _bgr(appearance.hair_rgb, illuminance)
        self.extra = _bgr(appearance.accessory_rgb, illuminance)
        stripe = appearance.stripe_rgb
        self.stripe = None if stripe is None else _bgr(stripe, illuminance)
        self.upper_type = attributes.upper_type
        self.dress = attributes.upper_type == "dress"
        self.long_sleeves = attributes.sleeves == "long"
        self.lower_type = attributes.lower_type
        self.accessories = attributes.accessories or frozenset()
        self.long_hair = attributes.hair_length == "long"

    # -- primitives ---------------------------------------------------------------------------
    def _pt(self, point: tuple[float, float, float]) -> tuple[int, int]:
        x = self.ox + self.pose.screen_x(point) * self.scale
        y = self.oy - point[2] * self.scale
        return int(x * ONE), int(y * ONE)

    def _limb(self, a: tuple[float, float, float], b: tuple[float, float, float],
              thickness_m: float, colour: tuple[float, ...]) -> None:
        pa, pb = self._pt(a), self._pt(b)
        thick = max(1, int(round(thickness_m * self.scale)))
        dark = tuple(c * 0.8 for c in colour[:3]) + (255.0,)
        cv2.line(self.canvas, pa, pb, dark, thick, AA, SHIFT)
        if thick >= 6:
            cv2.line(self.canvas, pa, pb, colour, max(1, int(thick * 0.72)), AA, SHIFT)

    def _slices(self, levels: list[tuple[float, float, float]], centre: float = 0.0,
                colour: tuple[float, ...] | None = None) -> None:
        """Fill a body outline given ``(z, lateral half, depth half)`` slices top to bottom."""
        left, right = [], []
        for z, lateral, depth in levels:
            half = self.pose.half_width(lateral, depth)
            y = self.oy - z * self.scale
            left.append(((self.ox + (centre - half) * self.scale) * ONE, y * ONE))
            right.append(((self.ox + (centre + half) * self.scale) * ONE, y * ONE))
        polygon = np.array(left + right[::-1], dtype=np.int32)
        cv2.fillPoly(self.canvas, [polygon], colour, AA, SHIFT)

    def _ellipse(self, centre_x: float, z: float, half_w: float, half_h: float,
                 colour: tuple[float, ...]) -> None:
        centre = (int((self.ox + centre_x * self.scale) * ONE),
                  int((self.oy - z * self.scale) * ONE))
        axes = (max(1, int(half_w * self.scale * ONE)), max(1, int(half_h * self.scale * ONE)))
        cv2.ellipse(self.canvas, centre, axes, 0, 0, 360, colour, -1, AA, SHIFT)

    # -- body ---------------------------------------------------------------------------------
    def paint(self) -> None:
        pose = self.pose
        parts: list[tuple[float, int, object]] = []
        for order, (_, hip, knee, ankle) in enumerate(pose.legs):
            parts.append((pose.depth(knee) - 0.05, order,
                          lambda h=hip, k=knee, a=ankle: self._leg(h, k, a)))
        for order, (_, shoulder, elbow, wrist, hand) in enumerate(pose.arms):
            joints = (shoulder, elbow, wrist, hand)
            parts.append((pose.depth(elbow), 10 + order,
                          lambda j=joints: self._arm(*j)))
        parts.append((0.0, 20, self._torso))
        parts.append((0.02, 21, self._head))
        if self.long_hair:
            parts.append((-0.08 * pose.cam[1], 22, self._long_hair))
        if self.upper_type == "hoodie":  # behind the neck: seen beside it, over it from behind
            parts.append((-0.09 * pose.cam[1], 25, self._hood))
        if "backpack" in self.accessories:
            parts.append((-0.2 * pose.cam[1], 23, self._backpack))
        if "handbag" in self.accessories:
            parts.append((pose.depth((-(pose.shoulder_half + 0.06), 0.0, 0.0)), 24, self._handbag))
        for _, _, draw in sorted(parts, key=lambda part: (part[0], part[1])):
            draw()  # type: ignore[operator]
        if "hat" in self.accessories:
            self._hat()

    def _leg(self, hip: tuple[float, float, float], knee: tuple[float, float, float],
             ankle: tuple[float, float, float]) -> None:
        h = self.pose.h
        covered = self.lower_type in ("trousers", "jeans")
        leg_colour = self.lower if covered else self.skin
        self._limb(hip, knee, 0.145, leg_colour)
        shin = SHIN_M.get(self.lower_type or "", 0.095)
        self._limb(knee, ankle, shin, leg_colour)
        if self.lower_type == "jeans":
            self._denim_fade(hip, knee, ankle)
        if self.lower_type == "shorts":
            mid = tuple(hip[i] + 0.55 * (knee[i] - hip[i]) for i in range(3))
            self._limb(hip, mid, 0.16, self.lower)  # type: ignore[arg-type]
        sole = ankle[2] - 0.045 * h
        heel = (ankle[0], ankle[1] - 0.05, sole + 0.035)
        toe = (ankle[0], ankle[1] + 0.17, sole + 0.03)
        self._limb(heel, toe, 0.075, self.shoes)
        sole_x = self.pose.screen_x((ankle[0], ankle[1] + 0.05, 0.0))
        self._ellipse(sole_x, sole + 0.025, self.pose.half_width(0.045, 0.11), 0.025, self.shoes)

    def _arm(self, shoulder: tuple[float, float, float], elbow: tuple[float, float, float],
             wrist: tuple[float, float, float], hand: tuple[float, float, float]) -> None:
        sleeve = self.upper if not self.dress else self.skin
        self._limb(shoulder, elbow, 0.1, sleeve)
        covered = self.long_sleeves and not self.dress
        self._limb(elbow, wrist, 0.085, self.upper if covered else self.skin)
        if not self.long_sleeves:
            mid = tuple(shoulder[i] + 0.55 * (elbow[i] - shoulder[i]) for i in range(3))
            self._limb(shoulder, mid, 0.11, self.upper)  # type: ignore[arg-type]
        self._limb(wrist, hand, 0.075, self.skin)

    def _torso(self) -> None:
        pose, h, lift = self.pose, self.pose.h, self.pose.lift
        sw, hw = pose.shoulder_half, pose.hip_half
        woman = self.a.attributes.presentation == "woman"
        bottom = TOP_BOTTOM.get(self.upper_type or "", 0.5) * h
        # Pelvis in the lower garment (dress: in the dress colour) joins legs to torso.
        pelvis = self.upper if self.dress else self.lower
        self._slices([(0.56 * h + lift, hw + 0.06, 0.1), (0.45 * h + lift, hw + 0.055, 0.085),
                      (0.42 * h + lift, hw * 0.4, 0.06)], colour=pelvis)
        levels = [
            (0.83 * h + lift, sw * 0.55, 0.07), (0.815 * h + lift, sw + 0.015, 0.1),
            (0.72 * h + lift, sw * 0.95, 0.12),
            (0.62 * h + lift, sw * (0.72 if woman else 0.8), 0.1),
            (bottom + lift, hw + 0.065, 0.11),
        ]
        self._slices(levels, colour=self.upper)
        if self.stripe is not None:
            self._stripes(levels)
        if self.dress or self.lower_type == "skirt":
            colour = self.upper if self.dress else self.lower
            self._slices([(0.53 * h + lift, hw + 0.06, 0.11), (0.3 * h + lift, hw + 0.13, 0.16)],
                         colour=colour)
        details = {"shirt": self._shirt, "sweater": self._sweater, "hoodie": self._hoodie_front,
                   "jacket": self._jacket}.get(self.upper_type or "")
        if details is not None:  # after a skirt: a shirt's belt sits on the skirt's waistband
            details(bottom + lift)

    def _stripes(self, levels: list[tuple[float, float, float]]) -> None:
        h = self.pose.h
        top, bottom = levels[1][0], levels[-1][0]
        heights = [lv[0] for lv in levels[::-1]]
        laterals = [lv[1] for lv in levels[::-1]]
        depths = [lv[2] for lv in levels[::-1]]
        z = top - 0.03 * h
        while z - 0.02 * h > bottom:
            lat = float(np.interp(z, heights, laterals))
            dep = float(np.interp(z, heights, depths))
            self._slices([(z, lat, dep), (z - 0.018 * h, lat, dep)], colour=self.stripe)
            z -= 0.045 * h

    def _head(self) -> None:
        pose, h, lift = self.pose, self.pose.h, self.pose.lift
        self._limb((0, 0, 0.82 * h + lift), (0, 0, 0.88 * h + lift), 0.095, self.skin)
        zc = 0.925 * h + lift
        half_w = pose.half_width(0.078, 0.095)
        half_h = 0.068 * h
        facing = pose.cam[1]  # 1 front, -1 back
        forward_x = pose.right[1]  # screen x of the person's forward axis
        if facing < -0.3:
            self._ellipse(0.0, zc, half_w + 0.006, half_h + 0.004, self.hair)
            return
        self._ellipse(0.0, zc + 0.004, half_w + 0.006, half_h + 0.004, self.hair)
        face_x = 0.028 * forward_x
        face_w = half_w * (0.62 + 0.25 * max(0.0, facing))
        self._ellipse(face_x, zc - 0.018, face_w, half_h * 0.8, self.skin)
        if facing > 0.5 and self.scale > 90:
            eye = _bgr((45, 35, 30), 1.0)
            brow = tuple(c * 0.8 for c in self.hair[:3]) + (255.0,)
            for dx in (-0.028, 0.028):
                self._ellipse(face_x + dx, zc - 0.005, 0.009, 0.006, eye)
                self._ellipse(face_x + dx, zc + 0.012, 0.014, 0.004, brow)
            nose = tuple(c * 0.85 for c in self.skin[:3]) + (255.0,)
            self._ellipse(face_x, zc - 0.028, 0.008, 0.012, nose)
            self._ellipse(face_x, zc - 0.05, 0.02, 0.006, _bgr((150, 80, 80), self.light))

    def _long_hair(self) -> None:
        h, lift = self.pose.h, self.pose.lift
        half = self.pose.half_width(0.09, 0.08)
        self._slices([(0.95 * h + lift, half * 0.95, 0.0), (0.8 * h + lift, half * 1.05, 0.0),
                      (0.74 * h + lift, half * 0.85, 0.0)], colour=self.hair)

    def _backpack(self) -> None:
        pose, h, lift = self.pose, self.pose.h, self.pose.lift
        centre = pose.screen_x((0.0, -0.19, 0.0))
        self._slices([(0.79 * h + lift, 0.11, 0.08), (0.77 * h + lift, 0.13, 0.09),
                      (0.57 * h + lift, 0.135, 0.1)], centre=centre, colour=self.extra)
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
