"""The sweep's results file, ``DIR/results.jsonl``: one JSON record per finished run.

Each record is the run's summary JSON plus its identity (``run_id``, ``condition``,
``scenario_sha``) and ``status`` (``ok`` or ``error``), appended and flushed as soon as
the run finishes, so a sweep killed at any point keeps every finished run.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any

from shipnav.errors import LogError

__all__ = ["RESULTS_FILE", "SPEC_FILE", "SUCCESS_PNG", "SUMMARY_JSON", "SUMMARY_MD", "dumps_record", "read_results"]

RESULTS_FILE = "results.jsonl"
SUMMARY_JSON = "summary.json"
SUMMARY_MD = "summary.md"
SUCCESS_PNG = "success_rate.png"
SPEC_FILE = "sweep.json"


def read_results(path: str | os.PathLike[str], *, repair: bool = False) -> list[dict[str, Any]]:
    """The records of a ``results.jsonl``, in file order.

    A last line without its newline is a record cut by a kill during the write: it is
    ignored (and cut off the file when ``repair``). Any other malformed line is a
    :class:`LogError` naming the file and line.
    """
    path = Path(path)
    if not path.exists():
        return []
    data = path.read_bytes()
    complete = data.rfind(b"\n") + 1
    if complete < len(data) and repair:
        with path.open("r+b") as fh:
            fh.truncate(complete)
    records = []
    for lineno, line in enumerate(data[:complete].splitlines(), start=1):
        if not line.strip():
            continue
        try:
            record = json.loads(line)
        except (json.JSONDecodeError, UnicodeDecodeError):
            raise LogError(f"{path}: line {lineno} is not a JSON record") from None
        if not isinstance(record, dict) or "run_id" not in record or "status" not in record:
            raise LogError(f"{path}: line {lineno} is not a sweep record (no run_id/status)")
        records.append(record)
    return records


def _default(value: Any) -> Any:
    if hasattr(value, "item"):  # numpy scalars
        return value.item()
    if isinstance(value, tuple):
        return list(value)
    raise TypeError(f"not JSON serialisable: {value!r}")


def dumps_record(record: dict[str, Any]) -> str:
    def clean(v: Any) -> Any:
        if isinstance(v, float) and not math.isfinite(v):
            return None
        if isinstance(v, dict):
            return {k: clean(x) for k, x in v.items()}
        if isinstance(v, (list, tuple)):
            return [clean(x) for x in v]
        return v

    return json.dumps(clean(record), default=_default, allow_nan=False)
