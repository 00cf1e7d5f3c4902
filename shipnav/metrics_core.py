"""Figures both the closed loop (:mod:`shipnav.sim.runner`) and the evaluation of logs
(:mod:`shipnav.evaluation`) compute, written once: the per-phase RMS, the NEES, the
touchdown figures and the wind estimate's error.

- NEES (normalised estimation error squared) of an estimate with error
  :math:`e_k = \\hat x_k - x_k` and covariance :math:`P_k`:
  :math:`\\epsilon_k = e_k^\\top P_k^{-1} e_k`, chi-square with d degrees of freedom
  when the filter is consistent. Averaged over M runs (or N samples),
  :math:`M\\bar\\epsilon \\sim \\chi^2_{Md}`, so the two-sided 95% band of
  :math:`\\bar\\epsilon` is :math:`[\\chi^2_{Md}(0.025), \\chi^2_{Md}(0.975)] / M`
  (Bar-Shalom, Li and Kirubarajan, *Estimation with Applications to Tracking and
  Navigation*, sec. 5.4.2). That band assumes independent values: the N samples of one
  run are not (an estimate 0.05 s after another shares nearly all its information), so for
  a time average the band uses the *effective* sample size
  :math:`N_{eff} = N / \\tau`, :math:`\\tau = 1 + 2\\sum_{k \\ge 1} \\rho_k` the integrated
  autocorrelation time of the NEES series, summed over lags until the first
  :math:`\\rho_k \\le 0` (Geyer's initial positive sequence, simplified), with
  :math:`\\chi^2_{N_{eff} d} / N_{eff}` matching the mean d and the variance
  :math:`2d\\tau / N` of the correlated average (:func:`effective_sample_size`).

Pure functions of arrays; nothing here opens a file or prints.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import stats

from shipnav.records import UNKNOWN_WIND_VAR, QuadTruth, ShipTruth

__all__ = [
    "WIND_RMS_AFTER_S",
    "TouchdownState",
    "effective_sample_size",
    "nees",
    "nees_band",
    "nees_summary",
    "pool_nees",
    "rms",
    "rms_by_phase",
    "touchdown_state",
    "wind_errors",
    "wind_rms",
]

WIND_RMS_AFTER_S = 20.0  # the wind estimate is scored from this long after the first estimate


def wind_errors(
    t_s: np.ndarray, wind_est_E: np.ndarray, cov_wind: np.ndarray, wind_true_E: np.ndarray, after_s: float = WIND_RMS_AFTER_S
) -> np.ndarray:
    """The horizontal wind estimate's error (N, 2) in E (east, north), NaN where it is not scored: before ``after_s``
    after the first sample (the first estimate: the flight's start) and where the wind is not estimated (its
    variance at least :data:`~shipnav.records.UNKNOWN_WIND_VAR` / 10). ``t_s`` (N,), ``wind_est_E``,
    ``wind_true_E`` (N, 3), ``cov_wind`` (N, 3, 3)."""
    t = np.asarray(t_s, dtype=float)
    if t.size == 0:
        return np.zeros((0, 2))
    P = np.asarray(cov_wind, dtype=float).reshape(-1, 3, 3)
    keep = (t >= t[0] + after_s) & (np.maximum(P[:, 0, 0], P[:, 1, 1]) < UNKNOWN_WIND_VAR / 10.0)
    err = np.asarray(wind_est_E, dtype=float).reshape(-1, 3)[:, :2] - np.asarray(wind_true_E, dtype=float).reshape(-1, 3)[:, :2]
    err[~keep] = np.nan
    return err


def wind_rms(
    t_s: np.ndarray, wind_est_E: np.ndarray, cov_wind: np.ndarray, wind_true_E: np.ndarray, after_s: float = WIND_RMS_AFTER_S
) -> dict[str, float | None]:
    """RMS of :func:`wind_errors` per horizontal axis, ``{"east", "north", "after_s"}`` (m/s; None without a scored sample)."""
    err = wind_errors(t_s, wind_est_E, cov_wind, wind_true_E, after_s)
    return {"east": rms(err[:, 0]), "north": rms(err[:, 1]), "after_s": float(after_s)}


def rms(values: np.ndarray) -> float | None:
    """Root mean square of the finite values (NaN marks a sample without a value); None when none is finite."""
    x = np.asarray(values, dtype=float).ravel()
    x = x[np.isfinite(x)]
    return float(np.sqrt(np.mean(x * x))) if x.size else None


def rms_by_phase(phase: np.ndarray, columns: Mapping[str, np.ndarray]) -> dict[str, dict[str, float | None]]:
    """Per-phase RMS of one run: ``{phase: {name: rms}}`` over the samples labelled with each phase
    (in the order the phases first appear; an empty label is no phase), each column's NaNs skipped
    (:func:`rms`). The per-sample phase labels come from the log's phase spans (or, in the closed
    loop, the mission's phase at each tick)."""
    labels = np.asarray(phase)
    return {name: {k: rms(np.asarray(v)[labels == name]) for k, v in columns.items()} for name in dict.fromkeys(p for p in labels if p)}


