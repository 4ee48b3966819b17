"""Benchmarks (`make bench`): each `bench_<area>.py` exposes `run() -> list[Row]`.

A row is ``(name, value, unit, goal)``; the goal is a human-readable target such as ``"<= 1 ms"``.
Speed and memory goals live here, never in timed tests.
"""
