"""The wind observer both estimators run: the horizontal wind from the drag on the nominal vehicle (docs/wind.md).

The accelerometer reads the specific force: thrust along body z plus the drag (and whatever
the model leaves out). Along the body's x and y axes the thrust does not show, so with the
quadratic drag of the nominal vehicle (``[vehicle]`` ``mass_kg``, ``drag_coeff_Q`` = ``mu``,
the model of :mod:`shipnav.models.quadrotor`)

    f_Q,i = -(mu_i / m) v_a,i |v_a,i| + b_a,i + noise,    i = x, y,
    v_a,Q = R_E_Q^T (v_E_Q - W_E),    R_E_Q = Rz(b_psi)^T R_E_Q,reported,

where ``v_E_Q`` is the host estimator's ground velocity, ``W_E = [w_E, w_N, 0]`` the wind
(air velocity) and ``b_a`` the horizontal accelerometer bias. A small EKF estimates
``x = [w_E, w_N, b_a,x, b_a,y]`` and, when the host cannot see the heading bias (``ekf``),
``b_psi`` too; ``fgo`` hands it its own heading bias and variance instead, and its accelerometer
bias, which is taken off ``f`` (``b_a`` then stands for what is left of it). The bias is a
*consider* state (Schmidt-Kalman: its gain is zero): it stays at zero and only its covariance,
and its correlation with the wind, are carried. Estimated, it drifted to 5-10 times its prior
std in gusty wind, absorbing the part of the mean drag that comes from gusts the wind state
does not track (``-mu/m`` times their variance), and took the wind with it.

- Prediction: a random walk of the wind of intensity ``2 sigma_g^2 / tau_g`` (the gust scale,
  ``[estimator.wind] gust_std_mps``, ``gust_tau_s``), random walks of the biases.
- Update, at ``rate_hz`` on the specific force averaged over the interval: an iterated EKF
  update (the drag is quadratic) behind a chi-square gate. Its noise adds to the
  accelerometer's (``accel_noise_std / sqrt(n)``) and the model's (``specific_force_std_mps2``)
  what the inputs carry: the host's velocity covariance, the reported roll and pitch noise,
  the vertical wind held at zero (``vertical_std_mps``) and, from ``fgo``, its heading
  variance, each through the drag's Jacobian ``D = -2 diag(mu |v_a|) / m``.
- Initialisation: the drag inverted at the first update (``v_a,i = -sgn(f_i) sqrt(|f_i| m / mu_i)``),
  with the prior std ``initial_std_mps``; again after ``max_consecutive_rejects`` gated-out updates.

What the covariance says: the wind's information from one update is ``D^T R^-1 D``, which
vanishes as the airspeed does (``D ~ |v_a|``), so at low airspeed the wind's variance grows
at the random walk's rate and the estimate holds; the accelerometer bias enters as an offset
of ``f`` that only a change of airspeed separates from the wind, so the wind and the bias are
correlated and a bias of ``sigma_b`` is a wind error of about ``sigma_b m / (2 mu |v_a|)``
(0.07 m/s at 5 m/s of airspeed for the default vehicle, 0.4 m/s at 1 m/s), which the reported
wind variance includes through the bias states. The heading bias rotates the airspeed:
without a heading estimate the wind is off by about ``b_psi |v_a|``; the ``ekf``'s heading
state is observable only from changes of the ground velocity against the measured airspeed.
"""

from __future__ import annotations

import math

import numpy as np

from shipnav.config import Scenario
from shipnav.estimation.common import chi2_gate
from shipnav.frames import rot_z, skew
from shipnav.records import UNKNOWN_WIND_VAR, EstimatorEvent

__all__ = ["UNKNOWN_WIND_VAR", "WindObserver", "drag_specific_force"]

_NS = 1e-9
_EZ = np.array([0.0, 0.0, 1.0])
_ITERATIONS = 3
MAX_VELOCITY_VAR = 1.0  # no update while the host's horizontal velocity std is above 1 m/s (its start)


