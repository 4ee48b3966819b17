"""Per-frame ground truth: who is in view, where, and how much of them can be seen.

The renderer paints a person-id mask alongside the picture (person index + 1 where a person's
pixel survived everything painted after it, 0 elsewhere), so visible boxes and fractions are
pixel-exact with respect to the rendered occlusion. The visible fraction is visible pixels over
the pixels of the person's whole silhouette, so both occlusion and the image border reduce it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

Box = tuple[int, int, int, int]


@dataclass(frozen=True, slots=True)
class GroundTruthPerson:
    """One person in one frame. Boxes ``(x1, y1, x2, y2)`` [px], ``x2``/``y2`` exclusive."""

    id: int
    box: Box  # whole silhouette, clipped to the image
    visible_box: Box  # the pixels that show the person
    visible_fraction: float  # visible / whole-silhouette pixels, 0-1
    distance_m: float  # camera to the person's axis, on the floor plane [m]

    def to_dict(self) -> dict[str, object]:
        return {
            "id": self.id,
            "box": list(self.box),
            "visible_box": list(self.visible_box),
            "visible_fraction": round(self.visible_fraction, 4),
            "distance_m": round(self.distance_m, 3),
        }


@dataclass(frozen=True, slots=True)
class Placement:
    """Where a person's silhouette landed: its full box (unclipped) and pixel count."""

    index: int  # position in the snapshot's people, id-mask value - 1
    person_id: int
    box: Box  # unclipped, may extend past the image
    pixels: int  # silhouette pixels, including any outside the image
    distance_m: float
    region: Box  # the image area the sprite was pasted into (where its mask values can be)


def bounding_box(mask: np.ndarray) -> Box | None:
    """Tight box of the True pixels of a 2-D mask, or None if there are none."""
    rows = np.flatnonzero(mask.any(axis=1))
    if rows.size == 0:
        return None
    cols = np.flatnonzero(mask.any(axis=0))
    return int(cols[0]), int(rows[0]), int(cols[-1]) + 1, int(rows[-1]) + 1


def collect(id_mask: np.ndarray, placements: list[Placement]) -> list[GroundTruthPerson]:
    """Ground truth for every placed person with at least one visible pixel, nearest first."""
    height, width = id_mask.shape
    people = []
    for placement in placements:
        value = placement.index + 1
        x1, y1, x2, y2 = placement.box
        rx1, ry1, rx2, ry2 = placement.region
        region = id_mask[ry1:ry2, rx1:rx2] == value
        visible = int(np.count_nonzero(region))
        seen = bounding_box(region) if visible else None
        if seen is None:
            continue
        visible_box = (seen[0] + rx1, seen[1] + ry1, seen[2] + rx1, seen[3] + ry1)
        people.append(GroundTruthPerson(
            id=placement.person_id,
            box=(max(0, x1), max(0, y1), min(width, x2), min(height, y2)),
            visible_box=visible_box,
            visible_fraction=min(1.0, visible / max(1, placement.pixels)),
            distance_m=placement.distance_m,
        ))
    people.sort(key=lambda person: person.distance_m)
    return people
