"""Summary JSON files: written whole (temporary name, then rename), read back with checks."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from shipnav.errors import LogError

__all__ = ["read_summary", "write_summary"]


def write_summary(path: Path, summary: dict[str, Any]) -> None:
    """Write ``summary`` as JSON so that ``path`` is either absent or complete."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
    tmp.replace(path)


def read_summary(path: Path) -> dict[str, Any]:
    try:
        return json.loads(Path(path).read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise LogError(f"{path}: summary not found") from None
    except json.JSONDecodeError as exc:
        raise LogError(f"{path}: not a summary JSON file: {exc}") from None
