"""The provenance line the analysis scripts print with their figures: commit, machine and date.

The scripts of this folder import it as a sibling module (``python analysis/SCRIPT.py`` puts
the folder on ``sys.path``).
"""

from __future__ import annotations

import datetime
import platform
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def commit() -> str:
    """The checkout's commit (short hash), marked when tracked files differ from it; ``unknown`` outside git."""
    try:
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=ROOT, capture_output=True, text=True).stdout
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return head + (" (with uncommitted changes)" if dirty.strip() else "")


def now_utc() -> str:
    return f"{datetime.datetime.now(datetime.UTC):%Y-%m-%d %H:%M} UTC"


def stamp() -> str:
    """``commit C, host (machine, python), YYYY-MM-DD HH:MM UTC``."""
    return f"commit {commit()}, {platform.node()} ({platform.machine()}, {platform.python_version()}), {now_utc()}"
