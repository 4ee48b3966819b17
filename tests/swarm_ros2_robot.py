"""One scripted robot exchanging over real ROS 2 (a child process of ``test_swarm_ros2``).

``python -m tests.swarm_ros2_robot ROBOT DATA_DIR NAMESPACE PEOPLE...``: opens a real store in
DATA_DIR, observes three views of each named person (``tests.clustering_fakes.PEOPLE``), then
ticks its exchange over ``ros2:///NAMESPACE`` every 50 ms, writing what it holds to
``DATA_DIR/ROBOT.json`` (identities ``{obs_id: cluster_id}``, version vector, drop counters)
whenever that changes, until ``DATA_DIR/stop`` appears (or 120 s pass).
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

from robot_runtime.swarm.transports import open_transport
from tests.clustering_fakes import PEOPLE
from tests.swarm_robots import Robot, exchange_config, scripted

LIFETIME_S = 120.0


def main(robot_id: str, data_dir: Path, namespace: str, people: list[str]) -> int:
    config = exchange_config(transport=f"ros2:///{namespace}", announce_period_s=0.3)
    transport = open_transport(config.transport, robot_id, config.max_message_bytes)
    robot = Robot(robot_id, data_dir, transport, config)
    scripted(robot, PEOPLE, people, track_base=10 * (ord(robot_id[-1]) % 10))
    out = data_dir / f"{robot_id}.json"
    last = ""
    start = time.monotonic()
    try:
        while not (data_dir / "stop").exists() and time.monotonic() - start < LIFETIME_S:
            robot.now = time.monotonic()
            robot.exchange.tick(robot.now, timeout_s=0.05)
            state = json.dumps(
                {
                    "identities": robot.identities(),
                    "vector": robot.store.version_vector(),
                    "dropped": robot.exchange.stats.dropped,
                    "oversized": transport.dropped_oversized,  # type: ignore[attr-defined]
                },
                sort_keys=True,
            )
            if state != last:
                last = state
                record = {**json.loads(state), "stats": robot.exchange.stats.as_dict()}
                tmp = out.with_suffix(".tmp")
                tmp.write_text(json.dumps(record))
                tmp.replace(out)
    finally:
        transport.close()
        robot.close()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1], Path(sys.argv[2]), sys.argv[3], sys.argv[4:]))
