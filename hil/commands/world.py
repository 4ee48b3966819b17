"""``tdsp hil scenarios`` and ``tdsp hil map``: list the scenarios, draw a top view of one."""

from __future__ import annotations

import argparse
import logging
import math
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from hil.world.simulation import World

logger = logging.getLogger(__name__)


def register(subparsers: argparse._SubParsersAction) -> None:
    scenarios = subparsers.add_parser("scenarios", help="list the HIL scenarios, one line each")
    scenarios.set_defaults(func=run_scenarios)

    top = subparsers.add_parser(
        "map", help="top view of a scenario: walls, obstacles, people's and robots' trajectories")
    top.add_argument("scenario", help="scenario name (see `tdsp hil scenarios`) or TOML path")
    top.add_argument("--seconds", type=float, default=60.0, help="simulated time to draw [s]")
    top.add_argument("--seed", type=int, default=None, help="override the scenario's seed")
    top.add_argument("--out", default="map.png", help="PNG file to write")
    top.set_defaults(func=run_map)


def run_scenarios(args: argparse.Namespace) -> int:
    from hil.world.scenario import list_scenarios

    for scenario in list_scenarios():
        print(f"{scenario.name:24s} {scenario.summary}")
    return 0


def simulate_trajectories(scenario_name: str, seconds: float, seed: int | None,
                          ) -> tuple[World, np.ndarray, np.ndarray]:
    """Run the world with robots driving a simple bump-and-turn pattern.

    The map only needs plausible robot motion; the real exploration lives in the robot runtime.

    Returns:
        The world, ``(T, N, 2)`` people positions and ``(T, R, 2)`` robot positions [m].
    """
    from hil.world.scenario import load_scenario
    from hil.world.simulation import World

    world = World(load_scenario(scenario_name), seed=seed)
    steps = max(1, int(round(seconds / world.dt)))
    people = np.empty((steps + 1, world.crowd.count, 2))
    robots = np.empty((steps + 1, world.fleet.count, 2))
    people[0], robots[0] = world.crowd.pos, world.fleet.pose[:, :2]
    turn = {r: 0.0 for r in world.robot_ids}
    for k in range(steps):
        commands = {}
        for r in world.robot_ids:
            ranges = world.proximity(r)
            front = min(ranges[0], ranges[1], ranges[-1])
            if front < 0.6:
                turn[r] = turn[r] or (1.2 if ranges[len(ranges) // 4] > ranges[-len(ranges) // 4]
                                      else -1.2)
                commands[r] = (0.0, turn[r])
            else:
                turn[r] = 0.0
                commands[r] = (0.5, 0.15 * math.sin(0.05 * k + r))
        world.step(commands)
        people[k + 1], robots[k + 1] = world.crowd.pos, world.fleet.pose[:, :2]
    return world, people, robots


def run_map(args: argparse.Namespace) -> int:
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import patches
    from matplotlib import pyplot as plt

    world, people, robots = simulate_trajectories(args.scenario, args.seconds, args.seed)
    venue = world.venue
    fig, ax = plt.subplots(figsize=(7, 7), dpi=110)
    ax.add_patch(patches.Rectangle((0, 0), venue.width, venue.depth, fill=False, lw=3, color="k"))
    for ob in world.obstacles:
        color = tuple(c / 255 for c in ob.rgb)
        if ob.is_cylinder:
            ax.add_patch(patches.Circle((ob.x, ob.y), ob.size_x / 2, color=color, ec="k"))
        else:
            ax.add_patch(patches.Rectangle((ob.x - ob.size_x / 2, ob.y - ob.size_y / 2),
                                           ob.size_x, ob.size_y, color=color, ec="k"))
    for i in range(people.shape[1]):
        ax.plot(people[:, i, 0], people[:, i, 1], lw=0.7, alpha=0.6, color="tab:gray")
        ax.plot(*people[-1, i], "o", ms=4, color="tab:gray")
    for i in range(robots.shape[1]):
        line, = ax.plot(robots[:, i, 0], robots[:, i, 1], lw=1.6, label=f"robot {i}")
        ax.plot(*robots[-1, i], "s", ms=6, color=line.get_color())
    for pid in world.query_people().values():
        ax.plot(*people[-1, pid], "*", ms=11, color="tab:red")
    ax.set_xlim(-0.5, venue.width + 0.5)
    ax.set_ylim(-0.5, venue.depth + 0.5)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(f"{world.scenario.name}, seed {world.seed}, {args.seconds:g} s "
                 "(grey: people, star: query people)", fontsize=9)
    ax.legend(loc="upper right", fontsize=7)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)
    plt.close(fig)
    print(f"wrote {out}")
    return 0
