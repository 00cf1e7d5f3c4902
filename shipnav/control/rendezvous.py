"""Rendezvous planner (paper stage A, eqs. 18-19).

Intercept a constant-velocity ship at the approach speed ``v_m > |v_s|``. With
``alpha`` the heading of the ship's velocity, ``gamma`` the heading of ``Pbar_E - Pbar_s``
(from the ship to the quadrotor) and ``beta = alpha - gamma``, the law of sines in the
triangle quadrotor-ship-intercept gives (eq. 18)

    lambda = asin(|v_s| sin(beta) / v_m),

the angle at the quadrotor between the line of sight to the ship and the intercept
course. The two candidate courses are ``xi = gamma + pi -/+ lambda`` (the paper writes
``180 deg - gamma +/- lambda`` for its heading convention; shipnav's headings are
counter-clockwise from East). Each gives a time to rendezvous from (eq. 19)

    P_d = t_r v_s + Pbar_s = t_r v_m [cos xi, sin xi] + Pbar_E,

and the smallest positive, consistent ``t_r`` is kept. This equals the smallest positive
root of ``|Pbar_s + t v_s - Pbar_E| = v_m t`` (tested).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from shipnav.frames import wrap_angle

__all__ = ["Intercept", "intercept_closed_form", "plan_intercept"]


@dataclass(frozen=True, slots=True, eq=False)
class Intercept:
    """A rendezvous plan: course ``xi_rad`` (ccw from East), time ``t_r_s``, point ``p_E_d``."""

    xi_rad: float
    t_r_s: float
    p_E_d: np.ndarray


def plan_intercept(p_E_Q: np.ndarray, p_E_S: np.ndarray, v_E_S: np.ndarray, v_m_mps: float) -> Intercept:
    """Paper eqs. 18-19 on horizontal positions/velocities (first two components used)."""
    p_q, p_s, v_s = (np.asarray(a, dtype=float)[:2] for a in (p_E_Q, p_E_S, v_E_S))
    d = p_q - p_s
    speed_s = math.hypot(v_s[0], v_s[1])
    gamma = math.atan2(d[1], d[0])
    if speed_s < 1e-9 or float(np.hypot(*d)) < 1e-9:
        xi = gamma + math.pi
        t_r = float(np.hypot(*d)) / v_m_mps
        return Intercept(float(wrap_angle(xi)), t_r, p_s.copy())
    alpha = math.atan2(v_s[1], v_s[0])
    beta = alpha - gamma
    lam = math.asin(max(-1.0, min(1.0, speed_s * math.sin(beta) / v_m_mps)))
    best: Intercept | None = None
    for xi in (gamma + math.pi + lam, gamma + math.pi - lam):
        rel = v_m_mps * np.array([math.cos(xi), math.sin(xi)]) - v_s  # (v_m - v_s) t_r = Pbar_s - Pbar_E
        denom = float(rel @ rel)
        if denom < 1e-12:
            continue
        t_r = float(rel @ (-d)) / denom
        residual = float(np.hypot(*(rel * t_r + d)))
        if t_r > 0.0 and residual <= 1e-6 * max(1.0, float(np.hypot(*d))) and (best is None or t_r < best.t_r_s):
            best = Intercept(float(wrap_angle(xi)), t_r, p_s + t_r * v_s)
    if best is None:  # v_m <= |v_s| and out of reach: head for the ship
        return Intercept(float(wrap_angle(gamma + math.pi)), math.inf, p_s.copy())
    return best


def intercept_closed_form(p_E_Q: np.ndarray, p_E_S: np.ndarray, v_E_S: np.ndarray, v_m_mps: float) -> float:
    """Smallest positive root of ``|Pbar_s + t v_s - Pbar_E| = v_m t`` (inf if none)."""
    d = np.asarray(p_E_S, dtype=float)[:2] - np.asarray(p_E_Q, dtype=float)[:2]
    v = np.asarray(v_E_S, dtype=float)[:2]
    a = float(v @ v) - v_m_mps**2
    b = 2.0 * float(d @ v)
    c = float(d @ d)
    if abs(a) < 1e-12:
        return -c / b if b < 0 else math.inf
    disc = b * b - 4 * a * c
    if disc < 0:
        return math.inf
    roots = sorted(((-b - math.sqrt(disc)) / (2 * a), (-b + math.sqrt(disc)) / (2 * a)))
    positive = [r for r in roots if r > 0]
    return positive[0] if positive else math.inf
