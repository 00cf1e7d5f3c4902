"""The estimators' attitude propagation over a real ROS bag's IMU, against the bag's own orientation.

On ``../shared/data/ros1/test2.bag`` (a wheeled robot, ``sensor_msgs/Imu`` at 50 Hz with the
IMU's own orientation), read through :func:`shipnav.io.logs.open_log`, the gyro is integrated
the way fgo does between keyframes (gtsam's preintegration with fgo's own IMU parameters,
the trapezoid of :func:`shipnav.estimation.graph.imu.held_sample`, zero initial bias) from the
logged orientation at the start of each window, and the attitude at the window's end is compared
with the logged one: the error angle of ``R_logged^T R_propagated``, and its tilt and yaw parts.
Windows: fgo's keyframe interval (``estimator.fgo.keyframe_rate_hz``), 1 s, 10 s and the whole
bag (dead reckoning from the first sample). It prints a Markdown table (with commit, machine and
date) and writes the figure ``--figure``.

Usage: ``python analysis/real_logs_ros.py [--bag ../shared/data/ros1/test2.bag] [--figure docs/figures/real_ros1_test2.png]``
"""

from __future__ import annotations

import argparse
from pathlib import Path

import gtsam
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from shipnav.config import Scenario
from shipnav.estimation.graph.imu import held_sample
from shipnav.estimation.graph.noise import GraphNoise
from shipnav.io.logs import open_log
from shipnav.records import ImuSample

NS = 1e-9


def _angle_deg(R: np.ndarray) -> float:
    return float(np.degrees(np.arccos(np.clip((np.trace(R) - 1.0) / 2.0, -1.0, 1.0))))


def _tilt_yaw_deg(R_log: np.ndarray, R_prop: np.ndarray) -> tuple[float, float]:
    z_log, z_prop = R_log[:, 2], R_prop[:, 2]
    tilt = float(np.degrees(np.arccos(np.clip(z_log @ z_prop, -1.0, 1.0))))
    yaw = float(np.degrees(np.angle(np.exp(1j * (np.arctan2(R_prop[1, 0], R_prop[0, 0]) - np.arctan2(R_log[1, 0], R_log[0, 0]))))))
    return tilt, yaw


def propagate(imus: list[ImuSample], window_s: float | None, params: gtsam.PreintegrationParams, integration: str) -> np.ndarray:
    """``[(t_s, angle, tilt, yaw), ...]`` (deg) at each sample: the propagation error since its window's start."""
    bias = gtsam.imuBias.ConstantBias()
    out = []
    start = 0
    pim = gtsam.PreintegratedImuMeasurements(params, bias)
    for i in range(1, len(imus)):
        t0 = imus[start].stamp_ns
        if window_s is not None and (imus[i].stamp_ns - t0) * NS > window_s + 1e-9:
            start = i - 1
            pim = gtsam.PreintegratedImuMeasurements(params, bias)
        f, w = held_sample(imus[i - 1], imus[i], integration)
        pim.integrateMeasurement(f, w, (imus[i].stamp_ns - imus[i - 1].stamp_ns) * NS)
        R_prop = imus[start].R_E_Q_reported @ pim.deltaRij().matrix()
        R_log = imus[i].R_E_Q_reported
        out.append((imus[i].stamp_ns * NS, _angle_deg(R_log.T @ R_prop), *_tilt_yaw_deg(R_log, R_prop)))
    return np.array(out)


def _stamp() -> str:
    import provenance  # this folder's sibling module (imported here: the tests load this script by its path)

    return provenance.stamp()


def main() -> None:
    here = Path(__file__).resolve().parents[1]
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bag", type=Path, default=here / ".." / "shared" / "data" / "ros1" / "test2.bag")
    ap.add_argument("--figure", type=Path, default=None, help="write the figure here (PNG)")
    args = ap.parse_args()
    with open_log(args.bag) as log:
        imus = [r for r in log.records() if isinstance(r, ImuSample)]
        dropped = dict(log.dropped)
    sc = Scenario()
    noise = GraphNoise.from_scenario(sc)
    integration = sc.estimator.fgo.imu_integration
    kf_s = 1.0 / sc.estimator.fgo.keyframe_rate_hz
    rate = (len(imus) - 1) / ((imus[-1].stamp_ns - imus[0].stamp_ns) * NS)
    windows = {f"fgo keyframe ({kf_s:g} s)": kf_s, "1 s": 1.0, "10 s": 10.0, "whole bag": None}
    print(f"# {args.bag.name}: {len(imus)} IMU samples at {rate:.1f} Hz over {(imus[-1].stamp_ns - imus[0].stamp_ns) * NS:.1f} s")
    print(f"{_stamp()}; reader notes: {dropped or 'none'}")
    print()
    print("| window | RMS error (deg) | max error (deg) | RMS tilt (deg) | RMS yaw (deg) |")
    print("| --- | --- | --- | --- | --- |")
    results = {}
    for name, w in windows.items():
        e = propagate(imus, w, noise.imu_params, integration)
        results[name] = e
        rms = [float(np.sqrt(np.mean(e[:, k] ** 2))) for k in (1, 2, 3)]
        print(f"| {name} | {rms[0]:.3f} | {e[:, 1].max():.3f} | {rms[1]:.3f} | {rms[2]:.3f} |")
    if args.figure is not None:
        fig, ax = plt.subplots(figsize=(8, 3.5))
        t0 = imus[0].stamp_ns * NS
        for name, e in results.items():
            ax.plot(e[:, 0] - t0, e[:, 1], lw=0.8, label=name)
        ax.set_yscale("log")
        ax.set_xlabel("time in bag (s)")
        ax.set_ylabel("attitude error (deg)")
        ax.axhline(1.0, color="k", lw=0.6, ls="--")
        ax.set_title(f"{args.bag.name}: gyro propagation (fgo's preintegration) vs the bag's orientation")
        ax.legend(fontsize=8)
        fig.tight_layout()
        args.figure.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(args.figure, dpi=120)
        print(f"\nfigure: {args.figure}")


if __name__ == "__main__":
    main()
