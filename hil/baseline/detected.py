"""Crops as the daemon sees them: detector boxes on rendered frames, labelled by ground truth.

The training and test sets crop ground-truth visible boxes. On the robot, ``ve-sp`` embeds
crops of the *detector's* boxes, which are looser or tighter, include partly occluded people and
sometimes merge neighbours. This set runs the packaged YOLOv8s detector (fp32) on the same
rendered frames, labels each detection with the person whose visible box overlaps it with
IoU >= 0.5 (:func:`hil.metrics.matching.match_box`, the experiments' rule) and keeps matched
detections at least ``min_height`` px tall. Evaluation only.

Run: ``python -m hil.baseline.detected --scenario fifty-people --out .cache/baseline``
"""

from __future__ import annotations

import argparse
import logging
from collections.abc import Iterable
from pathlib import Path

import numpy as np

from hil.baseline.dataset import CropSet, crop_box
from hil.metrics.matching import match_box
from hil.render.renderer import Renderer
from hil.render.tour import drive
from hil.world.scenario import load_scenario, with_overrides
from hil.world.simulation import World
from robot_runtime.perception.detector import OnnxDetector
from robot_runtime.perception.models import DEFAULT_DETECTOR, packaged_model

logger = logging.getLogger(__name__)


def detected_crop_set(seeds: Iterable[int], scenario_name: str, robots: int = 4,
                      snapshots: int = 30, period_s: float = 2.0, input_size: int = 640,
                      min_height: int = 60) -> CropSet:
    """Detector-box crops of every person (query people included) in one world per seed.

    Args:
        seeds: world seeds (evaluation seeds are fine: nothing here is trained on).
        scenario_name: shipped scenario; ``robots`` overrides its robot count.
        snapshots: snapshots per world, ``period_s`` [s] of simulated time apart.
        input_size: detector input side [px].
        min_height: smallest detector-box height kept [px].
    """
    detector = OnnxDetector(packaged_model(DEFAULT_DETECTOR), input_size)
    scenario = with_overrides(load_scenario(scenario_name), robots=robots)
    images: list[np.ndarray] = []
    labels: list[tuple[int, int, int, float]] = []
    for seed in seeds:
        world = World(scenario, seed)
        renderer = Renderer(scenario.camera, world.venue, world.obstacles, world.seed)
        for snapshot in drive(world, world.seed, snapshots, period_s):
            for robot in world.robot_ids:
                frame = renderer.render(snapshot, robot)
                visible = [(p.id, p.visible_box) for p in frame.people]
                for detection in detector.detect(frame.image):
                    x1, y1, x2, y2 = (int(round(v)) for v in detection.box)
                    person = match_box(detection.box, visible)
                    if person is None or y2 - y1 < min_height or x2 <= x1:
                        continue
                    images.append(crop_box(frame.image, (x1, y1, x2, y2)))
                    labels.append((seed, person, robot, frame.t))
        logger.info("seed %s: %d detector crops so far", seed, len(images))
    if not images:
        raise ValueError("no detections matched anybody")
    seed_col, person_col, robot_col, time_col = zip(*labels, strict=True)
    return CropSet(np.stack(images), np.asarray(seed_col, np.int64),
                   np.asarray(person_col, np.int64), np.asarray(robot_col, np.int64),
                   np.asarray(time_col, np.float64))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="fifty-people")
    parser.add_argument("--out", type=Path, required=True, help="directory for the .npz set")
    parser.add_argument("--input-size", type=int, default=640, choices=(320, 480, 640))
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    crops = detected_crop_set([0, 1, 2], args.scenario, input_size=args.input_size)
    crops.save(args.out / f"eval-detected-{args.scenario}.npz")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
