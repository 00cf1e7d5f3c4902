"""Several estimators over the same logs: error metrics against truth, tables and plots (``shipnav compare``).

Each estimator is run offline over each log's measurements
(:func:`shipnav.evaluation.offline.run_estimator_over_log`, the same code path as
``shipnav estimate``); its estimates are written to ``DIR/estimates/<log>.<estimator>.mcap``
and compared with the log's truth topics. Notation (docs/paper.md "Frames"): E is ENU, Q the
quadrotor body, Qp the body-fixed inertial frame (BFI, the paper's Q'), M the landing pad.

Metrics of one run (:func:`run_metrics`), per mission phase and over the whole log:

- relative position in BFI (paper: ``P_r = R_E^{Q'} (P_s - P_E)``): horizontal RMS
  :math:`\\sqrt{\\frac1N\\sum_k |\\bar P_{r,k} - \\bar P^{true}_{r,k}|^2}` and vertical RMS,
  over the samples where the estimate is ``relative_valid``, and the share of valid samples;
- the GPS-only relative baseline :math:`\\bar y_{g,s} - \\bar y_{g,Q} - (\\bar P_s - \\bar P_E)`
  (the paper's Fig. 5 comparison; it does not depend on the estimator);
- inertial estimates: quadrotor ``p_E_Q`` and ship (its GPS antenna sits at the pad,
  ``p_E_S`` vs the pad's ``T_E_M`` position), horizontal and vertical RMS;
- heading bias :math:`b_\\psi` (wrapped difference, deg) and the GPS biases :math:`b_P`
  (horizontal norm, m);
- the wind estimate against ``/truth/wind``: the error per horizontal axis of E
  (``wind_east_mps``, ``wind_north_mps``) from 20 s after the first estimate, where the wind is
  estimated (:func:`~shipnav.metrics_core.wind_errors`; ``wind_rms_mps`` is the run summary's
  figure, :func:`~shipnav.metrics_core.wind_rms`), and its NEES (2 dof, ``cov_wind``);
- NEES (:func:`shipnav.metrics_core.nees`) of the relative position (3 dof, the
  position block of ``cov_relative``), the quadrotor position (3 dof, ``cov_quad``) and the
  heading bias (1 dof): the mean over the run with its chi-square 95% band
  (:func:`~shipnav.metrics_core.nees_band`) and the share of samples inside the
  one-sample band. Successive samples of one run are correlated, so the band of N samples
  (``band``) is far narrower than it should be; ``band_effective`` is the band of the
  effective sample size ``n_eff`` (:func:`~shipnav.metrics_core.effective_sample_size`),
  the one to test a run's mean against. Pooled over logs, ``n_eff`` adds up (the logs are
  independent) and ``runs_in_effective_band`` counts the logs whose mean is inside their own.

Per log (not per estimator): touchdown (from the last truth samples: the CG in the pad
frame, :math:`p_M = T_{E}^{M}{}^{-1} p_E`, horizontal offset, vertical speed relative to the
pad, tilt relative to the deck; only when the feet are at the deck), time of the first tag
detection, time to first tag after the acquire phase began, and the acquisition duration.

Metrics that need truth are ``None`` with a reason in ``unavailable`` on logs without it. With a
reference track (``reference``: PX4's EKF2, an Odometry topic; :mod:`shipnav.io.reference`) the
quadrotor figures are measured against it instead (inside its span), labelled ``reference: TOPIC``,
and the relative and ship figures are unavailable.
A log that lacks a topic an estimator needs gives an error entry naming the topic and the
estimator; the other estimators and logs go on.
"""

from __future__ import annotations

import json
import math
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from shipnav.config import Scenario
from shipnav.errors import LogError, ShipnavError, UsageError
from shipnav.evaluation.metrics import aggregate_phase_rms, percentiles, rms, rms_by_phase
from shipnav.evaluation.offline import run_estimator_over_log, scenario_of
from shipnav.evaluation.series import NS, RunSeries, load_series, phase_at
from shipnav.evaluation.workers import run_pool
from shipnav.io.log_source import read_status
from shipnav.io.logs import open_log
from shipnav.io.ros_convert import ROLE_TOPICS
from shipnav.metrics_core import NO_NEES, nees_summary, pool_nees, touchdown_state, wind_errors, wind_rms
from shipnav.overrides import apply_override
from shipnav.records import NavEstimate, SensorBiasTruth

