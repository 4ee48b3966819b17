"""Architectural boundaries that must hold: the robot never sees the harness."""

from __future__ import annotations

import ast
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def imported_modules(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(), filename=str(path))
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
    return names


def test_robot_packages_never_import_hil() -> None:
    offenders = []
    for package in ("robot_runtime", "storage", "firmware_bridge"):
        for path in (REPO / package).rglob("*.py"):
            bad = {m for m in imported_modules(path) if m == "hil" or m.startswith("hil.")}
            if bad:
                offenders.append(f"{path.relative_to(REPO)}: {sorted(bad)}")
    assert offenders == []


def test_the_check_can_fail(tmp_path: Path) -> None:
    sample = tmp_path / "x.py"
    sample.write_text("from hil.world import state\nimport hil\n")
    assert {"hil.world", "hil"} <= imported_modules(sample)
