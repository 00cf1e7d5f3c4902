"""An estimator's relative height over a heaving deck: its errors against the truth and their NEES, measured and coasting.

Usage: ``python analysis/deck_nees.py LOG.mcap [LOG ...] [--estimator ekf|fgo] [--set KEY=VALUE ...] [--below 3.0]``.

Runs the estimator (``ekf`` by default) once over each log's measurements with the log's recorded scenario (``--set``
overrides it, e.g. ``estimator.ekf.deck_heave_period_s=0`` for the filter without its heave
model) and samples its estimate every 0.1 s while it reports the relative estimate valid and the
pad is less than ``--below`` metres below the vehicle. Each sample is "measured" (the height's
std at most 3 cm: a tag was fused a moment ago) or "coasting" (more), and for each kind it prints
the RMS and largest error of the relative height, the RMS error of the relative climb rate, and
their mean NEES (1 dof each: 1 is consistent, above it overconfident). The truth is the log's
``/truth/quad`` and ``/truth/ship``. The input logs are only read.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import provenance

from shipnav.errors import ShipnavError
from shipnav.estimation.base import create_estimator
from shipnav.evaluation.offline import replay, scenario_of
from shipnav.io.mcap_log import LogReader
from shipnav.overrides import apply_override, parse_overrides
from shipnav.records import AttitudeCommand, GpsFix, GpsVelocity, ImuSample, QuadTruth, ShipTruth, TagDetections

NS = 1_000_000_000
MEASURED_STD_M = 0.03


def _samples(path: Path, overrides: list[str], below_m: float, estimator: str = "ekf") -> list[tuple[bool, float, float, float, float]]:
    """``(coasting, dz, dvz, var_z, var_vz)`` of the estimator's relative height and climb rate, every 0.1 s."""
    with LogReader(path) as reader:
        records = list(reader.records())
        scenario = scenario_of(reader)
    for key, value in parse_overrides(overrides):
        scenario = apply_override(scenario, key, value)
    meas = [r for r in records if isinstance(r, (ImuSample, GpsFix, GpsVelocity, TagDetections, AttitudeCommand))]
    quad = {r.stamp_ns: r for r in records if isinstance(r, QuadTruth)}
    ship = {r.stamp_ns: r for r in records if isinstance(r, ShipTruth)}
    stamps = sorted(t for t in quad if t in ship)
    query, last = [], -NS
    for t in stamps:
        if t - last >= NS // 10:
            query.append(t)
            last = t
    out = []
    for t, est in zip(query, replay(create_estimator(estimator, scenario), meas, query), strict=True):
        if est is None or not est.relative_valid or -est.p_Qp_M[2] > below_m:
            continue
        q, s = quad[t], ship[t]
        dz = float(est.p_Qp_M[2] - (s.T_E_M.p[2] - q.T_E_Q.p[2]))
        dvz = float(est.v_Qp_M[2] - (s.v_E_M[2] - q.v_E_Q[2]))
        var_z, var_vz = float(est.cov_relative[2, 2]), float(est.cov_relative[5, 5])
        out.append((var_z > MEASURED_STD_M**2, dz, dvz, var_z, var_vz))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("logs", nargs="+", type=Path)
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="scenario override (TOML value)")
    ap.add_argument("--below", type=float, default=3.0, help="only while the pad is less than this far below, m")
    ap.add_argument("--estimator", default="ekf", help="estimator to replay (default ekf)")
    args = ap.parse_args()
    rows = []
    for path in args.logs:
        try:
            rows += _samples(path, args.set, args.below, args.estimator)
        except ShipnavError as exc:
            ap.error(str(exc))
    print(provenance.stamp())
    print(f"{len(args.logs)} logs, {args.estimator}, overrides: {' '.join(args.set) or 'none'}")
    a = np.array(rows, dtype=float).reshape(-1, 5)
    for name, coasting in (("measured", False), ("coasting", True)):
        b = a[a[:, 0] == float(coasting)]
        if not len(b):
            print(f"{name}: no samples")
            continue
        print(
            f"{name}: {len(b)} samples, height error RMS {np.sqrt(np.mean(b[:, 1] ** 2)):.3f} m (largest {np.abs(b[:, 1]).max():.2f} m), "
            f"climb-rate error RMS {np.sqrt(np.mean(b[:, 2] ** 2)):.3f} m/s, NEES height {np.mean(b[:, 1] ** 2 / b[:, 3]):.2f}, "
            f"climb rate {np.mean(b[:, 2] ** 2 / b[:, 4]):.2f}"
        )


if __name__ == "__main__":
    main()
