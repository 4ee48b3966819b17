"""Three robot processes exchanging over real ROS 2 on loopback converge to the same identities,
and ``tdsp swarm query`` gets an answer from each of them."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.swarm_robots import KEY, partition

pytest.importorskip("rclpy")

REPO = Path(__file__).resolve().parents[1]
DOMAIN = 73  # unique to this module: no cross-talk with other ROS tests
NAMESPACE = "tdsp_test_swarm"
SCRIPTS = {"a": ["green", "red", "black"], "b": ["green", "gray"], "c": ["pink", "red"]}
CONVERGE_S = 45.0


def ros_env() -> dict[str, str]:
    return {
        **os.environ,
        "ROS_DOMAIN_ID": str(DOMAIN),
        "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
        "OMP_NUM_THREADS": "1",
        "PYTHONPATH": str(REPO),
    }


def read_state(directory: Path, robot: str) -> dict | None:
    try:
        return json.loads((directory / f"{robot}.json").read_text())
    except (OSError, ValueError):
        return None


def converged(states: list[dict | None]) -> bool:
    if any(s is None for s in states):
        return False
    first = states[0]
    return (
        all(
            s["vector"] == first["vector"]
            and partition(s["identities"]) == partition(first["identities"])
            and set(s["identities"].values()) == set(first["identities"].values())
            for s in states  # type: ignore[index]
        )
        and len(first["identities"]) == 21
    )  # type: ignore[index]


def hostile_messages(env: dict[str, str]) -> None:
    """From a process without the swarm key: a forged sync chunk and a 10 MB message."""
    code = (
        "import time\n"
        "from robot_runtime.swarm import codec\n"
        "from robot_runtime.swarm.auth import Envelope\n"
        "from robot_runtime.swarm.transports import open_transport\n"
        f"t = open_transport('ros2:///{NAMESPACE}', 'mallory', 16_000_000)\n"
        "time.sleep(1.5)\n"
        "e = Envelope(b'x' * 32, 'b', 10**12, 60_000)\n"
        "body = codec.encode_chunk_parts('a', {'b': (0, 99)}, [], [], [], True)\n"
        "for i in range(10):\n"  # repeated: discovery may match a robot late
        "    t.send('sync', e.seal(codec.SYNC_CHUNK, body))\n"
        "    if i % 4 == 0:\n"
        "        t.send('sync', bytes(10_000_000))\n"
        "    time.sleep(0.3)\n"
        "time.sleep(1.0)\n"  # let reliable delivery finish before the node goes
        "t.close()\n"
    )
    subprocess.run([sys.executable, "-c", code], cwd=REPO, env=env, check=True, timeout=60)


@pytest.mark.timeout(150)
def test_three_ros2_robots_converge_and_answer_queries(tmp_path: Path) -> None:
    env = ros_env()
    dirs = {robot: tmp_path / robot for robot in SCRIPTS}
    procs = {}
    for robot, people in SCRIPTS.items():
        dirs[robot].mkdir()
        procs[robot] = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "tests.swarm_ros2_robot",
                robot,
                str(dirs[robot]),
                NAMESPACE,
                *people,
            ],
            cwd=REPO,
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
        )
    try:
        deadline = time.monotonic() + CONVERGE_S
        states: list[dict | None] = []
        while time.monotonic() < deadline:
            states = [read_state(dirs[r], r) for r in SCRIPTS]
            if converged(states):
                break
            for robot, proc in procs.items():
                assert proc.poll() is None, (
                    f"robot {robot} died: {proc.stderr.read().decode()[-2000:]}"
                )
            time.sleep(0.5)
        assert converged(states), f"no convergence in {CONVERGE_S} s: {states}"
        groups = partition(states[0]["identities"])  # type: ignore[index]
        assert frozenset({"a:1", "a:2", "a:3", "b:1", "b:2", "b:3"}) in groups
        assert frozenset({"a:4", "a:5", "a:6", "c:4", "c:5", "c:6"}) in groups
        assert len(groups) == 5

        hostile_messages(env)
        deadline = time.monotonic() + 20.0
        while time.monotonic() < deadline:
            states = [read_state(dirs[r], r) for r in SCRIPTS]
            if all(
                s and s["oversized"] >= 1 and s["dropped"].get("unauthenticated", 0) >= 1
                for s in states
            ):
                break
            time.sleep(0.5)
        for state in states:
            assert state and state["oversized"] >= 1, states  # 10 MB: dropped before copying
            assert state["dropped"].get("unauthenticated", 0) >= 1, states  # forged
            assert len(state["identities"]) == 21  # unchanged
        assert converged(states)

        key_file = tmp_path / "swarm.key"
        key_file.write_bytes(KEY)
        key_file.chmod(0o600)
        query = subprocess.run(
            [
                str(REPO / ".venv" / "bin" / "tdsp"),
                "swarm",
                "query",
                "long hair, green t-shirt, blue jeans",
                "--transport",
                f"ros2:///{NAMESPACE}",
                "--key-file",
                str(key_file),
                "--timeout",
                "4",
                "--json",
            ],
            cwd=tmp_path,
            env=env,
            capture_output=True,
            text=True,
            timeout=60,
        )
        assert query.returncode == 0, query.stderr[-2000:]
        rows = json.loads(query.stdout)
        assert {row["robot"] for row in rows} == set(SCRIPTS)
        green = {row["cluster_id"] for row in rows}
        assert len(green) == 1  # every robot names the same identity for the green woman
        assert all("green" in row["summary"] for row in rows), rows
    finally:
        for robot in SCRIPTS:
            (dirs[robot] / "stop").touch()
        for proc in procs.values():
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
