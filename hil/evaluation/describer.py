"""Describer accuracy against ground truth: per-slot accuracy and confusions on person crops.

The samples are ``(crop, true attributes)`` pairs: from a rendered sequence on disk (the output of
``tdsp hil render``: ``frame_NNNNN.jpg`` + ``gt.jsonl`` + ``people.json``), or from anything else
that yields crops with their truth (synthetic figures in tests). Only people whose crop is at least
``min_height_px`` tall and mostly visible are scored: that is the describer's operating range
(the key-frame selector skips smaller crops).
"""

from __future__ import annotations

import json
from collections import Counter
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Final

import cv2
import numpy as np

from robot_runtime.ports import Describer
from tdsp_core.attributes import PersonAttributes
from tdsp_core.geometry import overlaps
from tdsp_core.types import Detection

EVAL_KEYS: tuple[str, ...] = ("upper_color", "lower_color", "upper_type", "lower_type")
Sample = tuple[np.ndarray, PersonAttributes]
Detect = Callable[[np.ndarray], Sequence[Detection]]
#: A detection stands for a person when it overlaps the person's true visible box this much.
MATCH_IOU: Final[float] = 0.5


@dataclass
class DescriberAccuracy:
    """Per-slot hits and confusions; a slot the describer left unknown counts as a miss."""

    keys: tuple[str, ...] = EVAL_KEYS
    hits: Counter[str] = field(default_factory=Counter)
    totals: Counter[str] = field(default_factory=Counter)
    confusions: dict[str, Counter[tuple[str, str]]] = field(default_factory=dict)
    samples: int = 0

    def add(self, truth: PersonAttributes, said: PersonAttributes) -> None:
        self.samples += 1
        for key in self.keys:
            expected, got = getattr(truth, key), getattr(said, key)
            if expected is None:
                continue
            self.totals[key] += 1
            if got == expected:
                self.hits[key] += 1
            else:
                self.confusions.setdefault(key, Counter())[(expected, str(got))] += 1

    def accuracy(self, key: str) -> float:
        """Share of scored samples whose ``key`` was named right (0 when none were scored)."""
        return self.hits[key] / self.totals[key] if self.totals[key] else 0.0

    def table(self) -> str:
        """A small text table: slot, accuracy, n, the three most common confusions."""
        lines = [f"{'slot':<12} {'accuracy':>8} {'n':>5}  top confusions (truth->said)"]
        for key in self.keys:
            worst = ", ".join(f"{t}->{s} x{n}" for (t, s), n in
                              self.confusions.get(key, Counter()).most_common(3))
            lines.append(f"{key:<12} {self.accuracy(key):>8.3f} {self.totals[key]:>5}  {worst}")
        return "\n".join(lines)


def evaluate(describer: Describer, samples: Iterable[Sample],
             keys: tuple[str, ...] = EVAL_KEYS) -> DescriberAccuracy:
    """Describe every crop and score the named slots against the truth."""
    result = DescriberAccuracy(keys=keys)
    for crop, truth in samples:
        result.add(truth, describer.describe(crop).attributes)
    return result


def crop_person(image: np.ndarray, box: tuple[float, float, float, float],
                margin: float = 0.0) -> np.ndarray | None:
    """The box (grown by ``margin`` of its width/height on each side), clipped; None if empty."""
    x1, y1, x2, y2 = box
    mx, my = margin * (x2 - x1), margin * (y2 - y1)
    h, w = image.shape[:2]
    xa, ya = max(0, int(x1 - mx)), max(0, int(y1 - my))
    xb, yb = min(w, int(np.ceil(x2 + mx))), min(h, int(np.ceil(y2 + my)))
    if xb - xa < 2 or yb - ya < 2:
        return None
    return image[ya:yb, xa:xb]