def nees(errors: np.ndarray, covariances: np.ndarray) -> np.ndarray:
    """NEES :math:`\\epsilon_k = e_k^\\top P_k^{-1} e_k` of each sample.

    ``errors`` is (N, d) (or (d,) for one sample), ``covariances`` (N, d, d) (or (d, d)).
    Solved with a Cholesky factor (a covariance must be symmetric positive definite).
    """
    e = np.asarray(errors, dtype=float)
    P = np.asarray(covariances, dtype=float)
    single = e.ndim == 1
    if single:
        e, P = e[None, :], P[None, :, :]
    if e.ndim != 2 or P.shape != (e.shape[0], e.shape[1], e.shape[1]):
        raise ValueError(f"nees needs errors (N, d) and covariances (N, d, d); got {e.shape} and {P.shape}")
    try:
        L = np.linalg.cholesky(P)
    except np.linalg.LinAlgError:
        raise ValueError("nees: a covariance is not positive definite") from None
    # P = L L^T, so e^T P^-1 e = |L^-1 e|^2.
    w = np.linalg.solve(L, e[:, :, None])[:, :, 0]
    out = np.sum(w * w, axis=1)
    return out[0:1] if single else out


def effective_sample_size(values: np.ndarray) -> float:
    """Effective number of independent samples in a correlated series: ``N / tau`` (module docstring), in ``[1, N]``."""
    x = np.asarray(values, dtype=float).ravel()
    n = x.size
    if n == 0 or not np.all(np.isfinite(x)):
        raise ValueError("effective_sample_size needs a non-empty finite series")
    x = x - x.mean()
    var = float(np.dot(x, x))
    if n < 3 or var <= 0.0:
        return float(n)
    f = np.fft.rfft(x, 2 * n)
    rho = np.fft.irfft(f * np.conj(f))[:n] / var
    nonpositive = np.flatnonzero(rho[1:] <= 0.0)
    last = int(nonpositive[0]) if nonpositive.size else n - 1
    tau = 1.0 + 2.0 * float(np.sum(rho[1 : last + 1]))
    return float(min(n, max(1.0, n / max(tau, 1.0))))


def nees_band(dof: int, n_averaged: float = 1, probability: float = 0.95) -> tuple[float, float]:
    """Two-sided ``probability`` band of the average of ``n_averaged`` NEES values of ``dof`` dimensions.

    :math:`[\\chi^2_{nd}((1-P)/2),\\ \\chi^2_{nd}((1+P)/2)] / n` (module docstring); ``n_averaged`` may be
    an effective (non-integer) sample size.
    """
    if dof < 1 or n_averaged < 1:
        raise ValueError(f"nees_band needs dof >= 1 and n_averaged >= 1; got dof={dof}, n_averaged={n_averaged}")
    if not 0.0 < probability < 1.0:
        raise ValueError(f"probability must be in (0, 1); got {probability}")
    k = dof * n_averaged
    lo = float(stats.chi2.ppf((1.0 - probability) / 2.0, k)) / n_averaged
    hi = float(stats.chi2.ppf((1.0 + probability) / 2.0, k)) / n_averaged
    return lo, hi


def _positive_definite(P: np.ndarray) -> np.ndarray:
    """Per sample: is the (N, d, d) stack symmetric positive definite (and finite)?"""
    ok = np.all(np.isfinite(P.reshape(len(P), -1)), axis=1)
    out = np.zeros(len(P), dtype=bool)
    if np.any(ok):
        sym = 0.5 * (P[ok] + np.swapaxes(P[ok], 1, 2))
        out[np.flatnonzero(ok)] = np.linalg.eigvalsh(sym)[:, 0] > 0.0
    return out


NO_NEES: dict[str, Any] = {
    "n": 0,
    "mean": None,
    "band": None,
    "n_eff": None,
    "band_effective": None,
    "in_effective_band": None,
    "fraction_in_sample_band": None,
}


