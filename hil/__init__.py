"""Hardware-in-the-loop harness: a simulated venue, people, robots, camera, firmware and radio.

The harness may import :mod:`robot_runtime` (to run the real daemons and share the attribute
schema); the runtime never imports the harness. Ground truth is used for evaluation only.
"""
