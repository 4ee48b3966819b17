"""deploy/ against the real daemon: the example configuration and the unit's timing run it.

``deploy/robot.example.toml`` is started as it is, apart from what names this machine's devices
and paths (camera, base, data and socket paths) and the detector (the example's ``int8`` needs
``tdsp models prepare``; the packaged fp32 one is used), with the environment the unit sets and
``WATCHDOG_USEC`` from its ``WatchdogSec``: READY must come within ``TimeoutStartSec``,
watchdog pings at least every ``WatchdogSec``, and SIGTERM must end it within
``TimeoutStopSec``. The example's swarm exchange (ROS 2) runs too, on loopback.
"""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest

from tests.support.daemon_rig import REPO, DaemonRig

DEPLOY = REPO / "deploy"
ROS_DOMAIN = "94"


def unit_settings() -> dict[str, str]:
    settings: dict[str, str] = {}
    for line in (DEPLOY / "tdsp.service").read_text().splitlines():
        line = line.strip()
        if line and not line.startswith(("#", ";", "[")) and "=" in line:
            key, value = line.split("=", 1)
            settings[key] = (settings[key] + " " + value) if key == "Environment" and key in \
                settings else value
    return settings


def unit_environment(settings: dict[str, str]) -> dict[str, str]:
    env = dict(item.split("=", 1) for item in settings.get("Environment", "").split())
    env.pop("TDSP_MODELS_DIR", None)  # /var/lib/tdsp/models does not exist here
    env.update(OMP_NUM_THREADS="1", ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               ROS_DOMAIN_ID=ROS_DOMAIN)
    return env


def example_config() -> dict:
    config = tomllib.loads((DEPLOY / "robot.example.toml").read_text())
    config["detector"]["model"] = "fp32"
    return config


@pytest.mark.ros2
@pytest.mark.timeout(240)
def test_example_config_runs_under_the_units_timing(vtest_path: Path) -> None:
    pytest.importorskip("rclpy")
    settings = unit_settings()
    watchdog_s = float(settings["WatchdogSec"])
    example = example_config()
    exchange = {key: example["exchange"][key] for key in ("enabled", "transport")}
    assert exchange["enabled"], "the example takes part in the swarm exchange"
    with DaemonRig(vtest_path, {"exchange": exchange}, base_config=example) as rig:
        rig.data_dir.mkdir(parents=True)
        key_path = rig.data_dir / example["exchange"]["swarm_key_file"]
        key_path.write_bytes(b"k" * 32)
        key_path.chmod(0o600)
        rig.start(watchdog_usec=int(watchdog_s * 1e6), env=unit_environment(settings))
        ready_s = rig.wait_for("READY=1", float(settings["TimeoutStartSec"]))
        rig.wait_for("WATCHDOG=1", 3 * watchdog_s, count=2)
        pings = [ready_s, *rig.notified("WATCHDOG=1")]
        gaps = [b - a for a, b in zip(pings, pings[1:], strict=False)]
        assert max(gaps) < watchdog_s, f"watchdog gaps {gaps} against WatchdogSec={watchdog_s}"
        stats = rig.daemon_stats()
        assert "exchange" in stats and stats["base"]["state"] == "connected"
        assert rig.terminate(timeout_s=float(settings["TimeoutStopSec"])) == 0, rig.log()


@pytest.mark.timeout(120)
def test_missing_swarm_key_fails_fast_and_says_which_key(vtest_path: Path) -> None:
    """A robot installed without the swarm's key file: a clear error, not a hang (systemd then
    gives up after StartLimitBurst tries)."""
    example = example_config()
    exchange = {key: example["exchange"][key] for key in ("enabled", "transport")}
    with DaemonRig(vtest_path, {"exchange": exchange}, base_config=example) as rig:
        rig.start(env={"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST", "ROS_DOMAIN_ID": ROS_DOMAIN})
        assert rig.process is not None
        assert rig.process.wait(timeout=100) != 0
        assert "exchange.swarm_key_file" in rig.log()
        assert not rig.notified("READY=1")
