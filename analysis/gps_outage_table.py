"""Print the GPS-outage tables of docs/estimators.md from `shipnav sweep` output directories.

Usage: python analysis/gps_outage_table.py DIR [DIR ...]

Each DIR is a `shipnav sweep --out DIR` result (its results.jsonl), named in the first column.
Two tables, one row per directory, scenario, condition and estimator: the landing table of
analysis/wind_table.py (outcomes, touchdown p95s), then the error of the height above the pad
that stages A-B fly on (the summary's per-phase `rms.height_m`, pooled over the runs as
sqrt(mean of the runs' RMS^2), with the number of runs that had the phase) in the rendezvous
(the phase the 30 s outage of `gps_outage` falls in) and in the acquisition, and the worst run's
rendezvous RMS. With the commit, machine and date the tables were printed on.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import wind_table

PHASES = ("rendezvous", "acquire")


def height_rows(directory: Path) -> list[str]:
    out = []
    for (scenario, condition, estimator), runs in wind_table.groups(directory):
        cells = []
        for phase in PHASES:
            values = [v for r in runs if (v := ((r.get("rms") or {}).get(phase) or {}).get("height_m")) is not None]
            pooled = math.sqrt(sum(v * v for v in values) / len(values)) if values else None
            cells.append("-" if pooled is None else f"{pooled:.2f} ({len(values)})")
        worst = max((v for r in runs if (v := ((r.get("rms") or {}).get("rendezvous") or {}).get("height_m")) is not None), default=None)
        cells.append("-" if worst is None else f"{worst:.2f}")
        out.append(
            f"| {directory.name} | {wind_table.condition_label(scenario, condition)} | {estimator} | {len(runs)} | {' | '.join(cells)} |"
        )
    return out


def main(argv: list[str]) -> int:
    if not argv:
        print(__doc__.strip().splitlines()[2], file=sys.stderr)
        return 2
    wind_table.main(argv)  # the commit line and the landing table
    print()
    print("| sweep | scenario | estimator | runs | height error RMS, rendezvous (m) | acquire (m) | worst run, rendezvous (m) |")
    print("| --- | --- | --- | ---: | ---: | ---: | ---: |")
    for d in argv:
        for row in height_rows(Path(d)):
            print(row)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
