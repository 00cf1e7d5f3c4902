"""Print the landing table of docs/wind.md from `shipnav sweep` output directories.

Usage: python analysis/wind_table.py DIR [DIR ...]

Each DIR is a `shipnav sweep --out DIR` result (its results.jsonl), named in the first column.
One row per directory, scenario,
condition and estimator: runs, landed / crashed / timeout / aborted (and missed), touchdown
horizontal error p95, vertical speed relative to the deck p95 and the largest relative tilt at
touchdown (over the runs that touched the deck), the wind estimate's RMS per horizontal axis
(the summary's `wind_rms_mps`, pooled over runs as the sweep does) and the switch transient
(peak p50, runs settled, settling p50), with the commit, machine and date the table was printed
on. The sweep command of each row is in docs/wind.md beside it.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import provenance

from shipnav.evaluation.metrics import aggregate_phase_rms, percentiles

OUTCOMES = ("landed", "crashed", "timeout", "aborted", "missed")


def groups(directory: Path) -> list[tuple[tuple[str, str, str], list[dict]]]:
    """The finished runs of a sweep directory by (scenario, condition, estimator), sorted."""
    out: dict[tuple[str, str, str], list[dict]] = {}
    with open(directory / "results.jsonl") as fh:
        for line in fh:
            r = json.loads(line)
            if r.get("status") == "ok":
                out.setdefault((r["scenario"], r.get("condition_id") or "-", r["estimator"]), []).append(r)
    return sorted(out.items())


def condition_label(scenario: str, condition: str) -> str:
    """The scenario column's text: the scenario, and the condition where it is one of a grid."""
    return scenario + ("" if condition in ("-", "default", scenario) else f" ({condition})")


def rows(directory: Path) -> list[str]:
    out = []
    for (scenario, condition, estimator), runs in groups(directory):
        counts = {k: sum(1 for r in runs if r["outcome"] == k) for k in OUTCOMES}
        touch = [r["touchdown"] for r in runs if r["touchdown"].get("horizontal_error_m") is not None]
        h = percentiles((t["horizontal_error_m"] for t in touch), (95.0,))["p95"]
        v = percentiles((t["vertical_speed_mps"] for t in touch), (95.0,))["p95"]
        tilt = max((t["tilt_deg"] for t in touch), default=None)
        cells = " / ".join(str(counts[k]) for k in OUTCOMES)
        wind = aggregate_phase_rms({"w": {k: (r.get("wind_rms_mps") or {}).get(k) for k in ("east", "north")}} for r in runs).get("w", {})
        transients = [r["switch_transient"] for r in runs if (r.get("switch_transient") or {}).get("peak_m") is not None]
        settled = [t["settling_s"] for t in transients if t.get("settling_s") is not None]
        peak = percentiles((t["peak_m"] for t in transients), (50.0,))["p50"]
        settling = percentiles(settled, (50.0,))["p50"]

        def f(x: float | None, fmt: str = ".2f") -> str:
            return "-" if x is None else format(x, fmt)

        we, wn = (wind[k].pooled if k in wind else None for k in ("east", "north"))
        out.append(
            f"| {directory.name} | {condition_label(scenario, condition)} | {estimator} | {len(runs)} | {cells} | {f(h)} | {f(v)} "
            f"| {f(tilt, '.1f')} | {f(we)} / {f(wn)} | {f(peak)} | {len(settled)}/{len(transients)}, {f(settling, '.1f')} |"
        )
    return out


def main(argv: list[str]) -> int:
    if not argv:
        print(__doc__.strip().splitlines()[2], file=sys.stderr)
        return 2
    print(provenance.stamp())
    print()
    print(
        "| sweep | scenario | estimator | runs | landed / crashed / timeout / aborted / missed | touchdown error p95 (m) "
        "| vertical speed p95 (m/s) | max tilt (deg) | wind RMS E / N (m/s) | switch peak p50 (m) | settled, settling p50 (s) |"
    )
    print("| --- | --- | --- | ---: | --- | ---: | ---: | ---: | --- | ---: | --- |")
    for d in argv:
        for row in rows(Path(d)):
            print(row)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
