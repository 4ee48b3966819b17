"""``tdsp hil render`` (camera frames + ground truth) and ``tdsp hil render-quality``.

``render`` writes ``frame_NNNNN.jpg``, ``gt.jsonl`` (one record a frame), ``people.json`` (the
cast's attributes and reference descriptions) and ``contact.jpg`` (a contact sheet: the best view
of each person seen, then a strip of frames) into ``--out``. ``render-quality`` runs the project's
person detector on rendered frames and prints recall and precision (see
:mod:`hil.render.quality`).
"""

from __future__ import annotations

import argparse
import json
import logging
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from hil.render.renderer import RenderedFrame

logger = logging.getLogger(__name__)

CROP_SIZE = (96, 192)  # contact-sheet person tile (w, h) [px]
CROPS_MAX = 60  # people on a contact sheet
STRIP_FRAMES = 8  # frames on a contact sheet


def register(subparsers: argparse._SubParsersAction) -> None:
    render = subparsers.add_parser(
        "render", help="render a robot's camera frames with ground truth (gt.jsonl, people.json)")
    render.add_argument("scenario", help="scenario name (see `tdsp hil scenarios`) or TOML path")
    render.add_argument("--robot", type=int, default=0, help="robot id whose camera to render")
    render.add_argument("--frames", type=int, default=50, help="frames to render (>= 1)")
    render.add_argument("--seed", type=int, default=None, help="override the scenario's seed")
    render.add_argument("--out", default="out/render", help="output directory")
    render.set_defaults(func=run_render)

    quality = subparsers.add_parser(
        "render-quality", help="person-detector recall/precision on rendered frames")
    quality.add_argument("scenario", help="scenario name or TOML path")
    quality.add_argument("--frames", type=int, default=100, help="world snapshots to render")
    quality.add_argument("--stride", type=int, default=5, help="score every STRIDE-th frame")
    quality.add_argument("--seed", type=int, default=None, help="override the scenario's seed")
    quality.add_argument("--model", default=None,
                         help="int8, fp32 or an ONNX path (default: the daemon's detector)")
    quality.add_argument("--input-size", type=int, default=None, choices=(320, 480, 640),
                         help="detector input [px] (default: the daemon's)")
    quality.add_argument("--score-threshold", type=_floats, default=None, metavar="T[,T...]",
                         help="detector score threshold(s) (default: the daemon's); several: "
                         "one row per value, from one model run per frame")
    quality.add_argument("--nms-iou", type=_floats, default=None, metavar="U[,U...]",
                         help="NMS IoU threshold(s) (default: the daemon's); several: one row each")
    quality.set_defaults(func=run_quality)


