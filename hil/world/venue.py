"""The venue: a closed conference hall, its standard obstacle layout and ceiling lights.

The standard layout is fixed (not drawn per seed) so that scenario validation, e.g. "a robot
placed inside a booth", does not depend on the seed. Positions scale with the venue size; for the
default 25 m x 25 m hall they are: four pillars on a 8.3 m grid, booths along the north and south
walls and in the east/west aisles, and a few tables in the open middle.
"""

from __future__ import annotations

import math

import numpy as np

from hil.world.state import RGB, Light, Obstacle

DEFAULT_HEIGHT: dict[str, float] = {"booth": 2.2, "table": 0.75, "pillar": 3.5}
COLOR_OF: dict[str, RGB] = {
    "booth": (70, 110, 165), "table": (150, 120, 90), "pillar": (170, 170, 165)}
BOOTH_COLORS: tuple[RGB, ...] = ((70, 110, 165), (180, 70, 60), (225, 225, 220), (90, 140, 90))

# (kind, x, y, size_x, size_y) as fractions of a 25 m hall: x, y scale with width/depth.
_STANDARD: tuple[tuple[str, float, float, float, float], ...] = (
    ("pillar", 8.3, 8.3, 0.6, 0.6),
    ("pillar", 16.7, 8.3, 0.6, 0.6),
    ("pillar", 8.3, 16.7, 0.6, 0.6),
    ("pillar", 16.7, 16.7, 0.6, 0.6),
    ("booth", 4.5, 23.5, 3.0, 2.0),
    ("booth", 12.5, 23.5, 3.0, 2.0),
    ("booth", 20.5, 23.5, 3.0, 2.0),
    ("booth", 4.5, 1.5, 3.0, 2.0),
    ("booth", 20.5, 1.5, 3.0, 2.0),
    ("booth", 1.5, 12.5, 2.0, 3.0),
    ("booth", 23.5, 12.5, 2.0, 3.0),
    ("table", 12.5, 12.5, 1.8, 0.9),
    ("table", 5.0, 7.0, 1.6, 0.8),
    ("table", 20.0, 18.0, 1.6, 0.8),
)


def make_obstacle(
    kind: str, x: float, y: float, size_x: float, size_y: float, height: float | None = None,
    rgb: RGB | None = None,
) -> Obstacle:
    """An obstacle record; pillars are cylinders of diameter ``size_x``."""
    if kind == "pillar":
        size_y = size_x
    return Obstacle(
        kind=kind, x=x, y=y, size_x=size_x, size_y=size_y,
        height=DEFAULT_HEIGHT[kind] if height is None else height,
        rgb=COLOR_OF[kind] if rgb is None else rgb,
    )


def standard_layout(width: float = 25.0, depth: float = 25.0) -> tuple[Obstacle, ...]:
    """The conference-hall obstacle layout, scaled to the venue size."""
    sx, sy = width / 25.0, depth / 25.0
    out = []
    booth = 0
    for kind, x, y, size_x, size_y in _STANDARD:
        rgb = None
        if kind == "booth":
            rgb = BOOTH_COLORS[booth % len(BOOTH_COLORS)]
            booth += 1
        out.append(make_obstacle(kind, x * sx, y * sy, size_x, size_y, rgb=rgb))
    return tuple(out)


def make_lights(width: float, depth: float, spacing: float, spread: float,
                rng: np.random.Generator) -> tuple[Light, ...]:
    """A grid of ceiling lights with intensities ``1 +- spread`` drawn from ``rng``."""
    nx, ny = max(1, round(width / spacing)), max(1, round(depth / spacing))
    xs = (np.arange(nx) + 0.5) * width / nx
    ys = (np.arange(ny) + 0.5) * depth / ny
    intensity = 1.0 + rng.uniform(-spread, spread, size=(ny, nx))
    return tuple(
        Light(x=float(x), y=float(y), intensity=float(intensity[j, i]))
        for j, y in enumerate(ys) for i, x in enumerate(xs)
    )


def obstacle_distance(x: float, y: float, obstacle: Obstacle) -> float:
    """Distance from a point to an obstacle's outline [m]; negative inside."""
    if obstacle.is_cylinder:
        return math.hypot(x - obstacle.x, y - obstacle.y) - obstacle.size_x / 2
    dx = abs(x - obstacle.x) - obstacle.size_x / 2
    dy = abs(y - obstacle.y) - obstacle.size_y / 2
    outside = math.hypot(max(dx, 0.0), max(dy, 0.0))
    return outside if outside > 0 else max(dx, dy)


def placement_problem(x: float, y: float, radius: float, width: float, depth: float,
                      obstacles: tuple[Obstacle, ...]) -> str | None:
    """Why a disc of ``radius`` at (x, y) cannot stand there, or None when it can."""
    if not (radius <= x <= width - radius and radius <= y <= depth - radius):
        return f"is inside or beyond a wall (venue is {width} x {depth} m)"
    for obstacle in obstacles:
        if obstacle_distance(x, y, obstacle) < radius:
            return f"is inside the {obstacle.kind} at ({obstacle.x:.2f}, {obstacle.y:.2f})"
    return None
