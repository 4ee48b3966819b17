"""Which code made a run: the git commit of the project tree, for the grid's records.

A recorded grid cell (``docs/experiments/``) is reused by later grids, so its ``request.json``
names the commit that produced it (``"<hash>"``, ``"<hash>+dirty"`` when tracked files were
changed, ``"unknown"`` outside a git checkout). Changes under ``docs/`` do not count: a grid
records its finished cells there, and those must not mark the next cell's code as changed.
It is provenance, not a reuse key: a cell made by an older commit is still reused; re-run it
with ``--force`` after a change that moves its figures.
"""

from __future__ import annotations

import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def code_version(root: Path = ROOT) -> str:
    """The commit of ``root``'s checkout, ``+dirty`` if tracked files outside ``docs/`` differ
    from it."""
    try:
        head = subprocess.run(["git", "-C", str(root), "rev-parse", "--short=12", "HEAD"],
                              capture_output=True, text=True, timeout=10, check=True)
        status = subprocess.run(["git", "-C", str(root), "status", "--porcelain",
                                 "--untracked-files=no", "--", ".", ":(exclude)docs"],
                                capture_output=True, text=True, timeout=10, check=True)
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    commit = head.stdout.strip() or "unknown"
    return f"{commit}+dirty" if status.stdout.strip() else commit
