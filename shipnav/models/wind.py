"""Wind: a constant mean plus Dryden gusts (MIL-F-8785C / MIL-HDBK-1797, low altitude).

Frames: ``E`` is East-North-Up. The gust components ``(u, v, w)`` are taken along the
horizontal direction of the mean wind (u), horizontally to its left (v = z x u) and up (w);
with no horizontal mean wind, u points East.

Low-altitude model (h < 1000 ft, h in feet, ``W20`` the wind at 20 ft = 6.1 m):

    sigma_w = 0.1 W20,   sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h)^0.4
    L_w = h,             L_u = L_v = h / (0.177 + 0.000823 h)^1.2

with h floored at 10 ft (the model's lower limit). The filters' speed V is the vehicle's
airspeed, floored at ``min_airspeed_mps`` (near hover the true airspeed tends to zero and
L/V would blow up). With ``T = L / V`` per axis the autocorrelations are

    u:     R_u(tau) = sigma_u^2 exp(-|tau| / T_u)                        (first order)
    v, w:  R(tau)   = sigma^2 (1 - |tau| / (2 T)) exp(-|tau| / T)        (second order)

i.e. the spectra ``sigma^2 (2T/pi) / (1 + (T w)^2)`` and
``sigma^2 (T/pi) (1 + 3 (T w)^2) / (1 + (T w)^2)^2``.

Discretisation is exact for the step ``dt`` (so the statistics do not depend on it):

- u is an AR(1): ``x+ = phi x + sqrt(1 - phi^2) n``, ``phi = exp(-dt / T_u)``, gust ``sigma_u x``;
- v and w use the realisation of ``(1 + sqrt(3) T s) / (1 + T s)^2`` in coordinates whose
  stationary covariance is the identity: ``z+ = Phi(h) z + chol(Qd(h)) n`` with ``h = dt / T``,
  ``Phi(h) = exp(-h) [[1 + h, h], [-h, 1 - h]]`` (the matrix exponential of the realisation),
  ``Qd = I - Phi Phi^T = 4 int_0^h exp(-2s) [[s^2, s(1-s)], [s(1-s), (1-s)^2]] ds`` computed with
  incomplete gamma functions (no cancellation for small h), and gust ``sigma (z1 + sqrt(3) z2) / 2``.

Because each state is normalised to a unit stationary covariance, a change of V or h
between steps changes the correlation time and intensity without a transient; the state
starts from its stationary distribution.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from shipnav.config import WindConfig

__all__ = ["DrydenGusts", "DrydenParams", "dryden_params", "regularized_gamma_123", "second_order_transition"]

FT = 0.3048
MIN_ALTITUDE_M = 10.0 * FT
SQRT3 = math.sqrt(3.0)


@dataclass(frozen=True, slots=True)
class DrydenParams:
    """Intensities (m/s) and length scales (m) of the three gust axes (u, v, w)."""

    sigma_uvw_mps: tuple[float, float, float]
    length_uvw_m: tuple[float, float, float]


def dryden_params(altitude_m: float, wind_at_6m_mps: float, turbulence_scale: float = 1.0) -> DrydenParams:
    """MIL-F-8785C low-altitude intensities and length scales (see the module docstring)."""
    h_ft = max(altitude_m, MIN_ALTITUDE_M) / FT
    h_ft = min(h_ft, 1000.0)
    base = 0.177 + 0.000823 * h_ft
    sigma_w = 0.1 * wind_at_6m_mps * turbulence_scale
    sigma_uv = sigma_w / base**0.4
    length_uv = h_ft / base**1.2 * FT
    return DrydenParams((sigma_uv, sigma_uv, sigma_w), (length_uv, length_uv, h_ft * FT))


@numba.njit(cache=True)
def regularized_gamma_123(x: float) -> tuple[float, float, float]:  # pragma: no cover - compiled
    """The regularised lower incomplete gamma ``P(a, x)`` for ``a = 1, 2, 3`` (scipy's ``gammainc``), ``x >= 0``.

    ``P(a, x) = exp(-x) sum_{k >= a} x^k / k!``: summed as a series for ``x <= 5`` (every term
    positive, no cancellation: the small-``h`` steps of the gust filter need ``P(3, x) ~ x^3 / 6``
    to full precision), otherwise ``1 - exp(-x) sum_{k < a} x^k / k!``.
    """
    if x <= 0.0:
        return 0.0, 0.0, 0.0
    e = math.exp(-x)
    if x > 5.0:
        return -math.expm1(-x), 1.0 - e * (1.0 + x), 1.0 - e * (1.0 + x + 0.5 * x * x)
    term = x * x * x / 6.0  # x^k / k! from k = 3
    tail = 0.0
    k = 3
    while term > 1e-17 * tail or tail == 0.0:
        tail += term
        k += 1
        term *= x / k
    p3 = e * tail
    p2 = p3 + e * 0.5 * x * x
    p1 = -math.expm1(-x)
    return p1, p2, p3


@numba.njit(cache=True)
def second_order_transition(h: float) -> tuple[float, float, float, float, float, float, float]:  # pragma: no cover - compiled
    """``Phi(h)`` (row-major 4 values) and the Cholesky factor ``(l11, l21, l22)`` of ``Qd(h)``."""
    e = math.exp(-h)
    phi = (e * (1.0 + h), e * h, -e * h, e * (1.0 - h))
    # I_n(h) = int_0^h s^n exp(-2 s) ds = n! / 2^(n+1) * P(n + 1, 2 h)
    p0, p1, p2 = regularized_gamma_123(2.0 * h)
    i0, i1, i2 = 0.5 * p0, 0.25 * p1, 0.25 * p2
    q11, q12, q22 = 4.0 * i2, 4.0 * (i1 - i2), 4.0 * (i0 - 2.0 * i1 + i2)
    l11 = math.sqrt(max(q11, 0.0))
    l21 = q12 / l11 if l11 > 0.0 else 0.0
    l22 = math.sqrt(max(q22 - l21 * l21, 0.0))
    return phi[0], phi[1], phi[2], phi[3], l11, l21, l22


class DrydenGusts:
    """The Dryden gust process along (u, v, w), stepped exactly for any ``dt``.

    ``rng`` is this process's own generator. ``step(dt_s, airspeed_mps, altitude_m)``
    advances the filters and returns the gust in (u, v, w); ``gust_E(...)`` rotates it into E.
    """

    def __init__(self, cfg: WindConfig, rng: np.random.Generator) -> None:
        self.cfg = cfg
        self._rng = rng
        mean = np.asarray(cfg.mean_E_mps, dtype=float)
        self.w20_mps = cfg.wind_at_6m_mps if cfg.wind_at_6m_mps >= 0.0 else float(np.linalg.norm(mean))
        horizontal = math.hypot(mean[0], mean[1])
        c, s = (mean[0] / horizontal, mean[1] / horizontal) if horizontal > 1e-9 else (1.0, 0.0)
        self.R_E_uvw = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        # normalised states: u (1), v (2), w (2); stationary N(0, I)
        self._x = rng.standard_normal(5)
        self._cache_key: tuple[float, float, float] | None = None
        self._coeffs: tuple = ()

    def _update_coeffs(self, dt_s: float, speed: float, params: DrydenParams) -> None:
        key = (dt_s, speed, params.length_uvw_m[0] + 1e3 * params.length_uvw_m[2])
        cached = self._cache_key
        if cached is not None and cached[0] == dt_s and abs(speed / cached[1] - 1.0) < 1e-3 and abs(key[2] / cached[2] - 1.0) < 1e-3:
            return
        self._cache_key = key
        phi_u = math.exp(-dt_s * speed / params.length_uvw_m[0])
        self._coeffs = (
            phi_u,
            math.sqrt(1.0 - phi_u * phi_u),
            second_order_transition(dt_s * speed / params.length_uvw_m[1]),
            second_order_transition(dt_s * speed / params.length_uvw_m[2]),
        )

    def params_at(self, altitude_m: float) -> DrydenParams:
        return dryden_params(altitude_m, self.w20_mps, self.cfg.turbulence_scale)

    def step(self, dt_s: float, airspeed_mps: float, altitude_m: float) -> tuple[float, float, float]:
        """Advance by ``dt_s`` at airspeed V (floored) and altitude h; the gust (u, v, w) in m/s."""
        params = self.params_at(altitude_m)
        speed = max(airspeed_mps, self.cfg.min_airspeed_mps)
        self._update_coeffs(dt_s, speed, params)
        phi_u, s_u, tv, tw = self._coeffs
        n0, n1, n2, n3, n4 = self._rng.standard_normal(5).tolist()
        x = self._x
        x[0] = phi_u * x[0] + s_u * n0
        for i, t, na, nb in ((1, tv, n1, n2), (3, tw, n3, n4)):
            z1, z2 = x[i], x[i + 1]
            x[i] = t[0] * z1 + t[1] * z2 + t[4] * na
            x[i + 1] = t[2] * z1 + t[3] * z2 + t[5] * na + t[6] * nb
        return self.gust_uvw(params)

    def gust_uvw(self, params: DrydenParams | None = None, altitude_m: float = 10.0) -> tuple[float, float, float]:
        """The current gust (u, v, w) without stepping."""
        p = params if params is not None else self.params_at(altitude_m)
        x = self._x
        su, sv, sw = p.sigma_uvw_mps
        return (su * x[0], sv * 0.5 * (x[1] + SQRT3 * x[2]), sw * 0.5 * (x[3] + SQRT3 * x[4]))

    def gust_E(self, gust_uvw: tuple[float, float, float]) -> np.ndarray:
        """A (u, v, w) gust rotated into E."""
        u, v, w = gust_uvw
        R = self.R_E_uvw
        return np.array([R[0, 0] * u + R[0, 1] * v, R[1, 0] * u + R[1, 1] * v, w])
