"""Benchmark and variant study of the paper's EKF (shipnav.estimation.ekf): prints its figures.

1. Cost per IMU sample (inertial + BFI prediction + attitude buffer), per ``estimate()`` and
   per tag frame (0 and 0.3 s latency: late frames replay the history).
2. BFI prediction input, ``relative_prediction = "accelerometer"`` vs ``"thrust"``: relative
   position RMS against the truth on the seeded kinematic generator of the tests (wind
   [3, -4, 0.2] m/s, 10 m, 0.5 s latency-free and tag coasting), and in the closed-loop
   paper mission (``shipnav.sim.runner.run_mission``) when the world is available.

Run: ``python analysis/bench_ekf.py`` (about a minute on one core).
"""

from __future__ import annotations

import dataclasses
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "estimation"))
from ekf_synthetic import SynthConfig, generate, run

from shipnav.config import Scenario
from shipnav.estimation.ekf import EkfEstimator
from shipnav.records import ImuSample, TagDetections

NS = 1_000_000_000


def with_mode(scenario: Scenario, mode: str) -> Scenario:
    ekf = dataclasses.replace(scenario.estimator.ekf, relative_prediction=mode)
    return dataclasses.replace(scenario, estimator=dataclasses.replace(scenario.estimator, ekf=ekf))


def timing() -> None:
    for latency in (0.0, 0.3):
        synth = generate(SynthConfig(duration_s=20.0, seed=1, latency_s=latency))
        est = EkfEstimator(Scenario())
        t_imu, t_est, t_tag = [], [], []
        for rec in synth.records:
            t0 = time.perf_counter()
            est.process(rec)
            dt = time.perf_counter() - t0
            if isinstance(rec, ImuSample):
                t_imu.append(dt)
                t0 = time.perf_counter()
                est.estimate(rec.stamp_ns + 25_000_000)
                t_est.append(time.perf_counter() - t0)
            elif isinstance(rec, TagDetections) and rec.detections:
                t_tag.append(dt)
        print(
            f"latency {latency:.1f} s: IMU sample {1e6 * np.median(t_imu):.1f} us (median), {1e6 * np.mean(t_imu):.1f} us (mean); "
            f"estimate() {1e6 * np.median(t_est):.1f} us; tag frame (2 tags) {1e6 * np.median(t_tag):.0f} us (median)"
        )


def rms_xy(trace, synth, after_s: float = 1.0) -> float:
    sel = trace.valid & (synth.t_ns[trace.idx] > after_s * NS)
    e = trace.p_Qp_M[sel, :2] - synth.p_Qp_M[trace.idx[sel], :2]
    return float(np.sqrt((e**2).sum(1).mean()))


def variants_synthetic() -> None:
    cases = {
        "6 m, still air": dict(altitude_m=6.0),
        "10 m, wind [3,-4,0.2]": dict(altitude_m=10.0, wind_E=(3.0, -4.0, 0.2)),
        "10 m, wind, tag lost 0.8 s in 2": dict(
            altitude_m=10.0, wind_E=(3.0, -4.0, 0.2), occlusions_s=tuple((a + 1.2, a + 2.0) for a in range(0, 20, 2))
        ),
        "10 m, wind, 0.3 s latency": dict(altitude_m=10.0, wind_E=(3.0, -4.0, 0.2), latency_s=0.3),
    }
    for name, kw in cases.items():
        out = []
        for mode in ("accelerometer", "thrust"):
            vals = []
            for seed in range(3):
                synth = generate(SynthConfig(duration_s=20.0, seed=100 + seed, **kw))
                vals.append(rms_xy(run(EkfEstimator(with_mode(Scenario(), mode)), synth, every=5), synth))
            out.append(f"{mode} {np.mean(vals):.3f} m")
        print(f"synthetic, {name}: horizontal relative RMS (3 seeds): " + ", ".join(out))


def variants_closed_loop() -> None:
    try:
        from shipnav.io.scenario import load_scenario
        from shipnav.sim.runner import run_mission
    except ImportError as exc:
        print(f"closed loop: skipped ({exc})")
        return
    paper = load_scenario("paper")
    for mode in ("accelerometer", "thrust"):
        for seed in range(2):
            res = run_mission(with_mode(paper, mode), estimator="ekf", seed=seed).summary()
            rel = {k: v.get("relative_estimate_m") for k, v in res["rms"].items() if v.get("relative_estimate_m") is not None}
            print(f"closed loop paper, {mode}, seed {seed}: outcome {res['outcome']}, relative estimate RMS by phase {rel}")


if __name__ == "__main__":
    timing()
    variants_synthetic()
    variants_closed_loop()
