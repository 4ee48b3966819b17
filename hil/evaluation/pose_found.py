"""How often the robot's pose model finds a person on the renderer's people.

The describer's pose path (``[describer] pose = "blazepose"``) says nothing about a crop on which
BlazePose finds no pose, so the renderer's people must look human enough to such a model
(issue 12, item 5). This renders every robot's view of a scenario's world (the same sweep as
``tdsp eval describer --set hil``), crops the people that ground truth shows tall and visible
enough, runs the pose model on each crop exactly as the describer does (``PoseModel.estimate``
on the crop) and counts the crops that get a pose. Misses are broken down by what the ground
truth knows of the crop (view, border, occlusion, height), which the robot never sees.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from hil.evaluation.describer import CropView
from robot_runtime.ports import PoseModel

HEIGHT_BINS_PX = (100, 140, 200, 300)


def view_name(view_rad: float) -> str:
    """``front`` / ``back`` / ``side`` / ``3/4 front`` / ``3/4 back`` of the camera direction."""
    angle = abs(view_rad)
    if angle < math.pi / 8:
        return "front"
    if angle < 3 * math.pi / 8:
        return "3/4 front"
    if angle < 5 * math.pi / 8:
        return "side"
    if angle < 7 * math.pi / 8:
        return "3/4 back"
    return "back"


def height_bin(height_px: int) -> str:
    low = max((b for b in HEIGHT_BINS_PX if b <= height_px), default=0)
    higher = [b for b in HEIGHT_BINS_PX if b > height_px]
    return f"{low}-{higher[0]} px" if higher else f">= {low} px"


@dataclass
class PoseFound:
    """Crops with and without a pose, overall and per ground-truth condition."""

    found: int = 0
    total: int = 0
    by_condition: dict[str, Counter[str]] = field(default_factory=dict)
    missed: list[tuple[CropView, float]] = field(default_factory=list)

    def add(self, view: CropView, found: bool, score: float) -> None:
        self.total += 1
        self.found += found
        conditions = {
            "view": view_name(view.view_rad),
            "height": height_bin(view.height_px),
            "border": "at the image border" if view.at_border else "inside the image",
            "occlusion": "occluded" if view.visible_fraction < 0.95 else "unoccluded",
            "motion": "walking" if view.speed > 0.05 else "standing",
        }
        for kind, value in conditions.items():
            counts = self.by_condition.setdefault(kind, Counter())
            counts[f"{value}|total"] += 1
            counts[f"{value}|found"] += found
        if not found:
            self.missed.append((view, score))

    @property
    def rate(self) -> float:
        return self.found / self.total if self.total else 0.0

    def table(self) -> str:
        lines = [f"pose found on {self.found} / {self.total} crops ({100 * self.rate:.1f} %)"]
        for kind, counts in self.by_condition.items():
            values = sorted({key.split("|")[0] for key in counts})
            cells = [f"{v} {counts[v + '|found']}/{counts[v + '|total']}" for v in values]
            lines.append(f"  {kind:<10} " + ", ".join(cells))
        return "\n".join(lines)


def measure(pose_model: PoseModel, views: Iterable[tuple[np.ndarray, object, CropView]],
            min_score: float = 0.5, save_missed: Path | None = None) -> PoseFound:
    """Run ``pose_model`` on every crop; optionally write the missed crops as PNGs.

    Args:
        pose_model: the robot's pose model built with no score floor (``LiteRtPose(min_score=0)``)
            so a miss's score can be reported; a crop counts as found when its score reaches
            ``min_score``, which is what the describer's model (``LiteRtPose()``, floor 0.5) does.
        views: ``(crop, truth, view)`` from :func:`hil.evaluation.describer.simulated_views`.
        min_score: the describer's pose-score floor.
        save_missed: folder for ``miss_<step>_<robot>_<person>_<score>.png`` files (None: none).
    """
    result = PoseFound()
    for crop, _, view in views:
        pose = pose_model.estimate(crop)
        score = pose.score if pose is not None else 0.0
        found = score >= min_score
        result.add(view, found, score)
        if not found and save_missed is not None:
            save_missed.mkdir(parents=True, exist_ok=True)
            name = f"miss_{view.step:05d}_{view.robot_id}_{view.person_id}_{score:.2f}.png"
            cv2.imwrite(str(save_missed / name), crop)
    return result