def _floats(text: str) -> list[float]:
    try:
        values = [float(part) for part in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected numbers separated by commas, got {text!r}") from None
    if not all(0.0 <= v <= 1.0 for v in values):
        raise argparse.ArgumentTypeError(f"values must lie in [0, 1], got {text!r}")
    return values


def _check_count(name: str, value: int) -> None:
    from tdsp_core.errors import InputError

    if value < 1:
        raise InputError(f"--{name} must be >= 1, got {value}")


#: Beside the frames: where they come from, and whether they are evaluation data (hil/seeds.py),
#: which ``tdsp models prepare --calibration`` refuses.
PROVENANCE = "provenance.json"


def provenance(scenario: str, seed: int) -> dict[str, object]:
    from hil.seeds import is_evaluation_seed

    return {"made_by": "tdsp hil render", "scenario": scenario, "seed": seed,
            "evaluation": is_evaluation_seed(seed)}


def run_render(args: argparse.Namespace) -> int:
    import cv2

    from hil.render.tour import render_tour
    from hil.world.scenario import load_scenario
    from hil.world.simulation import World

    _check_count("frames", args.frames)
    scenario = load_scenario(args.scenario)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    crops: dict[int, tuple[float, np.ndarray]] = {}
    strip: list[np.ndarray] = []
    every = max(1, args.frames // STRIP_FRAMES)
    with (out / "gt.jsonl").open("w") as gt:
        for index, frame in enumerate(render_tour(scenario, args.seed, [args.robot], args.frames)):
            (out / f"frame_{index:05d}.jpg").write_bytes(frame.jpeg())
            gt.write(json.dumps(frame.ground_truth(index)) + "\n")
            _keep_best_crops(frame, crops)
            if index % every == 0 and len(strip) < STRIP_FRAMES:
                strip.append(cv2.resize(frame.image, (320, 240), interpolation=cv2.INTER_AREA))
    world = World(scenario, args.seed)
    people = [{"id": pid, "attributes": attributes.to_dict(), "description": description}
              for pid, attributes, description in world.people_attributes()]
    (out / "people.json").write_text(json.dumps(people, indent=1) + "\n")
    (out / PROVENANCE).write_text(json.dumps(provenance(scenario.name, world.seed)) + "\n")
    sheet = contact_sheet(crops, strip)
    cv2.imwrite(str(out / "contact.jpg"), sheet, [cv2.IMWRITE_JPEG_QUALITY, 90])
    print(f"{args.frames} frames of robot {args.robot} in {out} "
          f"({len(crops)} people seen; contact sheet {out / 'contact.jpg'})")
    return 0


def _keep_best_crops(frame: RenderedFrame, crops: dict[int, tuple[float, np.ndarray]]) -> None:
    """Keep, per person, the crop of the largest mostly-visible view seen so far."""
    for person in frame.people:
        if person.visible_fraction < 0.7:
            continue
        x1, y1, x2, y2 = person.visible_box
        size = float((x2 - x1) * (y2 - y1))
        if person.id in crops and crops[person.id][0] >= size:
            continue
        crops[person.id] = (size, frame.image[y1:y2, x1:x2].copy())


def contact_sheet(crops: dict[int, tuple[float, np.ndarray]], strip: list[np.ndarray]
                  ) -> np.ndarray:
    """Person tiles (labelled with ids) in rows of 10, above a grid of frames."""
    import cv2

    tile_w, tile_h = CROP_SIZE
    per_row = 10
    tiles = []
    for person_id in sorted(crops)[:CROPS_MAX]:
        crop = crops[person_id][1]
        scale = min(tile_w / crop.shape[1], tile_h / crop.shape[0])
        size = (max(1, int(crop.shape[1] * scale)), max(1, int(crop.shape[0] * scale)))
        tile = np.full((tile_h, tile_w, 3), 40, np.uint8)
        resized = cv2.resize(crop, size, interpolation=cv2.INTER_AREA)
        x0, y0 = (tile_w - size[0]) // 2, tile_h - size[1]
        tile[y0:y0 + size[1], x0:x0 + size[0]] = resized
        cv2.putText(tile, str(person_id), (3, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 255, 255), 1)
        tiles.append(tile)
    width = per_row * tile_w
    rows = []
    for start in range(0, len(tiles), per_row):
        row = tiles[start:start + per_row]
        row += [np.full((tile_h, tile_w, 3), 40, np.uint8)] * (per_row - len(row))
        rows.append(np.hstack(row))
    frames_per_row = width // 320
    for start in range(0, len(strip), frames_per_row):
        row = strip[start:start + frames_per_row]
        row += [np.zeros((240, 320, 3), np.uint8)] * (frames_per_row - len(row))
        rows.append(np.hstack(row)[:, :width])
    if not rows:
        return np.zeros((tile_h, width, 3), np.uint8)
    return np.vstack(rows)


def run_quality(args: argparse.Namespace) -> int:
    from hil.render.quality import evaluate_sweep, project_onnx_detector
    from hil.render.tour import render_tour
    from hil.world.scenario import load_scenario

    _check_count("frames", args.frames)
    _check_count("stride", args.stride)
    scenario = load_scenario(args.scenario)
    robots = list(range(scenario.robots))
    frames = (frame for index, frame in
              enumerate(render_tour(scenario, args.seed, robots, args.frames))
              if index % args.stride == 0)
    detector = project_onnx_detector(args.model, args.input_size)
    thresholds = args.score_threshold or [detector.score_threshold]
    nms_ious = args.nms_iou or [detector.nms_iou]
    cells = evaluate_sweep(frames, detector, thresholds, nms_ious)
    for (threshold, nms_iou), quality in cells.items():
        setting = (f" (score >= {threshold:g}, NMS IoU {nms_iou:g})"
                   if len(cells) > 1 or args.score_threshold or args.nms_iou else "")
        print(f"{scenario.name}{setting}: {quality.summary()}")
    return 0
