"""Reproduce the paper's results: Figs. 4-7 and Table I from the paper scenario, and the indoor tracking RMS.

1. Flies the ``paper`` scenario once (``--seed``, estimator ``--estimator``, default ekf) to
   ``OUT/paper.mcap`` and writes Figs. 4-7 and Table I (``shipnav plot``'s figures) into ``OUT/paper/``.
2. Flies the ``indoor`` scenario (the paper's experiment: a hand-moved 15 cm tag tracked from
   about 2 m with a 22 Hz camera) for ``--indoor-seeds`` seeds and prints the tracking RMS of
   the tag in the BFI frame, x and y separately, over the stage-C samples (track and descend):
   the true ``P_r = R_E^{Q'} (P_s - P_E)``, paper Sec. VI, beside the paper's 0.3195 m (x) and
   0.5886 m (y). Writes ``OUT/indoor_tracking.md`` and the first seed's figures into ``OUT/indoor/``.

Usage: ``python analysis/reproduce_paper.py [--out out/reproduce_paper] [--seed 0] [--indoor-seeds 5]``
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from shipnav.evaluation.plots import write_paper_figures
from shipnav.evaluation.series import load_series, phase_at
from shipnav.io.mcap_log import LogWriter
from shipnav.io.scenario import dump_scenario, load_scenario
from shipnav.sim.runner import run_mission

PAPER_INDOOR_RMS_M = (0.3195, 0.5886)


def fly(scenario: str, estimator: str, seed: int, path: Path) -> dict:
    scn = load_scenario(scenario)
    with LogWriter(path, force=True, scenario_toml=dump_scenario(scn), metadata={"estimator": estimator}) as log:
        result = run_mission(scn, estimator=estimator, seed=seed, log=log)
    return result.summary()


def tracking_rms_xy(path: Path) -> tuple[float, float, float, int]:
    """RMS of the true pad position in BFI, x and y, over the stage-C estimate stamps; and the stage-C time."""
    series = load_series(path)
    nav = series.nav_arrays()
    t = nav["t_s"]
    sel = np.isin(phase_at(series.phases, t), ["track", "descend"])
    if not np.any(sel):
        return float("nan"), float("nan"), 0.0, 0
    rel = series.true_relative_at(t[sel])
    rms = np.sqrt(np.mean(rel[:, :2] ** 2, axis=0))
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 0.0
    return float(rms[0]), float(rms[1]), dt * int(np.sum(sel)), int(np.sum(sel))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("out/reproduce_paper"))
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--estimator", default="ekf")
    ap.add_argument("--indoor-seeds", type=int, default=5)
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)

    log = args.out / "paper.mcap"
    summary = fly("paper", args.estimator, args.seed, log)
    result = write_paper_figures(load_series(log), args.out / "paper")
    phases = ", ".join(f"{p['name']} {p['start_s']:.1f}-{p['end_s']:.1f} s" for p in summary["phases"])
    print(f"paper scenario, {args.estimator}, seed {args.seed}: {summary['outcome']} at {summary['sim_time_s']:.1f} s; {phases}")
    acquire = next((p for p in summary["phases"] if p["name"] == "acquire"), None)
    if acquire is not None:
        print(f"acquisition lasted {acquire['end_s'] - acquire['start_s']:.1f} s (paper: 4.4 s; relative tracking began at 39.8 s)")
    print("Table I (per-stage RMS):")
    print(result.table_markdown, end="")
    for f in result.files:
        print(f"  {f}")

    rows = []
    for seed in range(args.indoor_seeds):
        path = args.out / f"indoor_s{seed}.mcap"
        s = fly("indoor", args.estimator, seed, path)
        x, y, t_c, _ = tracking_rms_xy(path)
        rows.append((seed, s["outcome"], x, y, t_c))
        if seed == 0:
            write_paper_figures(load_series(path), args.out / "indoor")
    xs = np.array([r[2] for r in rows])
    ys = np.array([r[3] for r in rows])
    lines = [
        f"Indoor tracking RMS of the tag in BFI ({args.estimator}, {len(rows)} seeds, stage-C samples):",
        "",
        "| seed | outcome | stage-C time (s) | RMS x (m) | RMS y (m) |",
        "| --- | --- | --- | --- | --- |",
        *(f"| {seed} | {outcome} | {t_c:.1f} | {x:.4f} | {y:.4f} |" for seed, outcome, x, y, t_c in rows),
        f"| pooled | | | {np.sqrt(np.nanmean(xs**2)):.4f} | {np.sqrt(np.nanmean(ys**2)):.4f} |",
        f"| paper (Sec. VI) | | | {PAPER_INDOOR_RMS_M[0]:.4f} | {PAPER_INDOOR_RMS_M[1]:.4f} |",
        "",
        "The indoor pole motion (random_walk: 0.35 m std, 6 s period per axis) is shipnav's choice: the paper does not",
        "say how the pole was moved, so the comparison is of magnitude, not a reproduction of the same motion.",
    ]
    text = "\n".join(lines) + "\n"
    (args.out / "indoor_tracking.md").write_text(text)
    print()
    print(text, end="")


if __name__ == "__main__":
    main()