def rendered_samples(directory: str | Path, min_height_px: int = 80, min_visible: float = 0.9,
                     margin: float = 0.05, max_samples: int | None = None) -> Iterator[Sample]:
    """``(crop, truth)`` for every well-visible person of a rendered sequence on disk.

    Args:
        directory: output of ``tdsp hil render`` (frames, ``gt.jsonl``, ``people.json``).
        min_height_px: smallest visible box height scored [px].
        min_visible: smallest visible fraction scored (occluded people are skipped).
        margin: box growth on each side, as a fraction of the box (detector boxes have some).
        max_samples: stop after this many samples (None: all).
    """
    root = Path(directory)
    people = {int(p["id"]): PersonAttributes.from_dict(p["attributes"])
              for p in json.loads((root / "people.json").read_text())}
    count = 0
    with (root / "gt.jsonl").open() as lines:
        for line in lines:
            record = json.loads(line)
            image = None
            for person in record["people"]:
                x1, y1, x2, y2 = person["visible_box"]
                if person["visible_fraction"] < min_visible or y2 - y1 < min_height_px:
                    continue
                if image is None:
                    image = cv2.imread(str(root / f"frame_{int(record['frame']):05d}.jpg"))
                    if image is None:
                        break
                crop = crop_person(image, (x1, y1, x2, y2), margin)
                if crop is None:
                    continue
                yield crop, people[int(person["id"])]
                count += 1
                if max_samples is not None and count >= max_samples:
                    return


@dataclass(frozen=True, slots=True)
class CropView:
    """Where a rendered crop came from (evaluation side only: the robot never sees this).

    ``view_rad`` is the camera's direction in the person's frame: 0 seen from the front, pi from
    behind, +-pi/2 from the side.
    """

    person_id: int
    robot_id: int
    step: int
    height_px: int
    visible_fraction: float
    at_border: bool  # the visible box touches the image edge
    view_rad: float
    speed: float  # [m/s]
    box: tuple[int, int, int, int] = (0, 0, 0, 0)  # the true visible box [px]


def _best_match(box: tuple[float, float, float, float],
                detections: list[tuple[float, float, float, float]]
                ) -> tuple[float, float, float, float] | None:
    """The detection overlapping ``box`` best, when its IoU reaches :data:`MATCH_IOU`."""
    if not detections:
        return None
    _, iou = overlaps(np.asarray([box], np.float64), np.asarray(detections, np.float64))
    best = int(np.argmax(iou[0]))
    return detections[best] if iou[0, best] >= MATCH_IOU else None


def simulated_samples(scenario: str = "fifty-people", frames: int = 60, seed: int = 0,
                      stride: int = 5, robot_turn_rad_s: float = 0.35, min_height_px: int = 80,
                      min_visible: float = 0.9, margin: float = 0.05,
                      max_samples: int | None = None, detect: Detect | None = None,
                      bottom_margin: float | None = None) -> Iterator[Sample]:
    """``(crop, truth)`` straight from the world and the renderer, without files.

    Robots stand and turn on the spot (``robot_turn_rad_s``) so every camera sweeps the hall;
    every ``stride``-th world step is rendered from every robot and JPEG round-tripped like the
    camera stream.

    Args:
        scenario: scenario name (``hil/scenarios``) or path.
        frames: rendered instants; seed: world and renderer seed.
        stride: world steps between rendered instants.
        robot_turn_rad_s: turn rate commanded to every robot [rad/s].
        min_height_px, min_visible, margin, max_samples: as :func:`rendered_samples`.
        detect, bottom_margin: as :func:`simulated_views` (None: ``[keyframes]``'s default).
    """
    views = simulated_views(scenario, frames, seed, stride, robot_turn_rad_s, min_height_px,
                            min_visible, margin, max_samples, detect, bottom_margin)
    for crop, truth, _ in views:
        yield crop, truth


