"""Print the wind observer's RMS error for several gust scales, on flights with perfect inputs (docs/decisions.md).

Usage: python analysis/wind_observer_fit.py SCENARIO:SEED [SCENARIO:SEED ...] [--gust 0.5,1,1.5,2,3] [--accel-bias]

Each flight is the mission flown on the `truth` oracle (`run_mission`); over its records, one
`shipnav.estimation.wind.WindObserver` per gust scale (`[estimator.wind] gust_std_mps`) is fed the
IMU with the true ground velocity (std 0.1 m/s assumed) and the true heading bias (so that
only the observer's own model is measured, not an estimator's velocity or heading); with `--accel-bias` also the
true accelerometer bias (as `fgo` hands its estimate). Printed: the
wind RMS per horizontal axis of E from 20 s after the start (`shipnav.metrics_core.wind_rms`),
with the commit, machine and date.
"""

from __future__ import annotations

import argparse

import numpy as np
import provenance

from shipnav.beliefs import belief_view
from shipnav.estimation.wind import WindObserver
from shipnav.io.scenario import load_scenario
from shipnav.metrics_core import wind_rms
from shipnav.overrides import apply_override
from shipnav.records import ImuSample, QuadTruth, SensorBiasTruth, WindTruth
from shipnav.sim.runner import run_mission

NS = 1_000_000_000


class _Records:
    """What ``run_mission`` writes to its log, kept in memory in order."""

    def __init__(self) -> None:
        self.records: list = []

    def write(self, record, *, topic: str | None = None) -> None:
        self.records.append(record)

    def write_static_tf(self, stamp_ns: int, T_Q_C) -> None:
        pass


def fly(scenario_name: str, seed: int, gusts: list[float], accel_bias: bool = False) -> dict[float, dict[str, float | None]]:
    scn = load_scenario(scenario_name)
    flight = _Records()
    run_mission(scn, estimator="truth", seed=seed, log=flight)
    observers = {g: WindObserver(belief_view(apply_override(scn, "estimator.wind.gust_std_mps", g)), estimate_heading=False) for g in gusts}
    series: dict[float, tuple[list, list, list, list]] = {g: ([], [], [], []) for g in gusts}
    quad = bias = None
    for r in flight.records:
        if isinstance(r, QuadTruth):
            quad = r
        elif isinstance(r, SensorBiasTruth):
            bias = r
        elif isinstance(r, ImuSample) and quad is not None and bias is not None:
            for obs in observers.values():
                if obs.add_imu(r.stamp_ns, r.specific_force_Q_mps2, r.R_E_Q_reported):
                    obs.update(
                        r.stamp_ns, quad.v_E_Q, np.eye(3) * 0.01, bias.heading_bias_rad, 0.0, bias.accel_bias_Q_mps2 if accel_bias else None
                    )
        elif isinstance(r, WindTruth):
            for g, obs in observers.items():
                w, P = obs.wind_at(r.stamp_ns)
                for column, value in zip(series[g], (r.stamp_ns / NS, w, P, r.wind_E_mps), strict=True):
                    column.append(value)
    return {g: wind_rms(*(np.array(c) for c in series[g])) for g in gusts}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument("flights", nargs="+", help="SCENARIO:SEED")
    parser.add_argument("--gust", default="0.5,1,1.5,2,3", help="comma list of gust_std_mps values")
    parser.add_argument("--accel-bias", action="store_true", help="hand the observer the true accelerometer bias too")
    args = parser.parse_args()
    gusts = [float(g) for g in args.gust.split(",")]
    print(provenance.stamp())
    print()
    print("| flight | " + " | ".join(f"gust {g:g} m/s: RMS E / N (m/s)" for g in gusts) + " |")
    print("| --- |" + " --- |" * len(gusts))
    for flight in args.flights:
        name, seed = flight.split(":")
        res = fly(name, int(seed), gusts, args.accel_bias)
        print(f"| {flight} | " + " | ".join(f"{res[g]['east']:.2f} / {res[g]['north']:.2f}" for g in gusts) + " |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
