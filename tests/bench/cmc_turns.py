"""How far off the tracker's camera-motion compensation is on a turning robot's frames.

Renders one robot's tour of a scenario (the swarm's own ballistic walk, so it stops and turns in
place), runs :class:`~robot_runtime.perception.cmc.SparseFlowCMC` on every frame with the people's
true visible boxes masked (as the daemon masks its detections), once from the flow alone and
once started from the shift the robot's yaw change predicts (``yaw_shift``, as
``tracker.cmc_odometry`` does), and compares the horizontal shift found with the true one
(``f tan(dyaw)`` from the world's poses). Tuning seeds only.

``python -m tests.bench.cmc_turns [--scenario fifty-people] [--seed 1001] [--frames 400]``
"""

from __future__ import annotations

import argparse
import math
import sys

import cv2
import numpy as np

from hil.render.tour import render_tour
from hil.seeds import require_tuning_seeds
from hil.world.scenario import load_scenario
from robot_runtime.perception.cmc import SparseFlowCMC, yaw_shift

TURNING_DEG = 10.0  # a frame pair turned by more than this is a turning frame [deg]
FAR_PX = 20.0  # an estimate off by more than this counts as a miss [px]


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="fifty-people")
    parser.add_argument("--seed", type=int, default=1001)
    parser.add_argument("--frames", type=int, default=400)
    args = parser.parse_args(argv)
    require_tuning_seeds([args.seed], "the CMC probe")
    scenario = load_scenario(args.scenario)
    width, hfov = scenario.camera.width, scenario.camera.hfov_deg
    focal = (width / 2.0) / math.tan(math.radians(hfov) / 2.0)
    estimators = {"flow alone": SparseFlowCMC(), "from the odometry": SparseFlowCMC()}
    errors: dict[str, list[tuple[bool, float]]] = {name: [] for name in estimators}
    previous = None
    for frame in render_tour(scenario, args.seed, [0], args.frames):
        image = cv2.imdecode(np.frombuffer(frame.jpeg(), np.uint8), cv2.IMREAD_COLOR)
        boxes = [p.visible_box for p in frame.people if p.visible_box is not None]
        turn = None if previous is None else math.remainder(frame.pose[2] - previous, math.tau)
        for name, cmc in estimators.items():
            shift = (yaw_shift(turn, width, hfov)
                     if turn is not None and name == "from the odometry" else None)
            warp = cmc.estimate(image, boxes, shift)
            if turn is not None:
                turning = abs(math.degrees(turn)) > TURNING_DEG
                errors[name].append((turning, abs(warp[0, 2] - focal * math.tan(turn))))
        previous = frame.pose[2]
    print(f"{args.scenario} seed {args.seed}, robot 0, {args.frames} frames")
    print(f"{'CMC':<18} {'frames':>6} {'median err px':>13} {'> 20 px':>8}")
    for name, rows in errors.items():
        for turning in (True, False):
            err = np.array([e for t, e in rows if t == turning])
            label = f"{name}, {'turning' if turning else 'straight'}"
            print(f"{label:<30} {err.size:>6} {np.median(err):>13.1f} "
                  f"{(err > FAR_PX).mean():>8.2f}")
        print(f"  {estimators[name].stats}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
