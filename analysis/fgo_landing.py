"""Closed loop with ``fgo`` vs ``ekf`` on the same seeds: landing rate, touchdown error, CPU per mission.

    python analysis/fgo_landing.py --seeds 10 --workers 2

Each seed flies the same scenario (same wind, sensor noise and ship) once with each
estimator (shipnav.sim.runner.run_mission). Prints one line per seed and the paired
totals: missions landed by each, seeds where only one of them landed, Wilson 95%
intervals, the median horizontal touchdown error and the wall time per simulated second.
"""

from __future__ import annotations

import argparse
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from shipnav.evaluation.metrics import wilson_interval
from shipnav.io.scenario import load_scenario
from shipnav.sim.runner import run_mission


def one(job: tuple[str, str, int]) -> tuple[str, int, dict, float]:
    scenario_name, estimator, seed = job
    t0 = time.process_time()
    summary = run_mission(load_scenario(scenario_name), estimator=estimator, seed=seed).summary()
    return estimator, seed, summary, time.process_time() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="paper")
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--first-seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    seeds = list(range(args.first_seed, args.first_seed + args.seeds))
    jobs = [(args.scenario, est, s) for s in seeds for est in ("fgo", "ekf")]
    with ProcessPoolExecutor(args.workers) as pool:
        results = {(est, s): (summ, cpu) for est, s, summ, cpu in pool.map(one, jobs)}
    print(f"scenario {args.scenario}, seeds {seeds[0]}-{seeds[-1]}")
    print("seed  ekf outcome  (t_s, err_m)      fgo outcome  (t_s, err_m)      fgo cpu/sim-s")
    for s in seeds:
        cells = []
        for est in ("ekf", "fgo"):
            summ, _ = results[(est, s)]
            td = summ.get("touchdown") or {}
            err = td.get("horizontal_error_m")
            cells.append(f"{summ['outcome']:8s} ({summ['sim_time_s']:5.0f}, {err if err is None else round(err, 2)!s:>5})")
        summ, cpu = results[("fgo", s)]
        print(f"{s:4d}  {cells[0]:28s} {cells[1]:28s} {cpu / max(summ['sim_time_s'], 1e-9):.3f}")
    for est in ("ekf", "fgo"):
        landed = [s for s in seeds if results[(est, s)][0]["landed"]]
        lo, hi = wilson_interval(len(landed), len(seeds))
        errs = [results[(est, s)][0]["touchdown"]["horizontal_error_m"] for s in landed]
        cpu = sum(results[(est, s)][1] for s in seeds)
        sim = sum(results[(est, s)][0]["sim_time_s"] for s in seeds)
        med = f"{np.median(errs):.2f} m" if errs else "n/a"
        print(
            f"{est}: landed {len(landed)}/{len(seeds)} (Wilson 95% {lo:.0%}-{hi:.0%}), median touchdown error {med}, "
            f"{sim / cpu:.1f}x real time (CPU)"
        )
    only = {
        est: [s for s in seeds if results[(est, s)][0]["landed"] and not results[("fgo" if est == "ekf" else "ekf", s)][0]["landed"]]
        for est in ("ekf", "fgo")
    }
    print(f"landed only with ekf: {only['ekf']}; only with fgo: {only['fgo']}")


if __name__ == "__main__":
    main()
