"""ekf and fgo on the two PX4 ULogs of ../shared/data/px4: horizontal position against EKF2, GPS and the simulator's truth.

For each log it runs ``shipnav estimate LOG -e NAME`` (through
:func:`shipnav.evaluation.offline.run_estimator_over_log`, IMU + GPS + the autopilot's attitude,
no ship, no tags) into ``OUT/``, then forms the horizontal and vertical RMS of the estimates'
``p_E_Q`` against EKF2's track (``vehicle_local_position`` + ``vehicle_attitude``), the 3D GPS
fixes, and, where the log has it, the simulator's ground truth (``*_groundtruth``), each
interpolated at the estimate stamps inside its own span, through
:func:`shipnav.evaluation.compare.run_metrics`: the figures of ``shipnav compare --reference ekf2``
(``--reference vehicle_gps_position``, the log's truth). It prints a Markdown table (with the
commit, machine and date) and writes one figure per log to ``--figures``.

Usage: ``python analysis/real_logs_px4.py [--data ../shared/data/px4] [--out out/real_logs_px4] [--figures docs/figures]``
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from shipnav.evaluation.compare import run_metrics
from shipnav.evaluation.offline import run_estimator_over_log
from shipnav.evaluation.series import load_series
from shipnav.frames import geodetic_to_enu
from shipnav.io.mcap_log import read_records
from shipnav.io.reference import reference_track
from shipnav.io.ulog import UlogReader
from shipnav.records import GpsFix, NavEstimate, QuadTruth

LOGS = {
    "sample_px4_events.ulg": "px4_events",
    "sample_logging_tagged_and_default_params.ulg": "px4_tagged",
}
ESTIMATORS = ("ekf", "fgo")
NS = 1e-9


def _track(records: list, what: type) -> tuple[np.ndarray, np.ndarray]:
    rs = [r for r in records if isinstance(r, what)]
    if what is QuadTruth:
        return np.array([r.stamp_ns for r in rs]) * NS, np.array([r.T_E_Q.p for r in rs]).reshape(-1, 3)
    return np.array([r.stamp_ns for r in rs]) * NS, np.array([r.p_E_Q for r in rs]).reshape(-1, 3)


def _at(t: np.ndarray, ts: np.ndarray, p: np.ndarray) -> np.ndarray:
    return np.stack([np.interp(t, ts, p[:, k]) for k in range(3)], axis=1)


def _errors(t: np.ndarray, p: np.ndarray, ref: tuple[np.ndarray, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Stamps inside the reference's span and the errors there."""
    tr, pr = ref
    if len(tr) < 2:
        return np.zeros(0), np.zeros((0, 3))
    m = (t >= tr[0]) & (t <= tr[-1])
    return t[m], p[m] - _at(t[m], tr, pr)


def _stamp() -> str:
    import provenance  # this folder's sibling module

    return provenance.stamp()


def main() -> None:
    here = Path(__file__).resolve().parents[1]
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=here / ".." / "shared" / "data" / "px4")
    ap.add_argument("--out", type=Path, default=Path("out/real_logs_px4"))
    ap.add_argument("--figures", type=Path, default=here / "docs" / "figures")
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    args.figures.mkdir(parents=True, exist_ok=True)
    rows = []
    for name, short in LOGS.items():
        log = args.data / name
        if not log.is_file():
            print(f"{log}: absent, skipped")
            continue
        reader = UlogReader(log)
        t0 = reader.start_ns * NS
        refs: dict[str, tuple[np.ndarray, np.ndarray]] = {"EKF2": _track(reference_track(log, "ekf2"), QuadTruth)}
        base = list(reader.records())
        fixes = [r for r in base if isinstance(r, GpsFix)]
        refs["GPS"] = (
            np.array([r.stamp_ns for r in fixes]) * NS,
            np.array([geodetic_to_enu(r.lat_deg, r.lon_deg, r.alt_m, reader.datum) for r in fixes]).reshape(-1, 3),
        )
        truth = _track(base, QuadTruth)
        series = {"EKF2": load_series(log, reference="ekf2"), "GPS": load_series(log, reference=reader.role_topics()["gps"])}
        if len(truth[0]):
            refs["truth"] = truth
            series["truth"] = load_series(log)
        fig, (ax_xy, ax_up, ax_err) = plt.subplots(1, 3, figsize=(12.0, 3.6), dpi=80)
        for label, (tr, pr) in refs.items():
            style = {"EKF2": "k-", "GPS": "c.", "truth": "g--"}[label]
            ax_xy.plot(pr[:, 0], pr[:, 1], style, ms=2, lw=1, label=label)
            if label != "truth":  # the truth's altitude is not comparable on this log (see the table)
                ax_up.plot(tr - t0, pr[:, 2], style, ms=2, lw=1, label=label)
        for est in ESTIMATORS:
            out = args.out / f"{short}_{est}.mcap"
            run_estimator_over_log(log, est, out, force=True)
            t, p = _track(read_records(out), NavEstimate)
            ax_xy.plot(p[:, 0], p[:, 1], "-", lw=1, label=est)
            ax_up.plot(t - t0, p[:, 2], "-", lw=1, label=est)
            nav = [r for r in read_records(out) if isinstance(r, NavEstimate)]
            for label in refs:  # the figures of shipnav compare --reference ekf2 (vehicle_gps_position, ...)
                metrics, arrays = run_metrics(series[label], nav)
                keep = np.isfinite(arrays["quad_horizontal_m"])
                te, e_h = arrays["t_s"][keep], arrays["quad_horizontal_m"][keep]
                h, v = metrics["overall"]["quad_horizontal_m"], metrics["overall"]["quad_vertical_m"]
                # the simulator's ground-truth altitude is not the GPS's on this SITL build (0 m against 488 m): horizontal only
                v_text = "n/a" if label == "truth" else f"{v:.3f}"
                rows.append(f"| {name} | {est} | {label} | {len(te)} | {te[-1] - te[0] if len(te) else 0:.1f} | {h:.3f} | {v_text} |")
                if label == ("truth" if "truth" in refs else "EKF2"):
                    ax_err.plot(te - t0, e_h, lw=1, label=f"{est} vs {label}")
        te, e = _errors(refs["GPS"][0], refs["GPS"][1], refs["truth" if "truth" in refs else "EKF2"])
        ax_err.plot(te - t0, np.hypot(e[:, 0], e[:, 1]), "c.", ms=2, label=f"GPS vs {'truth' if 'truth' in refs else 'EKF2'}")
        ax_xy.set(xlabel="east [m]", ylabel="north [m]", title=name)
        ax_xy.axis("equal")
        ax_xy.legend(fontsize=7)
        ax_up.set(xlabel="time since log start [s]", ylabel="up [m]")
        ax_up.legend(fontsize=7)
        ax_err.set(xlabel="time since log start [s]", ylabel="horizontal error [m]")
        ax_err.legend(fontsize=7)
        fig.tight_layout()
        png = args.figures / f"real_{short}.png"
        fig.savefig(png)
        plt.close(fig)
        print(f"{png}: {png.stat().st_size} bytes; dropped by the reader: {reader.dropped}")
    print()
    print(_stamp())
    print()
    print("| log | estimator | against | samples | span [s] | horizontal RMS [m] | vertical RMS [m] |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    print("\n".join(rows))


if __name__ == "__main__":
    main()
