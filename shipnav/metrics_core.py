"""Figures both the closed loop (:mod:`shipnav.sim.runner`) and the evaluation of logs
(:mod:`shipnav.evaluation`) compute, written once: the per-phase RMS, the touchdown figures and the
wind estimate's RMS error.

Pure functions of arrays; nothing here opens a file or prints.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from shipnav.records import UNKNOWN_WIND_VAR, QuadTruth, ShipTruth

__all__ = ["WIND_RMS_AFTER_S", "TouchdownState", "rms", "rms_by_phase", "touchdown_state", "wind_errors", "wind_rms"]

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