def drag_specific_force(v_a_Q: np.ndarray, drag_coeff: np.ndarray, mass_kg: float) -> np.ndarray:
    """The specific force of the quadratic drag, ``-(mu / m) v_a |v_a|`` per body axis (m/s^2)."""
    v = np.asarray(v_a_Q, dtype=float)
    return -(np.asarray(drag_coeff, dtype=float) / mass_kg) * v * np.abs(v)


class WindObserver:
    """The EKF of the module docstring. ``estimate_heading``: carry the heading bias as a state (the ``ekf``),
    with prior std ``heading_std_rad``; otherwise the host passes its own to :meth:`update`."""

    def __init__(self, scenario: Scenario, *, estimate_heading: bool, heading_std_rad: float = 0.0, source: str = "wind") -> None:
        cfg = scenario.estimator.wind
        sensors = scenario.estimator.sensors
        self.cfg = cfg
        self.enabled = cfg.enabled
        self.source = source
        self.k = np.asarray(scenario.vehicle.drag_coeff_Q, dtype=float) / scenario.vehicle.mass_kg  # mu / m per body axis
        self.estimate_heading = estimate_heading
        self.n = 5 if estimate_heading else 4
        self.x = np.zeros(self.n)
        self.P = np.eye(self.n) * UNKNOWN_WIND_VAR
        self._prior_var = np.array([cfg.initial_std_mps**2] * 2 + [sensors.accel_bias_std_mps2**2] * 2 + [heading_std_rad**2])[: self.n]
        q_w = 2.0 * cfg.gust_std_mps**2 / cfg.gust_tau_s
        self._q = np.array([q_w, q_w] + [cfg.accel_bias_walk_std_mps2**2] * 2 + [math.radians(cfg.heading_bias_walk_std_dps) ** 2])[
            : self.n
        ]
        self._accel_var = sensors.accel_noise_std_mps2**2
        self._model_var = cfg.specific_force_std_mps2**2
        self._att_var = math.radians(sensors.attitude_noise_std_deg) ** 2
        self._yaw_var = math.radians(sensors.yaw_noise_std_deg) ** 2
        self._wz_var = cfg.vertical_std_mps**2
        self._gate = chi2_gate(cfg.gate_probability, 2)
        self._period_ns = round(1e9 / cfg.rate_hz)
        self.initialised = False
        self.stamp_ns = 0
        self.rejects = 0
        self.events: list[EstimatorEvent] = []
        self._sum = np.zeros(2)
        self._count = 0
        self._window_start_ns: int | None = None
        self._R_sum = np.zeros((3, 3))

    # ------------------------------------------------------------------ input
    def add_imu(self, stamp_ns: int, specific_force_Q: np.ndarray, R_E_Q_reported: np.ndarray) -> bool:
        """Accumulate one sample; True when an averaging interval is complete (the host then calls :meth:`update`)."""
        if not self.enabled:
            return False
        if self._window_start_ns is None:
            self._window_start_ns = stamp_ns
        self._sum += np.asarray(specific_force_Q, dtype=float)[:2]
        self._R_sum += np.asarray(R_E_Q_reported, dtype=float)
        self._count += 1
        return stamp_ns - self._window_start_ns >= self._period_ns - 1

    def update(
        self,
        stamp_ns: int,
        v_E_Q: np.ndarray,
        cov_v: np.ndarray,
        heading_bias_rad: float = 0.0,
        heading_var_rad2: float = 0.0,
        accel_bias_Q: np.ndarray | None = None,
    ) -> None:
        """Update on the interval's mean specific force, with the host's ground velocity ``v_E_Q`` (3,) and its
        covariance (3, 3) at ``stamp_ns``; ``heading_bias_rad`` and its variance from a host that estimates it;
        ``accel_bias_Q`` (3,): the host's accelerometer bias estimate, taken off the specific force (the consider
        states then stand for what is left of the bias, still at their prior std)."""
        if self._count == 0:
            return
        f = self._sum / self._count
        if accel_bias_Q is not None:
            f = f - np.asarray(accel_bias_Q, dtype=float)[:2]
        n_avg = self._count
        U, _, Vt = np.linalg.svd(self._R_sum)  # the interval's mean attitude (the nearest rotation to the mean matrix)
        R_rep = U @ np.diag([1.0, 1.0, float(np.linalg.det(U @ Vt))]) @ Vt
        self._sum = np.zeros(2)
        self._R_sum = np.zeros((3, 3))
        self._count = 0
        self._window_start_ns = None
        v = np.asarray(v_E_Q, dtype=float)
        Pv = np.asarray(cov_v, dtype=float)
        if not (np.all(np.isfinite(v)) and np.all(np.isfinite(Pv))) or max(Pv[0, 0], Pv[1, 1]) > MAX_VELOCITY_VAR:
            return  # the host's velocity is not known well enough yet
        if not self.initialised:
            self._initialise(stamp_ns, f, R_rep, v, heading_bias_rad)
            return
        self._predict(stamp_ns)
        z_var = self._accel_var / n_avg + self._model_var
        att_var, yaw_var = self._att_var / n_avg, self._yaw_var / n_avg
        x0, P0 = self.x.copy(), self.P
        xi = x0.copy()
        H = np.zeros((2, self.n))
        for _ in range(_ITERATIONS):
            h, H, R_meas = self._linearise(xi, R_rep, v, Pv, heading_bias_rad, heading_var_rad2 + yaw_var, z_var, att_var)
            S = H @ P0 @ H.T + R_meas
            K = np.linalg.solve(S, H @ P0).T
            K[2:4, :] = 0.0  # the accelerometer bias is a consider state (Schmidt-Kalman): in the covariance, never updated
            y = f - h - H @ (x0 - xi)
            xi = x0 + K @ y
        h0, H0, R0 = self._linearise(x0, R_rep, v, Pv, heading_bias_rad, heading_var_rad2 + yaw_var, z_var, att_var)
        S0 = H0 @ P0 @ H0.T + R0
        r = f - h0
        nis = float(r @ np.linalg.solve(S0, r))
        if nis > self._gate:
            self.rejects += 1
            self.events.append(
                EstimatorEvent(stamp_ns, self.source, "gate_reject", f"wind: NIS {nis:.1f} > {self._gate:.1f} ({self.rejects} in a row)")
            )
            if self.rejects >= self.cfg.max_consecutive_rejects:
                self.events.append(
                    EstimatorEvent(stamp_ns, self.source, "reset", "wind re-initialised on the drag after repeated rejections")
                )
                self._initialise(stamp_ns, f, R_rep, v, heading_bias_rad if not self.estimate_heading else float(self.x[4]))
            return
        self.rejects = 0
        I_KH = np.eye(self.n) - K @ H
        self.x = xi
        self.P = I_KH @ P0 @ I_KH.T + K @ R_meas @ K.T  # Joseph form
        self.P = 0.5 * (self.P + self.P.T)

    # ------------------------------------------------------------------ output
    def wind_at(self, stamp_ns: int) -> tuple[np.ndarray, np.ndarray]:
        """``(wind_E (3,), cov (3, 3))`` at ``stamp_ns`` (the random walk carried forward); zeros and
        :data:`UNKNOWN_WIND_VAR` before the first update."""
        if not self.initialised:
            return np.zeros(3), np.eye(3) * UNKNOWN_WIND_VAR
        dt = max(0.0, (stamp_ns - self.stamp_ns) * _NS)
        cov = np.zeros((3, 3))
        cov[:2, :2] = self.P[:2, :2] + np.diag(self._q[:2]) * dt
        cov[2, 2] = self._wz_var
        return np.array([self.x[0], self.x[1], 0.0]), cov

    def cov_with_heading(self, stamp_ns: int, v_E_Q: np.ndarray, heading_var_rad2: float) -> np.ndarray:
        """The wind's covariance in E (3, 3) at ``stamp_ns`` when the heading the observer assumed (the reported one,
        less the host's heading bias) is itself uncertain by ``heading_var_rad2``: the heading error rotates the
        airspeed ``v_a = v_E_Q - W``, so it adds ``sigma_psi^2 (e_z x v_a)(e_z x v_a)^T``. :meth:`wind_at`'s covariance
        is the one given that heading (what a controller that rotates by the same heading is off by). A rotation by
        ``b`` also shortens the airspeed by ``(1 - cos b) |v_a|``, about ``b^2 |v_a| / 2``: for ``b ~ N(0, s^2)`` its
        mean square ``3 s^4 / 4`` along ``v_a`` is added too (at 20-30 deg the second order is not negligible)."""
        wind, cov = self.wind_at(stamp_ns)
        if not self.initialised:
            return cov
        va = np.asarray(v_E_Q, dtype=float) - wind
        va[2] = 0.0
        j = np.cross(_EZ, va)
        return cov + heading_var_rad2 * np.outer(j, j) + 0.75 * heading_var_rad2**2 * np.outer(va, va)

    @property
    def heading_bias_rad(self) -> float | None:
        """The observer's own heading-bias estimate (``estimate_heading`` only)."""
        return float(self.x[4]) if self.estimate_heading and self.initialised else None

    # ------------------------------------------------------------------ internals
    def _predict(self, stamp_ns: int) -> None:
        dt = (stamp_ns - self.stamp_ns) * _NS
        if dt > 0.0:
            self.P = self.P + np.diag(self._q * dt)
            self.stamp_ns = stamp_ns

    def _R_true(self, x: np.ndarray, R_rep: np.ndarray, heading_bias_rad: float) -> np.ndarray:
        b = float(x[4]) if self.estimate_heading else heading_bias_rad
        return rot_z(b).T @ R_rep

    def _linearise(
        self,
        x: np.ndarray,
        R_rep: np.ndarray,
        v: np.ndarray,
        Pv: np.ndarray,
        heading_bias_rad: float,
        heading_var: float,
        z_var: float,
        att_var: float,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``h(x)``, ``dh/dx`` (2, n) and the measurement noise (2, 2) at ``x``; ``heading_var`` is the yaw's
        variance that the state does not carry (the reported yaw's noise, and the host's heading variance)."""
        R = self._R_true(x, R_rep, heading_bias_rad)
        va_E = v - np.array([x[0], x[1], 0.0])
        va = R.T @ va_E
        h = drag_specific_force(va[:2], self.k[:2], 1.0) + x[2:4]
        D = np.zeros((2, 3))
        D[0, 0] = -2.0 * self.k[0] * abs(va[0])
        D[1, 1] = -2.0 * self.k[1] * abs(va[1])
        H = np.zeros((2, self.n))
        H[:, 0:2] = -(D @ R.T[:, :2])
        H[:, 2:4] = np.eye(2)
        J_b = D @ (R.T @ np.cross(_EZ, va_E))  # d va / d b_psi = R^T (e_z x va_E): R_true = Rz(b)^T R_rep
        if self.estimate_heading:
            H[:, 4] = J_b
        J_v = D @ R.T
        J_att = D @ skew(va)[:, :2]  # roll/pitch error of the reported attitude (right perturbation)
        J_wz = -(D @ R.T[:, 2])
        R_meas = np.eye(2) * z_var + J_v @ Pv @ J_v.T + att_var * (J_att @ J_att.T) + self._wz_var * np.outer(J_wz, J_wz)
        R_meas = R_meas + heading_var * np.outer(J_b, J_b)
        return h, H, R_meas

    def _initialise(self, stamp_ns: int, f: np.ndarray, R_rep: np.ndarray, v: np.ndarray, heading_bias_rad: float) -> None:
        """The drag inverted: the body airspeed from ``f``, its vertical part from the zero vertical wind."""
        x = np.zeros(self.n)
        if self.estimate_heading:
            x[4] = heading_bias_rad
        R = self._R_true(x, R_rep, heading_bias_rad)
        va = np.zeros(3)
        for i in range(2):
            va[i] = -math.copysign(math.sqrt(abs(float(f[i])) / self.k[i]), float(f[i])) if self.k[i] > 0.0 else 0.0
        if abs(R[2, 2]) > 0.1:
            va[2] = (float(v[2]) - R[2, 0] * va[0] - R[2, 1] * va[1]) / R[2, 2]
        w = v - R @ va
        x[0:2] = w[:2]
        self.x = x
        self.P = np.diag(self._prior_var).astype(float)
        self.stamp_ns = stamp_ns
        self.initialised = True
        self.rejects = 0