def nees_summary(errors: np.ndarray, covariances: np.ndarray) -> dict[str, Any]:
    """Mean NEES of one run with its chi-square bands (over all samples and over the effective
    sample size), and the share of samples inside the one-sample band. Samples whose error is
    not finite (NaN marks "no estimate") or whose covariance is not positive definite are left
    out; ``values`` and ``keep`` are the per-sample NEES and the mask of the samples used."""
    dof = errors.shape[1]
    if len(errors) == 0:
        return NO_NEES | {"dof": dof, "values": np.zeros(0), "keep": np.zeros(0, dtype=bool)}
    keep = _positive_definite(covariances) & np.all(np.isfinite(errors), axis=1)
    n = int(np.sum(keep))
    if n == 0:
        return NO_NEES | {"dof": dof, "values": np.zeros(0), "keep": keep}
    values = nees(errors[keep], covariances[keep])
    lo1, hi1 = nees_band(dof, 1)
    mean = float(np.mean(values))
    n_eff = effective_sample_size(values)
    lo, hi = nees_band(dof, n_eff)
    return {
        "dof": dof,
        "n": n,
        "mean": mean,
        "band": list(nees_band(dof, n)),
        "n_eff": n_eff,
        "band_effective": [lo, hi],
        "in_effective_band": bool(lo <= mean <= hi),
        "fraction_in_sample_band": float(np.mean((values >= lo1) & (values <= hi1))),
        "values": values,
        "keep": keep,
    }


def pool_nees(items: list[Mapping[str, Any]]) -> dict[str, Any]:
    """Pool the :func:`nees_summary` of independent runs (their JSON fields): the mean over all
    samples, the bands of the pooled sample count and of the summed effective sample sizes, and
    how many runs' means lie inside their own effective band. Runs without samples are left out."""
    items = [i for i in items if i.get("n")]
    n = sum(i["n"] for i in items)
    if n == 0:
        return dict(NO_NEES)
    dof = items[0]["dof"]
    n_eff = sum(i["n_eff"] for i in items)
    return {
        "dof": dof,
        "n": n,
        "runs": len(items),
        "mean": sum(i["mean"] * i["n"] for i in items) / n,
        "band": list(nees_band(dof, n)),
        "n_eff": n_eff,
        "band_effective": list(nees_band(dof, n_eff)),
        "runs_in_effective_band": sum(1 for i in items if i["in_effective_band"]),
        "fraction_in_sample_band": sum(i["fraction_in_sample_band"] * i["n"] for i in items) / n,
    }


@dataclass(frozen=True, slots=True, eq=False)
class TouchdownState:
    """The vehicle against the deck at one instant (the touchdown figures of ``docs/cli.md``'s summary)."""

    p_M_m: np.ndarray  # CG position in the pad frame M
    v_rel_M_mps: np.ndarray  # CG velocity relative to the deck point under it, in M
    tilt_deg: float  # angle between body z and the deck normal

    @property
    def horizontal_error_m(self) -> float:
        return float(np.hypot(self.p_M_m[0], self.p_M_m[1]))

    @property
    def vertical_speed_mps(self) -> float:
        return float(abs(self.v_rel_M_mps[2]))


def touchdown_state(quad: QuadTruth, ship: ShipTruth) -> TouchdownState:
    """Where the CG is over the pad, how fast it closes on the deck point under it and how tilted it is against the deck.

    ``p_M = R_E_M^T (p_E_Q - p_E_M)``; the deck point under the CG, ``[p_M_x, p_M_y, 0]`` of M,
    moves at ``v_E_M + omega_E x R_E_M [p_M_x, p_M_y, 0]``; tilt is the angle between the body z
    axis and the deck normal (z of M).
    """
    R_E_M, p_E_M = ship.T_E_M.R, ship.T_E_M.p
    R_M_E = R_E_M.T
    p_M = R_M_E @ (quad.T_E_Q.p - p_E_M)
    omega_E = R_E_M @ ship.omega_M_radps
    v_deck = ship.v_E_M + np.cross(omega_E, R_E_M @ np.array([p_M[0], p_M[1], 0.0]))
    v_rel_M = R_M_E @ (quad.v_E_Q - v_deck)
    tilt = math.degrees(math.acos(max(-1.0, min(1.0, float((R_M_E @ quad.T_E_Q.R[:, 2])[2])))))
    return TouchdownState(p_M, v_rel_M, tilt)
