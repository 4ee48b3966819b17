"""``tdsp eval describer --set real|hil [--seed S]``: per-slot precision, coverage, confusions;
``tdsp eval pose [--seed S]``: how often the robot's pose model finds the renderer's people.

``--set real`` scores the real-image set (:mod:`hil.evaluation.real_set`); ``--set hil`` scores
crops rendered straight from a scenario's world
(:func:`hil.evaluation.describer.simulated_samples`).
The default HIL seed (1011) is a tuning seed of hil/seeds.py: figures on it are development
figures. The evaluation seeds (0-4, hil/seeds.py) are for reporting; do not choose thresholds on
what this command prints for them.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path
from typing import Final

from robot_runtime.config.keyframes import KeyframesConfig
from tdsp_core.errors import InputError

HELD_OUT_SEED: Final[int] = 1011  # the HIL seed `--set hil` reports by default


def register(subparsers: argparse._SubParsersAction) -> None:
    evaluate = subparsers.add_parser("eval", help="evaluate perception stages against labels")
    stages = evaluate.add_subparsers(dest="eval_command", metavar="STAGE")
    describer = stages.add_parser(
        "describer", help="describer precision / coverage per slot on real or rendered crops")
    describer.add_argument("--set", dest="image_set", choices=("real", "hil"), default="real",
                           help="real: labelled real photographs; hil: rendered crops")
    describer.add_argument("--seed", type=int, default=HELD_OUT_SEED,
                           help=f"HIL world seed (default {HELD_OUT_SEED}, held out)")
    describer.add_argument("--scenario", default="fifty-people", help="HIL scenario")
    describer.add_argument("--frames", type=int, default=24, help="HIL instants rendered")
    describer.add_argument("--min-height", type=int, default=KeyframesConfig().min_height_px,
                           help="smallest HIL person [px] (default: the daemon's [keyframes] "
                                "min_height_px)")
    describer.add_argument("--boxes", choices=("detector", "truth"), default="detector",
                           help="HIL crops: the default detector's boxes cut as the daemon cuts "
                                "them (what the robot describes), or the true boxes")
    describer.add_argument("--describer", default="attributes", help="attributes or openai")
    describer.add_argument("--pose", choices=("blazepose", "none"),
                           help="[describer] pose (default: the configuration's default)")
    describer.add_argument("--testdata", default=os.environ.get("TDSP_TESTDATA"),
                           help="test-data directory of `make install` (default .cache/testdata)")
    describer.add_argument("--per-crop", action="store_true", help="print every crop's sentence")
    describer.set_defaults(func=run_describer)

    pose = stages.add_parser(
        "pose", help="share of rendered people on whom the describer's pose model finds a pose")
    pose.add_argument("--seed", type=int, default=HELD_OUT_SEED,
                      help=f"HIL world seed (default {HELD_OUT_SEED}, held out)")
    pose.add_argument("--scenario", default="fifty-people", help="HIL scenario")
    pose.add_argument("--frames", type=int, default=24, help="HIL instants rendered")
    pose.add_argument("--min-height", type=int, default=100, help="smallest crop [px]")
    pose.add_argument("--min-visible", type=float, default=0.7,
                      help="smallest visible fraction of the person [0, 1]")
    pose.add_argument("--save-missed", type=Path, help="write the missed crops here as PNGs")
    pose.add_argument("--per-miss", action="store_true", help="print every missed crop")
    pose.set_defaults(func=run_pose)

    def show_help(_: argparse.Namespace) -> int:
        evaluate.print_help()
        return 2

    evaluate.set_defaults(func=show_help)


def run_describer(args: argparse.Namespace) -> int:
    from hil.evaluation.describer import simulated_samples
    from hil.evaluation.real_set import REPO, load_real_set
    from hil.evaluation.slot_scores import COLOR_MATRIX_SLOTS, SlotScores, labels_from_attributes
    from robot_runtime.config.describer import DescriberConfig
    from robot_runtime.perception.describers import build_describer

    if args.frames < 1:
        raise InputError(f"--frames must be >= 1, got {args.frames}")
    try:
        section = {"name": args.describer} | ({"pose": args.pose} if args.pose else {})
        config = DescriberConfig.model_validate(section)
    except ValueError:
        raise InputError(f"--describer: expected attributes or openai, got {args.describer!r}"
                         ) from None
    describer = build_describer(config)
    scores = SlotScores()
    if args.image_set == "real":
        testdata = Path(args.testdata) if args.testdata else REPO / ".cache" / "testdata"
        real = load_real_set(testdata)
        samples = [(s.crop_id, s.crop, s.labels) for s in real]
        header = f"real set: {len(real)} crops of {len({s.person for s in real})} people"
    else:
        detect = None
        if args.boxes == "detector":
            from robot_runtime.config.detector import DetectorConfig
            from robot_runtime.perception.detector import OnnxDetector

            detect = OnnxDetector.from_config(DetectorConfig()).detect
        rendered = simulated_samples(args.scenario, frames=args.frames, seed=args.seed,
                                     stride=10, min_height_px=args.min_height, detect=detect)
        samples = [(f"h{i:04d}", crop, labels_from_attributes(truth))
                   for i, (crop, truth) in enumerate(rendered)]
        boxes = ("the default detector's boxes, cut as the daemon cuts them" if detect
                 else "true boxes")
        header = (f"hil set: {args.scenario} seed {args.seed}, {len(samples)} crops >= "
                  f"{args.min_height} px tall, {boxes}")
    for crop_id, crop, labels in samples:
        description = describer.describe(crop)
        scores.add(labels, description.attributes)
        if args.per_crop:
            print(f"{crop_id} {crop.shape[1]}x{crop.shape[0]}: {description.text}")
    print(header)
    print(scores.table())
    for slot in COLOR_MATRIX_SLOTS:
        print()
        print(scores.confusion_matrix(slot))
    return 0


def run_pose(args: argparse.Namespace) -> int:
    import math

    from hil.evaluation.describer import simulated_views
    from hil.evaluation.pose_found import measure, view_name
    from robot_runtime.perception.pose import LiteRtPose

    if args.frames < 1:
        raise InputError(f"--frames must be >= 1, got {args.frames}")
    if not 0.0 <= args.min_visible <= 1.0:
        raise InputError(f"--min-visible must be in [0, 1], got {args.min_visible}")
    describer_model = LiteRtPose()
    views = simulated_views(args.scenario, frames=args.frames, seed=args.seed, stride=10,
                            min_height_px=args.min_height, min_visible=args.min_visible)
    result = measure(LiteRtPose(min_score=0.0), views, describer_model.min_score,
                     args.save_missed)
    print(f"hil set: {args.scenario} seed {args.seed}, {args.frames} instants, crops >= "
          f"{args.min_height} px tall, >= {100 * args.min_visible:.0f} % visible")
    print(result.table())
    if args.per_miss:
        for view, score in result.missed:
            print(f"  miss step {view.step} robot {view.robot_id} person {view.person_id}: "
                  f"{view.height_px} px, {view_name(view.view_rad)} "
                  f"({math.degrees(view.view_rad):.0f} deg), visible "
                  f"{view.visible_fraction:.2f}{', border' if view.at_border else ''}, "
                  f"speed {view.speed:.2f} m/s, score {score:.2f}")
    return 0
