"""People as drawn figures: a jointed 2.5-D puppet painted on a small BGRA canvas.

The body is a handful of 3-D joints in the person's own frame (x to the person's right, y forward,
z up [m]): hips, knees, ankles, shoulders, elbows, wrists, neck and head. Legs and arms swing with
``gait_phase`` (amplitude grows with walking speed), and the pelvis bobs so the stance foot stays
on the floor. The joints are projected orthographically onto the plane facing the camera, so one
code path gives front, back, side and every view in between; parts are painted far-to-near along
the view direction. Limbs are tapered (thigh to knee to calf to ankle, upper arm to wrist, a hand
at the end) and every limb and the torso has a darker rim where its surface turns away from the
light, so parts of one colour stay apart as on a real body; the shoulders slope from the neck to
the deltoids. Heads (neck, skull, hair, ears, face) are :mod:`hil.render.head`, garment details
:mod:`hil.render.garments`, carried things :mod:`hil.render.accessories`. A per-canvas shading
template (cylindrical fall-off, light from above, fabric noise) adds relief. The canvas alpha
channel is the person's silhouette.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from hil.render.accessories import AccessoryDetails
from hil.render.garments import TOP_BOTTOM, GarmentDetails
from hil.render.garments import bgr as _bgr
from hil.render.head import SMALL_SCALE, HeadDetails
from hil.world.state import Appearance

SHIFT = 4  # cv2 fractional bits for sub-pixel drawing
ONE = 1 << SHIFT
CANVAS_WIDTH_M = 1.0  # canvas width in the person's image plane [m]
MARGIN_M = 0.06  # canvas margin above the head and below the feet [m]
LEG_SWING_RAD = 0.36  # peak thigh swing at full walking speed
AA = cv2.LINE_AA
#: Leg widths [m] at the hip, knee, calf and ankle: bare, or by lower garment (slimmer jeans
#: cost detector recall).
LEG_M = {"bare": (0.15, 0.1, 0.12, 0.065), "trousers": (0.165, 0.125, 0.125, 0.11),
         "jeans": (0.16, 0.12, 0.12, 0.11)}
RIM = 0.55  # brightness of a limb's or the torso's edge: surfaces turn away from the light there
INNER = 0.72  # share of a part's width lit like its middle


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
            # Relaxed arms hang a little out: elbows clear of the waist, hands beside the thighs.
            elbow = (shoulder[0] + side * 0.04, shoulder[1] + upper * math.sin(arm_swing),
                     shoulder[2] - upper * math.cos(arm_swing))
            bend = arm_swing + 0.25 + 0.4 * max(0.0, arm_swing)
            wrist = (elbow[0] + side * 0.015, elbow[1] + fore * math.sin(bend),
                     elbow[2] - fore * math.cos(bend))
            hand = (wrist[0], wrist[1] + 0.06 * math.sin(bend), wrist[2] - 0.07 * math.cos(bend))
            self.arms.append((side, shoulder, elbow, wrist, hand))

    def depth(self, point: tuple[float, float, float]) -> float:
        """How far ``point`` is toward the camera (bigger = nearer) [m]."""
        return point[0] * self.cam[0] + point[1] * self.cam[1]

    def screen_x(self, point: tuple[float, float, float]) -> float:
        return point[0] * self.right[0] + point[1] * self.right[1]

    def half_width(self, lateral: float, depth: float) -> float:
        """Screen half-width of a body slice with half-extents ``lateral`` and ``depth`` [m].

        Bodies and heads are round in cross-section, so a slice is an ellipse: seen at an angle
        it is narrower than the box of its two half-extents (a torso seen three-quarter on
        leaves its arms beside it instead of in front of it).
        """
        return math.hypot(self.right[0] * lateral, self.right[1] * depth)


class _Brush(GarmentDetails, HeadDetails, AccessoryDetails):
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

    def _capsule(self, a: tuple[float, float], b: tuple[float, float],
                 layers: tuple[tuple[float, float, tuple[float, ...]], ...],
                 end_disc: bool) -> None:
        """For each layer ``(ra, rb, colour)`` in turn, fill the hull of discs of radii
        ``ra``/``rb`` at ``a``/``b`` [px]: the disc at ``a``, the one at ``b`` only if
        ``end_disc`` (a following segment draws it). The layers share the segment's direction."""
        dx, dy = b[0] - a[0], b[1] - a[1]
        length = math.hypot(dx, dy)
        nx, ny = (-dy / length * ONE, dx / length * ONE) if length > 1e-6 else (0.0, 0.0)
        ax, ay, bx, by = a[0] * ONE, a[1] * ONE, b[0] * ONE, b[1] * ONE
        start, end = (int(ax), int(ay)), (int(bx), int(by))
        for ra, rb, colour in layers:
            if length > 1e-6:
                quad = np.array(((ax + nx * ra, ay + ny * ra), (bx + nx * rb, by + ny * rb),
                                 (bx - nx * rb, by - ny * rb), (ax - nx * ra, ay - ny * ra)),
                                np.int32)
                cv2.fillConvexPoly(self.canvas, quad, colour, AA, SHIFT)
            for centre, radius in ((start, int(ra * ONE)), (end, int(rb * ONE)))[:1 + end_disc]:
                cv2.circle(self.canvas, centre, max(radius, ONE // 2), colour, -1, AA, SHIFT)

    def _tapered(self, joints: list[tuple[float, float, float]], widths: list[float],
                 colour: tuple[float, ...], rim: float = RIM) -> None:
        """A round limb through ``joints`` [m], ``widths`` [m] wide at each: its edges at
        ``rim`` of ``colour``, the middle :data:`INNER` of it at ``colour``, segment by segment
        (a joint shows as the faint seam a knee or an elbow makes)."""
        right0, right1 = self.pose.right
        points = [(self.ox + (x * right0 + y * right1) * self.scale, self.oy - z * self.scale)
                  for x, y, z in joints]
        if min(widths) * self.scale / 2 * (1 - INNER) < 0.5:
            # Too thin for a visible rim: round-capped lines, each as wide as its segment's
            # middle, in the limb's mean brightness.
            shade = rim + INNER * (1 - rim)  # the limb's mean brightness
            flat = (colour[0] * shade, colour[1] * shade, colour[2] * shade, 255.0)
            for k in range(len(points) - 1):
                thick = max(1, int(round((widths[k] + widths[k + 1]) / 2 * self.scale)))
                a = (int(points[k][0] * ONE), int(points[k][1] * ONE))
                b = (int(points[k + 1][0] * ONE), int(points[k + 1][1] * ONE))
                cv2.line(self.canvas, a, b, flat, thick, AA, SHIFT)
            return
        radii = [w * self.scale / 2 for w in widths]
        dark = (colour[0] * rim, colour[1] * rim, colour[2] * rim, 255.0)
        last = len(points) - 2
        for k in range(last + 1):
            a, b, ra, rb = points[k], points[k + 1], radii[k], radii[k + 1]
            self._capsule(a, b, ((ra, rb, dark), (ra * INNER, rb * INNER, colour)), k == last)

    def _body(self, levels: list[tuple[float, float, float]],
              colour: tuple[float, ...]) -> None:
        """A body outline (as :meth:`_slices`) with a darker rim where it turns away."""
        if self.scale < SMALL_SCALE:  # the rim would be under a pixel
            self._slices(levels, colour=colour)
            return
        self._slices(levels, colour=tuple(c * RIM for c in colour[:3]) + (255.0,))
        self._slices([(z, lat * 0.84, dep * 0.84) for z, lat, dep in levels], colour=colour)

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
            # Legs go under the pelvis and the torso, which hide the tops of the thighs (a
            # thigh's round end would stand out over the waist), the nearer leg over the other.
            parts.append((-1.0 + 0.01 * pose.depth(knee), order,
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
        top, at_knee, calf_w, at_ankle = LEG_M[self.lower_type if covered else "bare"]  # type: ignore[index]
        calf = tuple(knee[i] + 0.3 * (ankle[i] - knee[i]) for i in range(3))
        joints, widths = [hip, knee, calf, ankle], [top, at_knee, calf_w, at_ankle]
        self._tapered(joints, widths, leg_colour)  # type: ignore[arg-type]
        if self.lower_type == "jeans":
            self._denim(joints, widths)  # type: ignore[arg-type]
        if self.lower_type == "shorts":
            mid = tuple(hip[i] + 0.55 * (knee[i] - hip[i]) for i in range(3))
            self._tapered([hip, mid], [0.17, 0.15], self.lower)  # type: ignore[list-item]
        sole = ankle[2] - 0.045 * h
        heel = (ankle[0], ankle[1] - 0.05, sole + 0.035)
        toe = (ankle[0], ankle[1] + 0.17, sole + 0.03)
        self._tapered([heel, toe], [0.08, 0.07], self.shoes, rim=0.7)
        sole_x = self.pose.screen_x((ankle[0], ankle[1] + 0.05, 0.0))
        self._ellipse(sole_x, sole + 0.025, self.pose.half_width(0.045, 0.11), 0.025, self.shoes)

    def _arm(self, shoulder: tuple[float, float, float], elbow: tuple[float, float, float],
             wrist: tuple[float, float, float], hand: tuple[float, float, float]) -> None:
        # A dress has sleeves like any top (the world gives dresses long or short ones).
        if self.long_sleeves:
            self._tapered([shoulder, elbow, wrist], [0.11, 0.09, 0.075], self.upper)
            self._tapered([wrist, hand], [0.06, 0.05], self.skin, rim=0.85)
            return
        self._tapered([shoulder, elbow, wrist, hand], [0.1, 0.08, 0.055, 0.06], self.skin)
        # A short sleeve over the upper arm.
        mid = tuple(shoulder[i] + 0.55 * (elbow[i] - shoulder[i]) for i in range(3))
        self._tapered([shoulder, mid], [0.12, 0.11], self.upper)  # type: ignore[list-item]

    def _torso(self) -> None:
        pose, h, lift = self.pose, self.pose.h, self.pose.lift
        sw, hw = pose.shoulder_half, pose.hip_half
        woman = self.a.attributes.presentation == "woman"
        bottom = TOP_BOTTOM.get(self.upper_type or "", 0.5) * h
        # Pelvis in the lower garment (dress: in the dress colour) joins legs to torso.
        pelvis = self.upper if self.dress else self.lower
        self._body([(0.56 * h + lift, hw + 0.06, 0.1), (0.45 * h + lift, hw + 0.055, 0.085),
                    (0.42 * h + lift, hw * 0.4, 0.06)], pelvis)
        # Neck base, the shoulders sloping down to the deltoids, chest, waist, hips.
        levels = [
            (0.845 * h + lift, 0.06, 0.06), (0.83 * h + lift, sw * 0.62, 0.08),
            (0.805 * h + lift, sw + 0.01, 0.1), (0.77 * h + lift, sw + 0.015, 0.115),
            (0.72 * h + lift, sw * 0.95, 0.12),
            (0.62 * h + lift, sw * (0.72 if woman else 0.8), 0.1),
            (bottom + lift, hw + 0.065, 0.11),
        ]
        self._body(levels, self.upper)
        if self.stripe is not None:
            self._stripes(levels)
        if self.dress or self.lower_type == "skirt":
            colour = self.upper if self.dress else self.lower
            self._body([(0.53 * h + lift, hw + 0.06, 0.11), (0.3 * h + lift, hw + 0.13, 0.16)],
                       colour)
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
