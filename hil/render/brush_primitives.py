"""The drawing primitives that the figure brush (:class:`hil.render.figure._Brush`) gives the
mixins which paint details on its figure (garments, head, accessories): declared once here,
implemented by the brush."""

from __future__ import annotations

from typing import Any

import numpy as np

from hil.world.state import Appearance

Point3 = tuple[float, float, float]


class BrushPrimitives:
    canvas: np.ndarray
    pose: Any
    scale: float
    ox: float  # the canvas pixel under the feet [px]
    oy: float
    light: float
    a: Appearance

    def _pt(self, point: Point3) -> tuple[int, int]:
        raise NotImplementedError

    def _limb(self, a: Point3, b: Point3, thickness_m: float, colour: tuple[float, ...]) -> None:
        raise NotImplementedError

    def _tapered(self, joints: list[Point3], widths: list[float], colour: tuple[float, ...],
                 rim: float = 0.75) -> None:
        raise NotImplementedError

    def _slices(self, levels: list[Point3], centre: float = 0.0,
                colour: tuple[float, ...] | None = None) -> None:
        raise NotImplementedError

    def _ellipse(self, centre_x: float, z: float, half_w: float, half_h: float,
                 colour: tuple[float, ...]) -> None:
        raise NotImplementedError