__all__ = [
    "REQUIRED_ROLES",
    "CompareResult",
    "compare_logs",
    "log_facts",
    "missing_topics",
    "read_bias_truth",
    "run_metrics",
    "touchdown_from_series",
]

#: Roles (topics, see :data:`shipnav.io.ros_convert.ROLE_TOPICS`) each estimator cannot run without.
#: Every estimator propagates on the IMU; without tag detections they still run (GPS/IMU only).
REQUIRED_ROLES: dict[str, tuple[str, ...]] = {"ekf": ("imu",), "fgo": ("imu",), "fgo-batch": ("imu",)}
STAGE_C = ("track", "descend")
NO_TRUTH = "no truth topics (/truth/quad, /truth/ship) in the log"

TABLE_RMS_KEYS = ("stage_c_relative_horizontal_m", "stage_c_relative_vertical_m", "quad_horizontal_m", "ship_horizontal_m")
RMS_KEYS = (
    "relative_horizontal_m",
    "relative_vertical_m",
    "quad_horizontal_m",
    "quad_vertical_m",
    "ship_horizontal_m",
    "ship_vertical_m",
    "heading_bias_deg",
    "gps_bias_quad_m",
    "gps_bias_ship_m",
)


def missing_topics(present: Sequence[str], estimator: str, topic_map: dict[str, str] | None = None) -> list[str]:
    """The topics ``estimator`` needs (:data:`REQUIRED_ROLES`) that are not among ``present``."""
    roles = {**ROLE_TOPICS, **(topic_map or {})}
    return [f"{roles[r]} ({r})" for r in REQUIRED_ROLES.get(estimator, ("imu",)) if roles[r] not in present]


def _wrap(a: np.ndarray) -> np.ndarray:
    return (a + np.pi) % (2.0 * np.pi) - np.pi


