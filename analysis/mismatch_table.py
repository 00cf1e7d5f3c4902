"""The mismatch study's table (docs/mismatch.md) from the sweeps' own summaries.

Each cell of the study is one ``shipnav sweep`` (the commands are in docs/mismatch.md) whose
``summary.json`` this script reads; nothing is recomputed here. The NEES columns are the
closed loop's pooled mean NEES (3 dof; ``(!)`` where it leaves [0.5, 2] x 3). Cells may live in one folder
per cell (``ROOT/CELL/summary.json``, both estimators in one sweep) or one per estimator and
cell (``ROOT/ESTIMATOR/CELL/summary.json``). A cell that has not been run is listed as such.

Usage: ``python analysis/mismatch_table.py ROOT [--commit HASH]``; ``--commit`` names the code
the sweeps ran on when it is not the checkout's.
"""

from __future__ import annotations

import argparse
import json
import platform
from pathlib import Path

import provenance

CELLS = (
    "matched",
    "gps_noise_x2",
    "gps_bias_x2",
    "gps_tau_div3",
    "imu_noise_x2",
    "attitude_noise_x2",
    "tag_noise_x2",
    "tag_latency_100ms",
    "mass_plus20",
    "drag_x1p5",
    "deck_periods_plus30",
    "turn_x2",
)
ESTIMATORS = ("ekf", "fgo")


def _groups(root: Path, cell: str) -> dict[str, dict]:
    """Summary groups of a cell by estimator, from whichever layout holds them."""
    found: dict[str, dict] = {}
    for path in (root / cell / "summary.json", *(root / e / cell / "summary.json" for e in ESTIMATORS)):
        if path.is_file():
            for group in json.loads(path.read_text())["groups"]:
                found.setdefault(group["estimator"], group)
    return found


def _fmt(x: float | None, digits: int = 3) -> str:
    return "-" if x is None else f"{x:.{digits}f}"


NEES_RANGE = (0.5, 2.0)  # the study's criterion: the mean NEES within this multiple of its degrees of freedom


def _nees(group: dict, key: str) -> str:
    """The pooled mean NEES (``nees`` of the sweep summary), with ``(!)`` outside NEES_RANGE x dof."""
    entry = (group.get("nees") or {}).get(key) or {}
    mean = entry.get("mean")
    if mean is None:
        return "-"
    inside = NEES_RANGE[0] * entry["dof"] <= mean <= NEES_RANGE[1] * entry["dof"]
    return f"{mean:.2f}" + ("" if inside else " (!)")


def table(root: Path) -> list[str]:
    rows = [
        "| cell | estimator | runs | landed | crashed | other outcomes | touchdown error p95 (m) | stage-C relative RMS (m) "
        "| NEES relative | NEES quadrotor |",
        "| --- | --- | ---: | ---: | ---: | --- | ---: | ---: | ---: | ---: |",
    ]
    for cell in CELLS:
        groups = _groups(root, cell)
        for est in ESTIMATORS:
            g = groups.get(est)
            if g is None:
                rows.append(f"| {cell} | {est} | not run | | | | | | | |")
                continue
            outcomes = dict(g["outcomes"])
            landed, crashed = outcomes.pop("landed", 0), outcomes.pop("crashed", 0)
            other = ", ".join(f"{k} {v}" for k, v in sorted(outcomes.items())) or "-"
            n = g["n_runs"]  # finished runs; errors are counted apart
            p95 = g["touchdown"]["horizontal_error_m"]["p95"] if g["touchdown"]["n"] else None
            rms = g["rms_stage_c"]["relative_estimate_m"]["pooled"]
            rows.append(
                f"| {cell} | {est} | {n} | {landed} | {crashed} | {other} | {_fmt(p95)} | {_fmt(rms)} "
                f"| {_nees(g, 'relative_position')} | {_nees(g, 'quad_position')} |"
            )
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("root", type=Path, help="folder holding the study's sweeps")
    ap.add_argument("--commit", help="the commit the sweeps ran on (default: this checkout's)")
    args = ap.parse_args()
    commit = args.commit or provenance.commit()
    where = f"{platform.node()} ({platform.machine()}), {provenance.now_utc()}"
    print(f"Printed by `python analysis/mismatch_table.py` on {where}; sweeps run at {commit}.")
    print()
    print("\n".join(table(args.root)))


if __name__ == "__main__":
    main()
