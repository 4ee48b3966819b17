"""``tdsp describe FILE --box x1,y1,x2,y2``: describe one person in an image file, cut as the
daemon cuts a tracked person's box for its describer (the box and a strip below it,
``[keyframes] bottom_margin``; ``--bottom-margin 0``: the box alone)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from tdsp_core.errors import InputError


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("describe", help="describe the person inside a box of an image")
    parser.add_argument("file", help="image file (JPEG, PNG, ...)")
    parser.add_argument("--box", required=True, help="person box x1,y1,x2,y2 in pixels")
    parser.add_argument("--bottom-margin", type=float, metavar="SHARE",
                        help="share of the box height also cut below it, as the daemon cuts "
                             "(default: the configuration's [keyframes] bottom_margin; 0: the "
                             "box alone)")
    parser.add_argument("--describer", default="attributes", help="attributes (default) or openai")
    parser.add_argument("--config", help="robot TOML configuration: its [describer] and "
                        "[keyframes] sections")
    parser.add_argument("--phrasing", choices=("canonical", "varied"), help="override phrasing")
    parser.add_argument("--json", action="store_true", help="print JSON")
    parser.set_defaults(func=run_describe)


def parse_box(text: str) -> tuple[float, float, float, float]:
    """``"x1,y1,x2,y2"`` -> floats; :class:`InputError` when malformed or of zero area."""
    parts = text.replace(" ", "").split(",")
    try:
        x1, y1, x2, y2 = (float(p) for p in parts)
    except ValueError:
        raise InputError(f"--box: expected x1,y1,x2,y2 (four numbers), got {text!r}") from None
    if not (x2 > x1 and y2 > y1):
        raise InputError(f"--box: expected x2 > x1 and y2 > y1, got {text!r}")
    return x1, y1, x2, y2


def crop_region(image: np.ndarray, box: tuple[float, float, float, float],
                bottom_margin: float) -> tuple[int, int, int, int]:
    """The pixels the daemon would describe for ``box``
    (:func:`~robot_runtime.perception.keyframes.describe_region`); errors if nothing is left."""
    from robot_runtime.perception.keyframes import describe_region

    if not 0.0 <= bottom_margin <= 0.5:
        raise InputError(f"--bottom-margin: expected a share in [0, 0.5], got {bottom_margin}")
    x1, y1, x2, y2 = describe_region(box, image.shape, bottom_margin)
    if x2 - x1 < 1 or y2 - y1 < 1:
        h, w = image.shape[:2]
        raise InputError(f"--box: {box} lies outside the {w}x{h} image")
    return x1, y1, x2, y2


def read_image(path: str) -> np.ndarray:
    import cv2

    data = np.fromfile(path, dtype=np.uint8) if Path(path).is_file() else None
    if data is None:
        raise InputError(f"{path}: no such file")
    image = cv2.imdecode(data, cv2.IMREAD_COLOR) if data.size else None
    if image is None:
        raise InputError(f"{path}: not a readable image")
    return image


def run_describe(args: argparse.Namespace) -> int:
    from robot_runtime.config import DescriberConfig, KeyframesConfig, load_config
    from robot_runtime.perception.describers import build_describer

    robot = load_config(args.config) if args.config else None
    section = robot.describer if robot else DescriberConfig.model_validate({})
    margin = args.bottom_margin
    if margin is None:
        margin = (robot.keyframes if robot else KeyframesConfig()).bottom_margin
    overrides: dict[str, object] = {"name": args.describer}
    if args.phrasing:
        overrides["phrasing"] = args.phrasing
    try:
        config = DescriberConfig.model_validate({**section.model_dump(), **overrides})
    except ValueError:
        raise InputError(
            f"--describer: expected attributes or openai, got {args.describer!r}"
        ) from None
    image = read_image(args.file)
    x1, y1, x2, y2 = crop_region(image, parse_box(args.box), margin)
    description = build_describer(config).describe(image[y1:y2, x1:x2])
    result = {"text": description.text, "attributes": description.attributes.to_dict(),
              "region": [x1, y1, x2, y2],
              "confidence": description.confidence, "source": description.source,
              "slot_confidence": dict(description.slot_confidence)}
    if args.json:
        print(json.dumps(result))
    else:
        print(f"{description.text}  (confidence {description.confidence:.2f}, "
              f"{description.source})")
    return 0