def simulated_views(scenario: str = "fifty-people", frames: int = 60, seed: int = 0,
                    stride: int = 5, robot_turn_rad_s: float = 0.35, min_height_px: int = 80,
                    min_visible: float = 0.9, margin: float = 0.05,
                    max_samples: int | None = None, detect: Detect | None = None,
                    bottom_margin: float | None = None
                    ) -> Iterator[tuple[np.ndarray, PersonAttributes, CropView]]:
    """As :func:`simulated_samples`, with each crop's :class:`CropView`.

    ``detect`` (a person detector, image -> detections): each person is cut from the detection
    that overlaps its true box best instead (IoU >= :data:`MATCH_IOU`; a person it misses is
    skipped), as the daemon cuts it (:func:`~robot_runtime.perception.keyframes.describe_region`
    with ``bottom_margin``, None: ``[keyframes]``'s default): the describer's input on the
    robot. Without it, the true visible box grown by ``margin``: the describer alone.
    """
    import math

    from hil.render.renderer import Renderer
    from hil.world.scenario import load_scenario
    from hil.world.simulation import World
    from robot_runtime.config.keyframes import KeyframesConfig
    from robot_runtime.perception.keyframes import describe_region

    if bottom_margin is None:
        bottom_margin = KeyframesConfig().bottom_margin

    world = World(load_scenario(scenario), seed=seed)
    snapshot = world.snapshot()
    renderer = Renderer(world.scenario.camera, snapshot.venue, snapshot.obstacles, seed)
    truth = {pid: attrs for pid, attrs, _ in world.people_attributes()}
    commands = {rid: (0.0, robot_turn_rad_s) for rid in world.robot_ids}
    count = 0
    for _ in range(frames):
        for _ in range(stride):
            world.step(commands)
        snapshot = world.snapshot()
        states = {p.id: p for p in snapshot.people}
        for robot in snapshot.robots:
            frame = renderer.render(snapshot, robot.id)
            decoded = cv2.imdecode(np.frombuffer(frame.jpeg(), np.uint8), cv2.IMREAD_COLOR)
            image = frame.image if decoded is None else decoded
            detections = [tuple(d.box) for d in detect(image)] if detect is not None else []
            for person in frame.people:
                x1, y1, x2, y2 = person.visible_box
                if person.visible_fraction < min_visible or y2 - y1 < min_height_px:
                    continue
                if detect is None:
                    crop = crop_person(image, (x1, y1, x2, y2), margin)
                else:
                    match = _best_match((x1, y1, x2, y2), detections)
                    if match is None:
                        continue
                    cx1, cy1, cx2, cy2 = describe_region(match, image.shape, bottom_margin)
                    crop = image[cy1:cy2, cx1:cx2] if cx2 - cx1 >= 2 and cy2 - cy1 >= 2 else None
                if crop is None:
                    continue
                state = states[person.id]
                toward = math.atan2(robot.y - state.y, robot.x - state.x) - state.heading
                rows, cols = image.shape[:2]
                view = CropView(
                    person.id, robot.id, snapshot.step, y2 - y1, person.visible_fraction,
                    x1 <= 0 or y1 <= 0 or x2 >= cols or y2 >= rows,
                    math.atan2(math.sin(toward), math.cos(toward)), state.speed,
                    (int(x1), int(y1), int(x2), int(y2)))
                yield crop, truth[person.id], view
                count += 1
                if max_samples is not None and count >= max_samples:
                    return


def main(argv: list[str] | None = None) -> int:
    """``python -m hil.evaluation.describer [--scenario S] [--frames N] [--seed K] [--dir D]``."""
    import argparse

    from robot_runtime.perception.describers import AttributeDescriber

    parser = argparse.ArgumentParser(description="describer accuracy on rendered HIL crops")
    parser.add_argument("--scenario", default="fifty-people")
    parser.add_argument("--frames", type=int, default=40)
    parser.add_argument("--seed", type=int, default=1011,
                        help="world seed (default 1011, a tuning seed: hil/seeds.py)")
    parser.add_argument("--dir", help="score a `tdsp hil render` output directory instead")
    parser.add_argument("--min-height", type=int, default=80)
    args = parser.parse_args(argv)
    if args.dir:
        samples = rendered_samples(args.dir, min_height_px=args.min_height)
    else:
        samples = simulated_samples(args.scenario, frames=args.frames, seed=args.seed,
                                    stride=10, min_height_px=args.min_height)
    keys = EVAL_KEYS + ("sleeves", "hair_color", "hair_length", "shoes_color", "presentation")
    result = evaluate(AttributeDescriber(), samples, keys=keys)
    print(f"{result.samples} crops >= {args.min_height} px tall, >= 90 % visible")
    print(result.table())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
