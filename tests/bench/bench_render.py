"""Renderer speed: 640x480 frames per second on one core (issue 2 goals: >= 100 fps with 6
people, >= 60 fps with 50 people). Snapshots come from the real world simulation with the robots
on their ballistic walk; only ``Renderer.render`` is timed (JPEG encoding separately). Rates are
given both from wall-clock time and from this process's CPU time: on a shared machine the CPU
time is the closer measure of what one dedicated core would do."""

from __future__ import annotations

import time

import cv2

FRAMES = 60  # world snapshots per scenario (each rendered for every robot)


def _measure(scenario_name: str) -> tuple[float, float, float, float]:
    from hil.render.renderer import Renderer
    from hil.render.tour import drive
    from hil.world.scenario import load_scenario
    from hil.world.simulation import World

    scenario = load_scenario(scenario_name)
    world = World(scenario)
    snapshots = list(drive(world, world.seed, FRAMES, 1.0 / scenario.camera.fps))
    renderer = Renderer(scenario.camera, world.venue, world.obstacles, world.seed)
    renderer.render(snapshots[0], 0)  # warm caches (per-robot gain images)
    frames = []
    start, cpu_start = time.perf_counter(), time.process_time()
    for snapshot in snapshots:
        for robot in world.robot_ids:
            frames.append(renderer.render(snapshot, robot))
    render_s = (time.perf_counter() - start) / len(frames)
    cpu_s = (time.process_time() - cpu_start) / len(frames)
    start = time.perf_counter()
    for frame in frames[:40]:
        frame.jpeg()
    jpeg_s = (time.perf_counter() - start) / min(40, len(frames))
    people = sum(len(frame.people) for frame in frames) / len(frames)
    return 1.0 / render_s, 1.0 / cpu_s, jpeg_s * 1000.0, people


def run() -> list[tuple[str, float, str, str]]:
    cv2.setNumThreads(1)
    rows = []
    goals = (("six-people", ">= 100"), ("fifty-people", ">= 60"),
             ("fifty-people-obstacles", ">= 60"))
    for name, goal in goals:
        fps, cpu_fps, jpeg_ms, people = _measure(name)
        rows.append((f"render {name} (1 core, CPU time)", cpu_fps, "frames/s", goal))
        rows.append((f"render {name} (1 core, wall clock)", fps, "frames/s", goal))
        rows.append((f"people in view {name}", people, "per frame", "info"))
        rows.append((f"jpeg encode {name}", jpeg_ms, "ms/frame", "info"))
    return rows
