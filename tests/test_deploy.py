"""Deployment files: the systemd unit verifies, the example configuration is complete and valid."""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest
from pydantic import BaseModel

from robot_runtime.cli import main
from robot_runtime.config import DaemonConfig, load_config
from robot_runtime.daemon.memory import malloc_environment

REPO = Path(__file__).resolve().parents[1]
DEPLOY = REPO / "deploy"
UNIT = DEPLOY / "tdsp.service"
EXAMPLE = DEPLOY / "robot.example.toml"


def unit_directives(text: str) -> dict[str, list[str]]:
    directives: dict[str, list[str]] = {}
    for line in text.splitlines():
        line = line.strip()
        if line and not line.startswith(("#", ";", "[")) and "=" in line:
            key, value = line.split("=", 1)
            directives.setdefault(key.strip(), []).append(value.strip())
    return directives


def systemd_analyze() -> str:
    path = shutil.which("systemd-analyze")
    if path is None:
        pytest.fail(
            "systemd-analyze is missing: install the Debian package `systemd` (the Makefile's "
            "install step must add it) to verify deploy/tdsp.service"
        )
    return path


def verify(unit_text: str, tmp_path: Path) -> subprocess.CompletedProcess[str]:
    """``systemd-analyze verify`` on a copy whose executables point at this checkout's venv."""
    tdsp = Path(sys.executable).with_name("tdsp")
    assert tdsp.exists(), f"{tdsp} missing: pip install -e . first"
    unit = tmp_path / "tdsp.service"
    unit.write_text(unit_text.replace("/opt/tdsp/venv/bin/tdsp", str(tdsp)))
    return subprocess.run(
        [systemd_analyze(), "verify", str(unit)], capture_output=True, text=True, timeout=60
    )


def test_unit_passes_systemd_analyze_verify(tmp_path: Path) -> None:
    result = verify(UNIT.read_text(), tmp_path)
    assert result.returncode == 0, result.stderr
    complaints = [line for line in result.stderr.splitlines() if "tdsp.service" in line]
    assert complaints == []


def test_verify_catches_a_broken_unit(tmp_path: Path) -> None:
    broken = UNIT.read_text().replace("Type=notify", "Type=notfy")
    result = verify(broken, tmp_path)
    assert result.returncode != 0 or "notfy" in result.stderr


def test_unit_has_the_required_settings() -> None:
    unit = unit_directives(UNIT.read_text())
    expected = {
        "Type": "notify",
        "Restart": "on-failure",
        "User": "tdsp",
        "StateDirectory": "tdsp",
        "RuntimeDirectory": "tdsp",
        "ProtectSystem": "strict",
        "NoNewPrivileges": "yes",
    }
    for key, value in expected.items():
        assert unit.get(key) == [value], key
    assert int(unit["WatchdogSec"][0]) > 0
    assert int(unit["StartLimitBurst"][0]) > 0 and int(unit["StartLimitIntervalSec"][0]) > 0
    assert set(unit["SupplementaryGroups"][0].split()) >= {"dialout", "video"}
    assert "check-config /etc/tdsp/robot.toml" in unit["ExecStartPre"][0]
    assert unit["ExecStart"][0].endswith("run --config /etc/tdsp/robot.toml")
    assert "TDSP_MODELS_DIR=/var/lib/tdsp/models" in unit["Environment"]


def test_unit_sets_malloc_as_the_daemon_does() -> None:
    environment = dict(pair.split("=", 1) for line in unit_directives(UNIT.read_text())
                       ["Environment"] for pair in line.split())
    for name, value in malloc_environment().items():
        assert environment.get(name) == value, name


def test_unit_directories_match_the_configuration_defaults() -> None:
    config = DaemonConfig()
    assert config.robot.data_dir == "/var/lib/tdsp"  # StateDirectory=tdsp
    assert Path(config.query.socket).parent == Path("/run/tdsp")  # RuntimeDirectory=tdsp


def test_example_configuration_passes_check_config(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["check-config", str(EXAMPLE)]) == 0
    assert "ok" in capsys.readouterr().out
    assert load_config(EXAMPLE).base.url == "serial:///dev/tdsp-base?baud=115200"


def model_keys(model: BaseModel, prefix: str) -> set[str]:
    keys = set()
    for name in type(model).model_fields:
        value = getattr(model, name)
        if isinstance(value, BaseModel):
            keys |= model_keys(value, f"{prefix}{name}.")
        else:
            keys.add(f"{prefix}{name}")
    return keys


def toml_keys(table: dict, prefix: str = "") -> set[str]:
    keys = set()
    for name, value in table.items():
        if isinstance(value, dict):
            keys |= toml_keys(value, f"{prefix}{name}.")
        else:
            keys.add(f"{prefix}{name}")
    return keys


def test_example_is_what_the_generator_writes() -> None:
    done = subprocess.run([sys.executable, str(DEPLOY / "gen_example_config.py")],
                          capture_output=True, text=True, check=True)
    assert done.stdout == EXAMPLE.read_text(), (
        "deploy/robot.example.toml drifted from the code: regenerate it with "
        "`.venv/bin/python deploy/gen_example_config.py > deploy/robot.example.toml`")


def test_example_documents_every_key() -> None:
    text = EXAMPLE.read_text()
    present = toml_keys(tomllib.loads(text))
    missing = sorted(model_keys(DaemonConfig(), "") - present)
    assert missing == [], (
        f"deploy/robot.example.toml lacks {missing}: regenerate it with "
        "`.venv/bin/python deploy/gen_example_config.py > deploy/robot.example.toml`"
    )
    lines = text.splitlines()
    for index, line in enumerate(lines):
        if re.match(r"^[a-z_]+ = ", line):
            assert lines[index - 1].startswith("#"), f"undocumented key: {line}"


def test_install_script_dry_run() -> None:
    script = DEPLOY / "install-robot.sh"
    subprocess.run(["bash", "-n", str(script)], check=True, timeout=30)
    result = subprocess.run(
        ["bash", str(script), "--dry-run", "--udev"], capture_output=True, text=True, timeout=60
    )
    assert result.returncode == 0, result.stderr
    for step in (
        "useradd --system",
        "usermod -a -G dialout,video tdsp",
        "install -d -m 0750 -o tdsp -g tdsp /var/lib/tdsp",
        "python3 -m venv /opt/tdsp/venv",
        "check-config /etc/tdsp/robot.toml",
        "models prepare --calibration /var/lib/tdsp/calibration --out /var/lib/tdsp/models",
        "hil render fifty-people --robot 0 --frames 240",
        "/etc/systemd/system/tdsp.service",
        "systemctl enable tdsp.service",
        "/etc/udev/rules.d/99-tdsp-base.rules",
    ):
        assert step in result.stdout, step
    bad = subprocess.run(["bash", str(script), "--bogus"], capture_output=True, timeout=30)
    assert bad.returncode == 2


def test_udev_rule_names_the_device_the_example_uses() -> None:
    rules = [
        line
        for line in (DEPLOY / "99-tdsp-base.rules").read_text().splitlines()
        if line.strip() and not line.startswith("#")
    ]
    assert rules and all("SUBSYSTEM==" in line and "SYMLINK+=" in line for line in rules)
    assert any('SYMLINK+="tdsp-base"' in line and 'GROUP="dialout"' in line for line in rules)