@dataclass(slots=True)
class BiasTruth:
    """True sensor biases against time (from ``/truth/biases``)."""

    t_s: np.ndarray
    heading_rad: np.ndarray
    gps_quad_E_m: np.ndarray
    gps_ship_E_m: np.ndarray

    @classmethod
    def from_records(cls, records: Sequence[SensorBiasTruth]) -> BiasTruth | None:
        if not records:
            return None
        return cls(
            np.array([r.stamp_ns / NS for r in records]),
            np.array([r.heading_bias_rad for r in records]),
            np.array([r.gps_bias_quad_E_m for r in records]).reshape(-1, 3),
            np.array([r.gps_bias_ship_E_m for r in records]).reshape(-1, 3),
        )

    def at(self, t_s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        def interp(a: np.ndarray) -> np.ndarray:
            return np.stack([np.interp(t_s, self.t_s, a[:, k]) for k in range(a.shape[1])], axis=1)

        return np.interp(t_s, self.t_s, np.unwrap(self.heading_rad)), interp(self.gps_quad_E_m), interp(self.gps_ship_E_m)


def touchdown_from_series(series: RunSeries, leg_height_m: float | None = None, contact_tolerance_m: float = 0.05) -> dict[str, Any]:
    """Touchdown figures from a log's truth.

    A simulated log holds the truth at the contact instant (a ``touchdown`` phase record and the
    quadrotor and ship truth stamped with it); the figures are then
    :func:`~shipnav.metrics_core.touchdown_state`'s, the closed-loop summary's own. Otherwise they
    are rebuilt from the last truth samples:

    The CG in the pad frame ``p_M = R_E_M^T (p_E_Q - p_E_M)``; contact is taken to have happened
    when the log ends with the CG within ``leg_height_m + contact_tolerance_m`` of the deck (the
    runner stops at contact and fixes the vehicle to the deck). Horizontal error ``|p_M[:2]|``,
    vertical speed ``|dp_M/dt|_z`` over the last whole truth interval before ``p_M`` froze
    (one truth period earlier than contact), tilt: angle between the body z axis and the deck normal.
    ``leg_height_m`` is the log's ``touchdown.leg_height_m`` (default: the default scenario's).
    """
    if leg_height_m is None:
        leg_height_m = Scenario().touchdown.leg_height_m
    if not series.has_truth:
        return {"contact": None, "unavailable": NO_TRUTH}
    if series.contact is not None:  # the simulator's truth at the contact instant: the runner's own figures
        state = touchdown_state(*series.contact)
        return {
            "contact": True,
            "t_s": series.contact[0].stamp_ns / NS,
            "height_m": float(state.p_M_m[2]),
            "horizontal_error_m": state.horizontal_error_m,
            "vertical_speed_mps": state.vertical_speed_mps,
            "tilt_deg": state.tilt_deg,
        }
    # a log without the contact instant (recorded before it was logged): rebuilt from its last truth samples
    quad, ship = series.quad, series.ship
    assert quad is not None and ship is not None
    # The pad pose at the quadrotor's last stamps (the vehicle is fixed to the deck after contact,
    # so p_M stops changing there: the relative velocity is that of the last interval that moved).
    t = quad.t_s[-12:]
    p_E_M, R_E_M = ship.p_at(t), ship.R_at(t)
    p_M = np.einsum("nji,nj->ni", R_E_M, quad.p[-12:] - p_E_M)
    if len(t) < 2:
        return {"contact": None, "unavailable": "too few truth samples at the end of the log"}
    steps = np.linalg.norm(np.diff(p_M, axis=0), axis=1)
    moving = np.flatnonzero(steps > 1e-6)
    # The last interval that moved ends at contact part-way through; the one before is free flight.
    k = int(moving[-1]) if moving.size > 1 else (int(moving[-1]) + 1 if moving.size else len(t) - 1)
    v_rel_M = (p_M[k] - p_M[k - 1]) / (t[k] - t[k - 1])
    z_Q_in_M = R_E_M[-1].T @ quad.R[-1][:, 2]
    tilt_deg = float(np.degrees(np.arccos(np.clip(z_Q_in_M[2], -1.0, 1.0))))
    contact = bool(p_M[-1, 2] <= leg_height_m + contact_tolerance_m)
    out: dict[str, Any] = {"contact": contact, "t_s": float(t[k]), "height_m": float(p_M[-1, 2])}
    if contact:
        out.update(horizontal_error_m=float(np.hypot(p_M[-1, 0], p_M[-1, 1])), vertical_speed_mps=float(abs(v_rel_M[2])), tilt_deg=tilt_deg)
    return out


def log_facts(series: RunSeries, leg_height_m: float | None = None) -> dict[str, Any]:
    """Estimator-independent figures of one log: touchdown, first tag, acquisition, GPS-only baseline."""
    starts = {name: t for t, name in reversed(series.phases)}  # first start of each phase
    first_tag = float(series.tag_t_s[0]) if len(series.tag_t_s) else None
    acquire = starts.get("acquire")
    track = starts.get("track")
    return {
        "log": str(series.path),
        "truth": series.has_truth,
        "reference": series.reference,
        "duration_s": series.end_s,
        "phases": [[t, name] for t, name in series.phases],
        "first_tag_s": first_tag,
        "time_to_first_tag_s": None if first_tag is None or acquire is None else max(0.0, first_tag - acquire),
        "acquisition_duration_s": None if acquire is None or track is None or track < acquire else track - acquire,
        "touchdown": touchdown_from_series(series, leg_height_m),
    }


def run_metrics(
    series: RunSeries, nav: Sequence[NavEstimate], biases: BiasTruth | None = None
) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """The metrics of one estimator's estimates ``nav`` against the truth in ``series`` (module docstring).

    Returns the JSON-ready metrics and the time series behind them (``t_s``, errors, NEES),
    which the plots use.
    """
    if not nav:
        return {"n_estimates": 0, "phases": {}, "overall": {}, "nees": {}, "unavailable": "the estimator gave no estimate"}, {}
    t = np.array([e.stamp_ns / NS for e in nav])
    valid = np.array([e.relative_valid for e in nav], dtype=bool)
    base: dict[str, Any] = {"n_estimates": len(nav), "relative_valid_fraction": float(np.mean(valid))}
    if not series.has_quad_truth:
        return {**base, "phases": {}, "overall": {}, "nees": {}, "unavailable": NO_TRUTH}, {"t_s": t}
    assert series.quad is not None
    if series.reference is not None:
        base["against"] = series.truth_label
    p_q = np.array([e.p_E_Q for e in nav]).reshape(-1, 3)
    inertial = np.array([e.inertial_valid for e in nav], dtype=bool)
    e_q = p_q - series.quad.p_at(t)
    # inertial_valid is the ekf's ship filter's state: on a log without ship GPS (a reference) only the track's span counts
    e_q[~series.quad.covers(t) | (~inertial if series.has_truth else False)] = np.nan
    unavailable: dict[str, str] = {}
    if series.has_truth:
        assert series.ship is not None
        p_rel = np.array([e.p_Qp_M for e in nav]).reshape(-1, 3)
        p_s = np.array([e.p_E_S for e in nav]).reshape(-1, 3)
        e_rel = p_rel - series.true_relative_at(t)
        e_rel[~valid] = np.nan
        e_s = p_s - series.ship.p_at(t)
        e_s[~inertial] = np.nan
    else:  # a reference: the quadrotor's track only
        e_rel = np.full((len(t), 3), np.nan)
        e_s = np.full((len(t), 3), np.nan)
        unavailable["relative"] = unavailable["ship"] = (
            f"no ship truth: errors are against {series.truth_label}, the quadrotor's track only"
        )
    err: dict[str, np.ndarray] = {
        "relative_horizontal_m": np.hypot(e_rel[:, 0], e_rel[:, 1]),
        "relative_vertical_m": e_rel[:, 2],
        "quad_horizontal_m": np.hypot(e_q[:, 0], e_q[:, 1]),
        "quad_vertical_m": e_q[:, 2],
        "ship_horizontal_m": np.hypot(e_s[:, 0], e_s[:, 1]),
        "ship_vertical_m": e_s[:, 2],
    }
    hb_est = np.array([e.heading_bias_rad for e in nav])
    hb_var = np.array([e.heading_bias_var_rad2 for e in nav])
    hb_true = np.full(len(t), np.nan)
    if biases is not None:
        hb_true, gq_true, gs_true = biases.at(t)
        gq_est = np.array([e.gps_bias_quad_E_m for e in nav]).reshape(-1, 3)
        gs_est = np.array([e.gps_bias_ship_E_m for e in nav]).reshape(-1, 3)
        err["heading_bias_deg"] = np.degrees(_wrap(hb_est - hb_true))
        err["gps_bias_quad_m"] = np.hypot(*(gq_est - gq_true)[:, :2].T)
        err["gps_bias_ship_m"] = np.hypot(*(gs_est - gs_true)[:, :2].T)
    else:
        for k in ("heading_bias_deg", "gps_bias_quad_m", "gps_bias_ship_m"):
            err[k] = np.full(len(t), np.nan)
        unavailable["biases"] = "no /truth/biases topic in the log"
    err["gps_relative_horizontal_m"] = series.gps_relative_error_at(t)
    wind_true = series.true_wind_at(t)
    wind_est = np.array([e.wind_E_mps for e in nav]).reshape(-1, 3)
    cov_wind = np.array([e.cov_wind for e in nav]).reshape(-1, 3, 3)
    e_wind = np.full((len(t), 2), np.nan) if wind_true is None else wind_errors(t, wind_est, cov_wind, wind_true)
    err["wind_east_mps"], err["wind_north_mps"] = e_wind[:, 0], e_wind[:, 1]
    if wind_true is None:
        unavailable["wind"] = "no /truth/wind topic in the log"

    phase = phase_at(series.phases, t)
    phases = rms_by_phase(phase, err)
    for name, row in phases.items():
        row["relative_valid_fraction"] = float(np.mean(valid[phase == name]))
    stage_c = np.isin(phase, STAGE_C)
    overall: dict[str, float | None] = {k: rms(v) for k, v in err.items()}
    overall["stage_c_relative_horizontal_m"] = rms(err["relative_horizontal_m"][stage_c])
    overall["stage_c_relative_vertical_m"] = rms(err["relative_vertical_m"][stage_c])

    cov_rel = np.array([e.cov_relative for e in nav]).reshape(-1, 6, 6)[:, :3, :3]
    cov_q = np.array([e.cov_quad for e in nav]).reshape(-1, 6, 6)[:, :3, :3]
    nees_rel = nees_summary(np.where(valid[:, None], e_rel, np.nan), cov_rel)
    nees_q = nees_summary(e_q, cov_q)
    nees_w = nees_summary(e_wind, cov_wind[:, :2, :2])
    nees_h = (
        nees_summary(_wrap(hb_est - hb_true)[:, None], hb_var[:, None, None])
        if biases is not None
        else NO_NEES | {"dof": 1, "values": np.zeros(0)}
    )
    series_out = {
        "t_s": t,
        "phase": phase,
        "valid": valid,
        "heading_bias_est_rad": hb_est,
        "heading_bias_var_rad2": hb_var,
        "heading_bias_true_rad": hb_true,
        "nees_relative_t_s": t[nees_rel["keep"]] if "keep" in nees_rel else np.zeros(0),
        "nees_relative": nees_rel["values"],
        "wind_est_E_mps": wind_est,
        "wind_std_E_mps": np.sqrt(np.maximum(np.diagonal(cov_wind, axis1=1, axis2=2), 0.0)),
        "wind_true_E_mps": np.full((len(t), 3), np.nan) if wind_true is None else wind_true,
        **err,
    }
    strip = ("values", "keep")
    metrics = {
        **base,
        "phases": phases,
        "overall": overall,
        "nees": {
            "relative_position": {k: v for k, v in nees_rel.items() if k not in strip},
            "quad_position": {k: v for k, v in nees_q.items() if k not in strip},
            "heading_bias": {k: v for k, v in nees_h.items() if k not in strip},
            "wind": {k: v for k, v in nees_w.items() if k not in strip},
        },
        "wind_rms_mps": wind_rms(t, wind_est, cov_wind, wind_true)
        if wind_true is not None
        else {"east": None, "north": None, "after_s": None},
    }
    if unavailable:
        metrics["unavailable"] = unavailable
    return metrics, series_out


def read_bias_truth(path: str | os.PathLike[str]) -> BiasTruth | None:
    """The sensor-bias truth of a log (``/truth/biases``), interpolated by :meth:`BiasTruth.at`; None without it."""
    path = Path(path)
    with open_log(path) as reader:
        topic = ROLE_TOPICS["bias_truth"]
        if topic not in reader.topics():
            return None
        return BiasTruth.from_records([r for r in reader.records(topics=[topic]) if isinstance(r, SensorBiasTruth)])


_read_biases = read_bias_truth  # the name the tests import


def _read_nav(path: Path) -> list[NavEstimate]:
    with open_log(path) as reader:
        return [r for r in reader.records(topics=[ROLE_TOPICS["estimate"]]) if isinstance(r, NavEstimate)]


def _estimate_path(out_dir: Path, log: Path, index: int, estimator: str) -> Path:
    return out_dir / "estimates" / f"{index:03d}_{log.stem}.{estimator}.mcap"


def _process_log(
    index: int,
    log: str,
    estimators: Sequence[str],
    out_dir: str,
    rate_hz: float,
    leg_height_m: float | None,
    overrides: Sequence[tuple[str, Any]] = (),
    final_dir: str | None = None,
    allow_damaged: bool = False,
    reference: str | None = None,
    topic_map: dict[str, str] | None = None,
    imu_rotation: np.ndarray | None = None,
) -> dict[str, Any]:
    """One log: every estimator over it, the metrics of each (a worker's task; returns picklable data).

    Estimates are written under ``out_dir`` and reported under ``final_dir`` (where ``out_dir``
    is renamed to when the comparison is complete; default ``out_dir``).
    """
    path, out = Path(log), Path(out_dir)
    final = Path(final_dir) if final_dir is not None else out
    result: dict[str, Any] = {"index": index, "log": log, "runs": {}, "series": {}}
    try:
        with open_log(path, allow_damaged=allow_damaged) as reader:
            present = list(reader.topics())
            log_roles = dict(getattr(reader, "role_topics", dict)())  # a ULog's topics for the roles
            result["input_status"] = read_status(reader).to_dict()
            recorded = scenario_of(reader)
        series = load_series(path, allow_damaged=allow_damaged, reference=reference)
        biases = read_bias_truth(path)
    except ShipnavError as exc:
        result["error"] = str(exc)
        return result
    result["facts"] = log_facts(series, recorded.touchdown.leg_height_m if leg_height_m is None else leg_height_m)
    result["facts"]["scenario"] = recorded.scenario.name
    for name in estimators:
        missing = missing_topics(present, name, {**log_roles, **(topic_map or {})})
        if missing:
            needs = ", ".join(missing)
            result["runs"][name] = {"status": "error", "error": f"{path}: estimator {name} needs topic {needs}, which the log lacks"}
            continue
        est_path = _estimate_path(out, path, index, name)
        try:
            run = run_estimator_over_log(
                path,
                name,
                est_path,
                rate_hz=rate_hz,
                force=True,
                overrides=overrides,
                allow_damaged=allow_damaged,
                topic_map=topic_map,
                imu_rotation=imu_rotation,
            )
            nav = _read_nav(est_path)
        except ShipnavError as exc:
            result["runs"][name] = {"status": "error", "error": f"{path}: estimator {name}: {exc}"}
            continue
        metrics, arrays = run_metrics(series, nav, biases)
        rtf = run.log_duration_s / run.wall_s if run.wall_s > 0 else None
        result["runs"][name] = {
            "status": "ok",
            "estimates": str(final / est_path.relative_to(out)),
            "wall_s": run.wall_s,
            "realtime_factor": rtf,
            "warnings": list(run.warnings),
            "events": run.event_counts,
            **metrics,
        }
        result["series"][name] = arrays
    return result


@dataclass(slots=True)
class CompareResult:
    """What ``compare_logs`` wrote and found."""

    out_dir: Path
    metrics: dict[str, Any]
    table_markdown: str
    files: list[Path] = field(default_factory=list)
    errors: list[str] = field(default_factory=list)
    wall_s: float = 0.0


def _aggregate(per_log: list[dict[str, Any]], estimators: Sequence[str]) -> dict[str, Any]:
    """Pool per-run figures over logs, per estimator (RMS pooled as in aggregate_phase_rms)."""
    out: dict[str, Any] = {}
    for name in estimators:
        runs = [r["runs"][name] for r in per_log if r.get("runs", {}).get(name, {}).get("status") == "ok"]
        with_truth = [r for r in runs if r.get("overall")]
        phase_rms = aggregate_phase_rms([r["phases"] for r in with_truth])
        overall = aggregate_phase_rms([{"overall": r["overall"]} for r in with_truth]).get("overall", {})
        nees_out: dict[str, Any] = {}
        for key in ("relative_position", "quad_position", "heading_bias", "wind"):
            nees_out[key] = pool_nees([r["nees"].get(key, {}) for r in with_truth])
        out[name] = {
            "runs_ok": len(runs),
            "runs_with_truth": len(with_truth),
            "phases": {p: {m: v.to_dict() for m, v in ms.items()} for p, ms in phase_rms.items()},
            "overall": {m: v.to_dict() for m, v in overall.items()},
            "nees": nees_out,
            "wall_s_total": sum(r["wall_s"] for r in runs),
            "realtime_factor_median": percentiles([r["realtime_factor"] for r in runs], (50.0,))["p50"],
        }
    facts = [r["facts"] for r in per_log if "facts" in r]
    tds = [f["touchdown"] for f in facts if f["touchdown"].get("contact")]
    out["_logs"] = {
        "n": len(per_log),
        "with_truth": sum(1 for f in facts if f["truth"]),
        "reference": next((f["reference"] for f in facts if f.get("reference")), None),
        "touchdowns": len(tds),
        "touchdown_horizontal_error_m": percentiles([t["horizontal_error_m"] for t in tds]),
        "touchdown_vertical_speed_mps": percentiles([t["vertical_speed_mps"] for t in tds]),
        "time_to_first_tag_s": percentiles([f["time_to_first_tag_s"] for f in facts]),
        "acquisition_duration_s": percentiles([f["acquisition_duration_s"] for f in facts]),
    }
    return out


def _fmt(v: float | None, spec: str = ".3f") -> str:
    return "n/a" if v is None or (isinstance(v, float) and not math.isfinite(v)) else format(v, spec)


def markdown_table(summary: dict[str, Any], estimators: Sequence[str]) -> str:
    """The comparison table (pooled over logs): one row per estimator plus the GPS-only baseline."""
    lines = [
        "| estimator | runs | stage-C rel. horiz. RMS (m) | stage-C rel. vert. RMS (m) | quad horiz. RMS (m) | ship horiz. RMS (m) "
        "| heading bias RMS (deg) | quad GPS bias RMS (m) | rel. NEES mean [95% band] | rel. NEES band of N_eff (logs inside) "
        "| rel. NEES in 1-sample band | x real time | wind RMS E / N (m/s) |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]

    def pooled(row: dict[str, Any], key: str) -> float | None:
        return row.get(key, {}).get("pooled")

    for name in estimators:
        s = summary[name]
        o = s["overall"]
        nr = s["nees"]["relative_position"]
        band = "" if nr.get("band") is None else f" [{nr['band'][0]:.2f}, {nr['band'][1]:.2f}]"
        cells = [
            name,
            str(s["runs_ok"]),
            *(_fmt(pooled(o, k)) for k in TABLE_RMS_KEYS),
            _fmt(pooled(o, "heading_bias_deg"), ".2f"),
            _fmt(pooled(o, "gps_bias_quad_m")),
            _fmt(nr.get("mean"), ".2f") + band,
            "n/a"
            if nr.get("band_effective") is None
            else f"[{nr['band_effective'][0]:.2f}, {nr['band_effective'][1]:.2f}] ({nr['runs_in_effective_band']}/{nr['runs']})",
            _fmt(nr.get("fraction_in_sample_band"), ".2f"),
            _fmt(s["realtime_factor_median"], ".1f"),
            f"{_fmt(pooled(o, 'wind_east_mps'), '.2f')} / {_fmt(pooled(o, 'wind_north_mps'), '.2f')}",
        ]
        lines.append("| " + " | ".join(cells) + " |")
    first = next((summary[n] for n in estimators if summary[n]["runs_with_truth"]), None)
    if first is not None:
        lines.append(
            f"| GPS-only | {first['runs_with_truth']} | {_fmt(first['overall'].get('gps_relative_horizontal_m', {}).get('pooled'))} "
            "| n/a | n/a | n/a | n/a | n/a | n/a | n/a | n/a | n/a | n/a |"
        )
    logs = summary["_logs"]
    td = logs["touchdown_horizontal_error_m"]
    against = f"against reference: {logs['reference']}" if logs.get("reference") else "with truth"
    n_against = logs["with_truth"] if not logs.get("reference") else max((summary[n]["runs_with_truth"] for n in estimators), default=0)
    lines += [
        "",
        f"Logs: {logs['n']} ({n_against} {against}). Touchdowns: {logs['touchdowns']}; horizontal error "
        f"median {_fmt(td['p50'])} m, p95 {_fmt(td['p95'])} m. Time to first tag after acquire began: median "
        f"{_fmt(logs['time_to_first_tag_s']['p50'], '.1f')} s; acquisition duration median "
        f"{_fmt(logs['acquisition_duration_s']['p50'], '.1f')} s.",
        "GPS-only row: the whole-log RMS of the GPS-only relative baseline over the estimator's output stamps. "
        "Stage C = track + descend phases. NEES pooled over all valid samples of all logs; its band of N samples assumes they "
        "are independent, the band of N_eff (the sum of each log's effective sample size) does not, and the count is of the "
        "logs whose own mean is inside their own band of N_eff.",
    ]
    return "\n".join(lines) + "\n"


def _strip_for_json(per_log: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in per_log.items() if k != "series"}


def _process_log_task(args: tuple[Any, ...]) -> dict[str, Any]:
    return _process_log(*args)


def _staging_dirs(out: Path) -> tuple[Path, Path]:
    pid = os.getpid()
    return out.with_name(f".{out.name}.partial-{pid}"), out.with_name(f".{out.name}.old-{pid}")


def _remove_debris(out: Path) -> None:
    """Remove the staging folders that killed compare runs left beside ``out`` (their process is gone)."""
    import shutil

    for entry in out.parent.glob(f".{out.name}.*-*"):
        kind, _, pid = entry.name.rpartition("-")
        if not kind.endswith((".partial", ".old")) or not pid.isdigit() or not entry.is_dir():
            continue
        try:
            os.kill(int(pid), 0)
            if int(pid) != os.getpid():
                continue  # a compare still running into the same folder: its own business
        except ProcessLookupError:
            pass
        except PermissionError:
            continue
        shutil.rmtree(entry, ignore_errors=True)


def compare_logs(
    logs: Sequence[str | os.PathLike[str]],
    estimators: Sequence[str],
    out_dir: str | os.PathLike[str],
    *,
    workers: int = 1,
    rate_hz: float = 20.0,
    leg_height_m: float | None = None,
    plots: bool = True,
    progress: Callable[[int, int], None] | None = None,
    overrides: Sequence[tuple[str, Any]] = (),
    replace: bool = False,
    allow_damaged: bool = False,
    reference: str | None = None,
    topic_map: dict[str, str] | None = None,
    imu_rotation: np.ndarray | None = None,
) -> CompareResult:
    """Run every estimator over every log; write ``metrics.json``, ``metrics.md`` and plots to ``out_dir``.

    ``workers`` > 1 processes logs in a process pool (one task per log: its estimators in
    turn; :func:`shipnav.evaluation.workers.run_pool`). Per (log, estimator) failures are
    recorded in ``errors`` and in the JSON; the rest goes on. ``overrides`` (dotted key, value)
    are applied to each log's recorded scenario before its estimators run (``shipnav compare
    --set estimator.fgo.lag_s=3.0``); they are range-checked once, on the defaults, before any
    work. ``leg_height_m`` (the CG's height above the feet, for the touchdown figures) is by
    default each log's recorded ``touchdown.leg_height_m``. Raises :class:`UsageError` for no
    logs or no estimators, and for an ``out_dir`` that
    exists and is not empty unless ``replace``.

    Everything is written into a staging folder beside ``out_dir``, renamed to ``out_dir``
    when complete (an earlier ``out_dir`` is removed only then): an interrupted or killed
    comparison leaves ``out_dir`` as it was, and its staging folder is removed by the next run. A damaged log is an error of that log unless
    ``allow_damaged``; its read status is in the JSON (``input_status``) either way.
    """
    import shutil

    if not logs:
        raise UsageError("compare needs at least one log")
    if not estimators:
        raise UsageError("compare needs at least one estimator")
    if workers < 1:
        raise UsageError(f"workers must be >= 1, got {workers}")
    for log in logs:
        if not Path(log).exists():
            raise LogError(f"{log}: no such log")
    if reference is not None:
        from shipnav.io.reference import check_reference

        for log in logs:
            check_reference(log, reference)  # a wrong topic is refused before any work
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out {out}: exists and is not a folder")
    if out.is_dir() and any(out.iterdir()) and not replace:
        raise UsageError(f"--out {out}: exists and is not empty; choose another folder, or --force to replace it")
    checked = Scenario()  # range-check the overrides once, before any worker starts
    for key, value in overrides:
        checked = apply_override(checked, key, value)
    t0 = time.perf_counter()
    out.parent.mkdir(parents=True, exist_ok=True)
    _remove_debris(out)
    staging, old = _staging_dirs(out)
    shutil.rmtree(staging, ignore_errors=True)
    (staging / "estimates").mkdir(parents=True)
    try:
        args = [
            (
                i,
                str(log),
                tuple(estimators),
                str(staging),
                rate_hz,
                leg_height_m,
                tuple(overrides),
                str(out),
                allow_damaged,
                reference,
                topic_map,
                imu_rotation,
            )
            for i, log in enumerate(logs)
        ]
        results: list[dict[str, Any]] = []
        if workers == 1 or len(args) == 1:
            for a in args:
                results.append(_process_log(*a))
                if progress is not None:
                    progress(len(results), len(args))
        else:
            for result in run_pool(_process_log_task, args, min(workers, len(args))):
                results.append(result)
                if progress is not None:
                    progress(len(results), len(args))
        results.sort(key=lambda r: r["index"])
        errors = [r["error"] for r in results if "error" in r]
        errors += [run["error"] for r in results for run in r.get("runs", {}).values() if run.get("status") == "error"]
        summary = _aggregate(results, estimators)
        table = markdown_table(summary, estimators)
        metrics = {
            "estimators": list(estimators),
            "overrides": {key: value for key, value in overrides},
            "reference": reference,
            "logs": [_strip_for_json(r) for r in results],
            "summary": summary,
            "errors": errors,
            "wall_s": time.perf_counter() - t0,
        }
        names = ["metrics.json", "metrics.md"]
        if plots:
            from shipnav.evaluation.compare_plots import write_compare_plots

            names += [p.name for p in write_compare_plots(results, estimators, staging)]
        metrics["wall_s"] = time.perf_counter() - t0
        (staging / names[0]).write_text(json.dumps(metrics, indent=1, default=_json_default) + "\n")
        (staging / names[1]).write_text(table)
        if out.exists():
            os.replace(out, old)
        os.replace(staging, out)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        if old.exists() and not out.exists():
            os.replace(old, out)  # the earlier comparison stays where it was
        raise
    shutil.rmtree(old, ignore_errors=True)
    return CompareResult(out, metrics, table, [out / n for n in names], errors, metrics["wall_s"])


def _json_default(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")
