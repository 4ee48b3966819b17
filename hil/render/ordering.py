"""Painter's order for things standing on the floor, seen from one camera.

Everything the renderer draws (people, obstacles, robots) is a vertical prism over a convex floor
footprint. For disjoint convex footprints seen from one point, "A hides part of B" is acyclic, and
it can be decided on any ray the two share: whichever footprint that ray enters first is in front.
So the order is a topological sort over the pairs whose angular intervals overlap, with ties
broken far-to-near. Distance-to-centre sorting alone is wrong for long booths: a person beside
the far end of a booth is nearer than the booth's centre yet behind nothing.

Pure: standard library and numpy.
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass, field

import numpy as np


@dataclass(slots=True)
class Footprint:
    """A convex floor polygon (N, 2) [m] in camera-relative coordinates (depth, left)."""

    polygon: np.ndarray
    low: float = field(init=False)  # angular interval, radians left of the optical axis
    high: float = field(init=False)
    distance: float = field(init=False)  # to the centroid [m]
    #: ``polygon`` as Python floats: :func:`ray_entry`'s loop runs 4x faster on them than on
    #: numpy scalars (the same double arithmetic).
    vertices: list[list[float]] = field(init=False)

    def __post_init__(self) -> None:
        self.vertices = self.polygon.tolist()
        angles = np.arctan2(self.polygon[:, 1], self.polygon[:, 0])
        self.low, self.high = float(angles.min()), float(angles.max())
        centre = self.polygon.mean(axis=0)
        self.distance = float(math.hypot(centre[0], centre[1]))


def ray_entry(polygon: np.ndarray | list[list[float]], angle: float) -> float:
    """Distance [m] along the ray from the origin at ``angle`` to where it enters ``polygon``
    (N, 2), an array or its ``tolist()``.

    Returns ``inf`` when the ray misses.
    """
    points = polygon.tolist() if isinstance(polygon, np.ndarray) else polygon
    dx, dy = math.cos(angle), math.sin(angle)
    best = math.inf
    count = len(points)
    for i in range(count):
        ax, ay = points[i]
        bx, by = points[(i + 1) % count]
        ex, ey = bx - ax, by - ay
        denom = dx * ey - dy * ex
        if abs(denom) < 1e-12:
            continue
        t = (ax * ey - ay * ex) / denom  # along the ray
        s = (ax * dy - ay * dx) / denom  # along the edge
        if t > 0 and -1e-9 <= s <= 1 + 1e-9 and t < best:
            best = t
    return best


def in_front(a: Footprint, b: Footprint) -> bool | None:
    """Whether ``a`` hides part of ``b`` (True), ``b`` hides part of ``a`` (False), or neither."""
    low, high = max(a.low, b.low), min(a.high, b.high)
    if low >= high:
        return None
    angle = (low + high) / 2
    ta, tb = ray_entry(a.vertices, angle), ray_entry(b.vertices, angle)
    if math.isinf(ta) and math.isinf(tb):
        return a.distance < b.distance
    return bool(ta < tb)


def paint_order(footprints: list[Footprint], exact: list[bool]) -> list[int]:
    """Indices of ``footprints`` in drawing order (far first, occluders after what they hide).

    Args:
        footprints: one per drawable thing.
        exact: per footprint, whether its pairs need the ray test (large obstacles). Pairs of
            small round things (people, robots) are ordered by centre distance, which is exact for
            equal circles and close enough for a person next to a robot.
    """
    count = len(footprints)
    successors: list[list[int]] = [[] for _ in range(count)]
    indegree = [0] * count
    order = sorted(range(count), key=lambda i: footprints[i].low)
    for position, i in enumerate(order):
        fi = footprints[i]
        for j in order[position + 1 :]:
            fj = footprints[j]
            if fj.low >= fi.high:
                break
            if exact[i] or exact[j]:
                front = in_front(fi, fj)
                if front is None:
                    continue
            else:
                front = fi.distance < fj.distance
            near, far = (i, j) if front else (j, i)
            successors[far].append(near)
            indegree[near] += 1
    ready = [(-footprints[i].distance, i) for i in range(count) if indegree[i] == 0]
    heapq.heapify(ready)
    result: list[int] = []
    while ready:
        _, i = heapq.heappop(ready)
        result.append(i)
        for j in successors[i]:
            indegree[j] -= 1
            if indegree[j] == 0:
                heapq.heappush(ready, (-footprints[j].distance, j))
    if len(result) < count:  # a cycle (touching footprints): fall back to distance for the rest
        done = set(result)
        rest = sorted((i for i in range(count) if i not in done),
                      key=lambda i: -footprints[i].distance)
        result.extend(rest)
    return result
