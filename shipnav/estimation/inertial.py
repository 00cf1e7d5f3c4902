"""The paper's inertial filters for stages A-B: quadrotor from GPS + IMU, ship from its GPS
with a constant-velocity model (docs/paper.md "Architecture", stages A and B).

Both filters are linear Kalman filters on ``x = [p_E, v_E]`` (position and velocity in
the ENU frame E):

    p_k+1 = p_k + v_k dt + a dt^2 / 2,      v_k+1 = v_k + a dt,      P <- F P F^T + Q,

with ``a = R_E_Q f_Q - g z_E`` for the quadrotor (IMU specific force ``f_Q`` rotated by the
*reported* attitude, whose yaw carries the magnetometer heading bias b_psi) and ``a = 0``
for the ship. ``Q`` is white acceleration of spectral density ``S`` (see
:func:`~shipnav.estimation.common.cv_process_noise`).

GPS (paper eq. 11, ``y_g = P + b_P + eps_P``): the slowly wandering bias ``b_P`` (eq. 12,
first-order Gauss-Markov) is *not* a state. With only one absolute position sensor the bias
is not observable: a bias state would split every fix between ``P`` and ``b_P`` according
to the prior alone. Inflating ``R`` by the bias variance is worse: it makes the filter
trust the heading-biased IMU prediction for minutes. So the filter estimates the GPS-frame
position ``P + b_P`` and models the bias wander as what it is to such a filter: a random
walk of the position, of intensity ``2 sigma_b^2 / tau`` (the Gauss-Markov drift rate,
added to the position block of ``Q``). The reported covariance adds the bias's stationary
variance ``sigma_b^2`` so that it describes the error against the truth. The heading bias
rotates the predicted horizontal acceleration by ``b_psi``; the filter adds an allowance
``(sigma_psi |a_h|)^2`` to the horizontal acceleration density so that manoeuvres do not
push valid fixes out of the gate.

The quadrotor filter (:class:`InsFilter`) has four more states, ``x = [p_E, v_E, b_a, c]``:

- ``b_a`` (3), the accelerometer bias in Q: the prediction uses ``a = R_E_Q (f_Q - b_a) - g z_E``,
  so ``dp/db = -R dt^2 / 2`` and ``dv/db = -R dt``; it starts at 0 with the believed std
  (``[estimator.sensors] accel_bias_std_mps2``) and walks at ``accel_bias_walk_std_mps2``;
- ``c``, the barometer's offset: a reading is the pressure altitude (:mod:`shipnav.atmosphere`)
  minus the datum's, ``y_b = p_z + c + eps_b``. Its zero is unknown: ``c`` starts at ``y_b - p_z``
  at the first GPS fix (or the first reading after it), and random-walks at the drift rate of the
  baro's Gauss-Markov drift and of the GPS vertical bias, ``2 s_d^2 / tau_d + 2 s_bz^2 / tau_bz``
  (the filter's ``p_z`` is the GPS frame's, so ``c`` carries both). Through a GPS outage the
  barometer holds ``p_z`` to the baro's noise and drift.

Each update is chi-square gated (``gate_probability``); after ``max_consecutive_rejects``
rejections in a row the filter re-initialises on the fix (a GPS jump after an outage must
not lock the filter out forever; the bias states are kept, ``c`` restarts from the latest
reading), and after as many rejected baro readings ``c`` restarts from the reading. Decisions
become :class:`~shipnav.records.EstimatorEvent`.
"""

from __future__ import annotations

import math
from typing import Any

import numba
import numpy as np

from shipnav.config import EkfConfig, SensorBeliefsConfig
from shipnav.estimation.common import GpsModel, chi2_gate
from shipnav.frames import GRAVITY_MPS2
from shipnav.records import EstimatorEvent

__all__ = ["InsFilter", "KinematicFilter", "QuadInertialFilter", "ShipInertialFilter"]

_NS = 1e-9


class KinematicFilter:
    """A ``[p_E, v_E]`` Kalman filter with gated position/velocity updates.

    ``psd_acc`` (3,) is the white-acceleration spectral density, ``psd_pos`` (3,) an extra
    random walk of the position (the GPS bias wander), both in SI units per second.
    """

    __slots__ = (
        "P",
        "_gate3",
        "_gate_probability",
        "_max_rejects",
        "_psd_acc",
        "_psd_pos",
        "_rejects",
        "bias_var",
        "events",
        "initialised",
        "source",
        "stamp_ns",
        "x",
    )

    def __init__(
        self,
        source: str,
        psd_acc: np.ndarray,
        psd_pos: np.ndarray,
        bias_var: np.ndarray,
        gate_probability: float,
        max_rejects: int,
    ) -> None:
        self.source = source
        self.x = np.zeros(6)
        self.P = np.eye(6) * 1e6
        self.stamp_ns = 0
        self.initialised = False
        self.bias_var = np.asarray(bias_var, dtype=float)
        self.events: list[EstimatorEvent] = []
        self._psd_acc = np.asarray(psd_acc, dtype=float)
        self._psd_pos = np.asarray(psd_pos, dtype=float)
        self._gate_probability = gate_probability
        self._gate3 = chi2_gate(gate_probability, 3)
        self._max_rejects = max_rejects
        self._rejects = 0

    def initialise(self, stamp_ns: int, p_E: np.ndarray, cov_p: np.ndarray, v_E: np.ndarray, cov_v: np.ndarray) -> None:
        self.x[:3] = p_E
        self.x[3:6] = v_E
        self.P[:] = 0.0
        self.P[:3, :3] = cov_p
        self.P[3:6, 3:6] = cov_v
        self.stamp_ns = stamp_ns
        self.initialised = True
        self._rejects = 0

    @staticmethod
    def propagate(
        x: np.ndarray, P: np.ndarray, dt_s: float, a_E: np.ndarray, psd_acc: np.ndarray, psd_pos: np.ndarray, F: np.ndarray | None = None
    ) -> None:
        """In place: ``x <- F x + [a dt^2/2, a dt]``, ``P <- F P F^T + Q`` (``F`` is unused, kept for callers)."""
        if dt_s > 0.0:
            _propagate_cv(x, P, dt_s, a_E, psd_acc, psd_pos)

    def _step(self, x: np.ndarray, P: np.ndarray, dt: float, a_E: np.ndarray, psd_acc: np.ndarray) -> None:
        """The prediction over ``dt`` > 0, in place (:func:`_propagate_cv`)."""
        _propagate_cv(x, P, dt, a_E, psd_acc, self._psd_pos)

    def predict(self, stamp_ns: int, a_E: np.ndarray, extra_psd_acc: np.ndarray | None = None) -> None:
        """Propagate to ``stamp_ns`` with acceleration ``a_E`` held over the interval."""
        dt = (stamp_ns - self.stamp_ns) * _NS
        if dt <= 0.0:
            return
        psd = self._psd_acc if extra_psd_acc is None else self._psd_acc + extra_psd_acc
        self._step(self.x, self.P, dt, a_E, psd)
        self.stamp_ns = stamp_ns

    def predicted(self, stamp_ns: int, a_E: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(x, P)`` at ``stamp_ns`` without changing the filter."""
        x, P = self.x.copy(), self.P.copy()
        dt = (stamp_ns - self.stamp_ns) * _NS
        if dt > 0.0:
            self._step(x, P, dt, a_E, self._psd_acc)
        return x, P

    def update(self, stamp_ns: int, z: np.ndarray, R: np.ndarray, block: int, kind: str) -> bool:
        """Gated update of the position (``block = 0``) or velocity (``block = 3``) with ``z`` ~ N(x_block, R).

        Joseph form, so the covariance stays symmetric positive definite whatever the gain.
        Returns whether the measurement was accepted.
        """
        nis = _gated_update(self.x, self.P, np.asarray(z, dtype=float), np.asarray(R, dtype=float), block, self._gate3)
        if nis > self._gate3:
            self._rejects += 1
            self.events.append(
                EstimatorEvent(
                    stamp_ns, self.source, "gate_reject", f"{kind}: NIS {nis:.1f} > {self._gate3:.1f} ({self._rejects} in a row)"
                )
            )
            return False
        self._rejects = 0
        return True

    @property
    def velocity(self) -> np.ndarray:
        """``v_E`` of the state (its layout beyond ``[p_E, v_E]`` is the subclass's)."""
        return self.x[3:6]

    @property
    def velocity_cov(self) -> np.ndarray:
        """The covariance block of :attr:`velocity`."""
        return self.P[3:6, 3:6]

    @property
    def locked_out(self) -> bool:
        """Too many rejections in a row: the next fix should re-initialise the filter."""
        return self._rejects >= self._max_rejects

    def reported_cov(self, P: np.ndarray) -> np.ndarray:
        """Covariance against the truth: the filter's plus the unmodelled bias's stationary variance."""
        out = P.copy()
        out[0, 0] += self.bias_var[0]
        out[1, 1] += self.bias_var[1]
        out[2, 2] += self.bias_var[2]
        return out


class InsFilter(KinematicFilter):
    """The quadrotor's ``[p_E, v_E, b_a, c]`` filter (module docstring): a :class:`KinematicFilter` whose prediction
    takes the accelerometer bias out, with a barometer update on ``p_z + c``.

    ``R_E_Q`` is the reported attitude held with the acceleration (set it with each IMU sample);
    ``a_E`` passed to :meth:`predict` is the uncorrected ``R_E_Q f_Q - g z_E``.
    """

    __slots__ = ("R_E_Q", "_baro", "_baro_rejects", "_baro_var", "_bias_var0", "_gate1", "_psd_baro", "_psd_bias", "baro_ready")

    N = 10
    BARO_FRESH_NS = 1_000_000_000  # a reading older than this does not start c at a re-initialisation

    def __init__(
        self, *args: Any, accel_bias_std_mps2: float, accel_bias_walk_std_mps2: float, baro_noise_std_m: float, psd_baro: float
    ) -> None:
        """``args``: :class:`KinematicFilter`'s; the bias's std at start and its walk, the baro's noise and its offset's walk."""
        super().__init__(*args)
        self.x = np.zeros(self.N)
        self.P = np.eye(self.N) * 1e6
        self.R_E_Q = np.eye(3)
        self._bias_var0 = max(accel_bias_std_mps2, 1e-4) ** 2
        self._psd_bias = np.full(3, accel_bias_walk_std_mps2**2)
        self._baro_var = max(baro_noise_std_m, 0.01) ** 2
        self._psd_baro = float(psd_baro)
        self._gate1 = chi2_gate(self._gate_probability, 1)
        self._baro: tuple[int, float] | None = None  # the latest reading (stamp, y_b)
        self._baro_rejects = 0
        self.baro_ready = False

    def initialise(self, stamp_ns: int, p_E: np.ndarray, cov_p: np.ndarray, v_E: np.ndarray, cov_v: np.ndarray) -> None:
        """Position and velocity from a fix; the bias states kept from before (or 0 with their prior); ``c`` from the latest reading."""
        first = not self.initialised
        bias, P_bias = (np.zeros(3), np.eye(3) * self._bias_var0) if first else (self.x[6:9].copy(), self.P[6:9, 6:9].copy())
        self.x[:] = 0.0
        self.P[:] = 0.0
        super().initialise(stamp_ns, p_E, cov_p, v_E, cov_v)
        self.x[6:9] = bias
        self.P[6:9, 6:9] = P_bias
        self.P[9, 9] = 1e6
        self.baro_ready = False
        if self._baro is not None and stamp_ns - self._baro[0] <= self.BARO_FRESH_NS:
            self._start_offset(self._baro[1])

    def _start_offset(self, y_m: float) -> None:
        """``c = y_b - p_z``: its covariance with every state follows (``-P[2, :]``), its variance adds the reading's."""
        x, P = self.x, self.P
        x[9] = y_m - x[2]
        row = -P[2, :].copy()
        row[9] = P[2, 2] + self._baro_var
        P[9, :] = row
        P[:, 9] = row
        self.baro_ready = True
        self._baro_rejects = 0

    def _step(self, x: np.ndarray, P: np.ndarray, dt: float, a_E: np.ndarray, psd_acc: np.ndarray) -> None:
        _propagate_ins(x, P, dt, a_E, self.R_E_Q, psd_acc, self._psd_pos, self._psd_bias, self._psd_baro)

    def update_baro(self, stamp_ns: int, y_m: float) -> bool:
        """Gated update with a baro altitude ``y_m`` (m above the datum) at the filter's time; returns whether it was used."""
        self._baro = (stamp_ns, y_m)
        if not self.initialised:
            return False
        if not self.baro_ready:
            self._start_offset(y_m)
            return True
        nis = _gated_update_baro(self.x, self.P, y_m, self._baro_var, self._gate1)
        if nis > self._gate1:
            self._baro_rejects += 1
            self.events.append(
                EstimatorEvent(
                    stamp_ns, self.source, "gate_reject", f"baro: NIS {nis:.1f} > {self._gate1:.1f} ({self._baro_rejects} in a row)"
                )
            )
            if self._baro_rejects >= self._max_rejects:
                self.events.append(
                    EstimatorEvent(stamp_ns, self.source, "reset", "baro offset re-initialised on the reading after repeated rejections")
                )
                self._start_offset(y_m)
            return False
        self._baro_rejects = 0
        return True

    def reported_cov(self, P: np.ndarray) -> np.ndarray:
        """The position-velocity covariance against the truth (6x6): the filter's plus the GPS bias's stationary variance."""
        return super().reported_cov(P[:6, :6])


def _gps_psds(gps: GpsModel) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(bias drift random-walk density, bias stationary variance, default fix covariance diagonal)."""
    sb_h, sb_v = gps.bias_std_m
    drift = np.array([sb_h**2, sb_h**2, sb_v**2]) * (2.0 / gps.bias_tau_s)
    bias_var = np.array([sb_h**2, sb_h**2, sb_v**2])
    n_h, n_v = gps.noise_std_m
    fix_var = np.array([n_h**2, n_h**2, n_v**2])
    return drift, bias_var, fix_var


def _fix_cov(cov_enu_m2: np.ndarray, default_var: np.ndarray) -> np.ndarray:
    cov = np.asarray(cov_enu_m2, dtype=float)
    if cov.shape == (3, 3) and np.all(np.diag(cov) > 0.0):
        return cov
    return np.diag(default_var)


class _GpsTrackedFilter:
    """The GPS half shared by the quadrotor and ship filters: fixes (with re-initialisation
    after repeated rejections, late fixes carried forward) and optional velocities. The
    prediction input is ``a_E`` held since the last update, with ``_extra`` process noise."""

    kf: KinematicFilter
    a_E: np.ndarray
    _extra: np.ndarray | None
    _fix_var: np.ndarray
    _vel_var: float
    _v0_var: float
    _label: str

    def process_fix(self, stamp_ns: int, p_E: np.ndarray, cov_enu_m2: np.ndarray) -> None:
        kf = self.kf
        R = _fix_cov(cov_enu_m2, self._fix_var)
        if not kf.initialised or kf.locked_out:
            if kf.initialised:
                kf.events.append(EstimatorEvent(stamp_ns, kf.source, "reset", "re-initialised on the GPS fix after repeated rejections"))
            kf.initialise(max(stamp_ns, kf.stamp_ns), p_E, R, np.zeros(3), np.eye(3) * self._v0_var)
            return
        p_z, R = _late_to_now(kf, stamp_ns, p_E, R)
        kf.predict(stamp_ns, self.a_E, self._extra)
        kf.update(stamp_ns, p_z, R, 0, f"{self._label} fix")

    def process_velocity(self, stamp_ns: int, v_E: np.ndarray, cov: np.ndarray) -> None:
        kf = self.kf
        if not kf.initialised:
            return
        kf.predict(stamp_ns, self.a_E, self._extra)
        kf.update(stamp_ns, np.asarray(v_E, float), _fix_cov(cov, np.full(3, self._vel_var)), 3, f"{self._label} velocity")


class QuadInertialFilter(_GpsTrackedFilter):
    """Quadrotor position, velocity, accelerometer bias and baro offset (:class:`InsFilter`) from the IMU (prediction),
    GPS and the barometer (updates).

    Prediction input: ``a_E = R_E_Q_reported (f_Q - b_a) - g z_E`` per IMU sample, held (zero-order)
    until the next one. Fix covariance: the record's ``cov_enu_m2`` when it has one,
    otherwise the receiver's nominal noise (``[estimator.sensors] gps_noise_std_m``, the sensor's data sheet).
    Baro: ``[estimator.sensors] baro_*`` (a reading's own variance is not used).
    """

    def __init__(self, cfg: EkfConfig, gps: GpsModel, sensors: SensorBeliefsConfig | None = None) -> None:
        sensors = SensorBeliefsConfig() if sensors is None else sensors
        drift, bias_var, self._fix_var = _gps_psds(gps)
        q, qv = cfg.accel_noise_std_mps2**2, cfg.vertical_accel_noise_std_mps2**2
        psd_baro = 2.0 * sensors.baro_drift_std_m**2 / sensors.baro_drift_tau_s + drift[2]
        self.kf = InsFilter(
            "ekf.quad",
            np.array([q, q, qv]),
            drift,
            bias_var,
            cfg.gate_probability,
            cfg.max_consecutive_rejects,
            accel_bias_std_mps2=sensors.accel_bias_std_mps2,
            accel_bias_walk_std_mps2=cfg.accel_bias_walk_std_mps2,
            baro_noise_std_m=sensors.baro_noise_std_m,
            psd_baro=psd_baro,
        )
        self._v0_var = cfg.initial_velocity_std_mps**2
        self._heading_var = math.radians(cfg.heading_bias_std_deg) ** 2
        self._vel_var = gps.velocity_noise_std_mps**2
        self._label = "gps"
        self.a_E = np.zeros(3)
        self._extra = np.zeros(3)
        self._have_imu = False

    def process_imu(self, stamp_ns: int, R_E_Q_reported: np.ndarray, specific_force_Q: np.ndarray) -> None:
        kf = self.kf
        if kf.initialised:
            kf.predict(stamp_ns, self.a_E, self._extra)
        a = R_E_Q_reported @ specific_force_Q
        a[2] -= GRAVITY_MPS2
        self.a_E = a
        kf.R_E_Q = np.asarray(R_E_Q_reported, dtype=float)
        allowance = self._heading_var * (a[0] * a[0] + a[1] * a[1])
        self._extra[0] = self._extra[1] = allowance
        self._have_imu = True

    def process_baro(self, stamp_ns: int, altitude_m: float) -> None:
        """A baro altitude above the datum (m, :func:`~shipnav.atmosphere.altitude_from_pressure` minus the datum's);
        a reading older than the filter is carried to its time with the vertical velocity."""
        kf = self.kf
        if kf.initialised:
            if stamp_ns < kf.stamp_ns:
                altitude_m += float(kf.x[5]) * (kf.stamp_ns - stamp_ns) * _NS
                stamp_ns = kf.stamp_ns
            kf.predict(stamp_ns, self.a_E, self._extra)
        kf.update_baro(max(stamp_ns, kf.stamp_ns), float(altitude_m))

    @property
    def accel_bias_Q_mps2(self) -> np.ndarray:
        """The estimated accelerometer bias in Q."""
        return self.kf.x[6:9].copy()


class ShipInertialFilter(_GpsTrackedFilter):
    """Ship GPS antenna position and velocity in E, constant-velocity model (docs/paper.md "Ship model")."""

    def __init__(self, cfg: EkfConfig, gps: GpsModel) -> None:
        drift, bias_var, self._fix_var = _gps_psds(gps)
        q = cfg.ship_accel_noise_std_mps2**2
        self.kf = KinematicFilter("ekf.ship", np.array([q, q, q]), drift, bias_var, cfg.gate_probability, cfg.max_consecutive_rejects)
        self._v0_var = cfg.initial_velocity_std_mps**2
        self._vel_var = gps.velocity_noise_std_mps**2
        self._label = "ship gps"
        self.a_E = np.zeros(3)
        self._extra = None


def _late_to_now(kf: KinematicFilter, stamp_ns: int, p_E: np.ndarray, R: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A fix older than the filter (it arrived after newer IMU samples) is carried forward
    to the filter's time with the estimated velocity, ``z + v dt``, and its covariance grows
    by ``dt^2 P_vv``: cheap, and exact for the constant-velocity part of the motion."""
    dt = (kf.stamp_ns - stamp_ns) * _NS
    if dt <= 0.0:
        return np.asarray(p_E, dtype=float), R
    return np.asarray(p_E, dtype=float) + kf.velocity * dt, R + (dt * dt) * kf.velocity_cov


# ---------------------------------------------------------------- compiled kernels
# The filters run per IMU sample (100 Hz) in two filters and per control tick: as numpy
# expressions on 3- and 6-vectors they cost tens of microseconds each; compiled, about one.


@numba.njit(cache=True)
def _propagate_cv(x, P, dt, a, psd_acc, psd_pos):  # pragma: no cover - compiled
    """``x <- F x + [a dt^2/2, a dt]``, ``P <- F P F^T + Q`` with ``F = [[I, dt I], [0, I]]``, written out:
    ``P_pp += dt (P_pv + P_vp) + dt^2 P_vv``, ``P_pv += dt P_vv``, ``P_vp += dt P_vv``; ``Q`` as
    :func:`~shipnav.estimation.common.cv_process_noise` plus ``dt psd_pos`` on the position diagonal."""
    h = 0.5 * dt * dt
    for i in range(3):
        x[i] += x[i + 3] * dt + h * a[i]
        x[i + 3] += a[i] * dt
    FP = np.empty((6, 6))
    for j in range(6):
        for i in range(3):
            FP[i, j] = P[i, j] + dt * P[i + 3, j]
            FP[i + 3, j] = P[i + 3, j]
    for i in range(6):
        for j in range(3):
            P[i, j] = FP[i, j] + dt * FP[i, j + 3]
            P[i, j + 3] = FP[i, j + 3]
    _add_cv_noise(P, dt, psd_acc, psd_pos)


@numba.njit(cache=True)
def _add_cv_noise(P, dt, psd_acc, psd_pos):  # pragma: no cover - compiled
    """``P += Q`` of the ``[p, v]`` block: :func:`~shipnav.estimation.common.cv_process_noise` plus ``dt psd_pos`` on the position."""
    h = 0.5 * dt * dt
    d3 = dt**3 / 3.0
    for i in range(3):
        P[i, i] += d3 * psd_acc[i] + dt * psd_pos[i]
        P[i, i + 3] += h * psd_acc[i]
        P[i + 3, i] += h * psd_acc[i]
        P[i + 3, i + 3] += dt * psd_acc[i]


@numba.njit(cache=True)
def _propagate_ins(x, P, dt, a, R, psd_acc, psd_pos, psd_bias, psd_baro):  # pragma: no cover - compiled
    """The :class:`InsFilter` step: ``a' = a - R b`` held over ``dt``, ``p += v dt + a' dt^2/2``, ``v += a' dt``;
    ``P <- F P F^T + Q`` with ``F = [[I, dt I, -dt^2/2 R, 0], [0, I, -dt R, 0], [0, 0, I, 0], [0, 0, 0, 1]]`` and
    ``Q``: the ``[p, v]`` block of :func:`_propagate_cv`, ``dt psd_bias`` on the bias, ``dt psd_baro`` on ``c``."""
    n = x.shape[0]
    h = 0.5 * dt * dt
    ac = np.empty(3)
    for i in range(3):
        ac[i] = a[i] - (R[i, 0] * x[6] + R[i, 1] * x[7] + R[i, 2] * x[8])
    for i in range(3):
        x[i] += x[i + 3] * dt + h * ac[i]
        x[i + 3] += ac[i] * dt
    # FP = F P: rows of p and v take the v and b rows
    FP = P.copy()
    for j in range(n):
        for i in range(3):
            bp = R[i, 0] * P[6, j] + R[i, 1] * P[7, j] + R[i, 2] * P[8, j]
            FP[i, j] = P[i, j] + dt * P[i + 3, j] - h * bp
            FP[i + 3, j] = P[i + 3, j] - dt * bp
    # P = FP F^T: columns likewise
    for i in range(n):
        for j in range(3):
            bp = FP[i, 6] * R[j, 0] + FP[i, 7] * R[j, 1] + FP[i, 8] * R[j, 2]
            P[i, j] = FP[i, j] + dt * FP[i, j + 3] - h * bp
            P[i, j + 3] = FP[i, j + 3] - dt * bp
        for j in range(6, n):
            P[i, j] = FP[i, j]
    _add_cv_noise(P, dt, psd_acc, psd_pos)
    for i in range(3):
        P[6 + i, 6 + i] += dt * psd_bias[i]
    P[9, 9] += dt * psd_baro


@numba.njit(cache=True)
def _gated_update_baro(x, P, y, r, gate):  # pragma: no cover - compiled
    """Scalar Kalman update with ``y ~ N(x[2] + x[9], r)`` (``h = e_2 + e_9``), applied only if the NIS is within ``gate``;
    returns the NIS. Joseph form, as :func:`gated_update_block`."""
    n = x.shape[0]
    innov = y - x[2] - x[9]
    Ph = np.empty(n)
    for i in range(n):
        Ph[i] = P[i, 2] + P[i, 9]
    S = Ph[2] + Ph[9] + r
    nis = innov * innov / S
    if nis > gate:
        return nis
    K = Ph / S
    for i in range(n):
        x[i] += K[i] * innov
    IKH = np.eye(n)
    for i in range(n):
        IKH[i, 2] -= K[i]
        IKH[i, 9] -= K[i]
    A = IKH @ P
    P[:, :] = A @ IKH.T + r * np.outer(K, K)
    return nis


@numba.njit(cache=True)
def _inv3(S, out):  # pragma: no cover - compiled
    """Inverse of a 3x3 matrix by its adjugate."""
    c00 = S[1, 1] * S[2, 2] - S[1, 2] * S[2, 1]
    c01 = S[1, 2] * S[2, 0] - S[1, 0] * S[2, 2]
    c02 = S[1, 0] * S[2, 1] - S[1, 1] * S[2, 0]
    det = S[0, 0] * c00 + S[0, 1] * c01 + S[0, 2] * c02
    out[0, 0] = c00 / det
    out[1, 0] = c01 / det
    out[2, 0] = c02 / det
    out[0, 1] = (S[0, 2] * S[2, 1] - S[0, 1] * S[2, 2]) / det
    out[1, 1] = (S[0, 0] * S[2, 2] - S[0, 2] * S[2, 0]) / det
    out[2, 1] = (S[0, 1] * S[2, 0] - S[0, 0] * S[2, 1]) / det
    out[0, 2] = (S[0, 1] * S[1, 2] - S[0, 2] * S[1, 1]) / det
    out[1, 2] = (S[0, 2] * S[1, 0] - S[0, 0] * S[1, 2]) / det
    out[2, 2] = (S[0, 0] * S[1, 1] - S[0, 1] * S[1, 0]) / det


@numba.njit(cache=True)
def gated_update_block(x, P, z, R, block, gate):  # pragma: no cover - compiled
    """Kalman update of the 3-block ``x[block:block + 3]`` of an ``n``-state filter with ``z ~ N(x_block, R)``
    (``H`` selects the block), applied only if the NIS ``y^T S^-1 y <= gate``; returns the NIS.

    ``y = z - H x``, ``S = H P H^T + R``, ``K = P H^T S^-1``, ``x += K y``, and the Joseph form
    ``P <- (I - K H) P (I - K H)^T + K R K^T``, so the covariance stays symmetric positive definite
    whatever the gain."""
    n = x.shape[0]
    y = np.empty(3)
    S = np.empty((3, 3))
    for i in range(3):
        y[i] = z[i] - x[block + i]
        for j in range(3):
            S[i, j] = P[block + i, block + j] + R[i, j]
    S_inv = np.empty((3, 3))
    _inv3(S, S_inv)
    nis = 0.0
    for i in range(3):
        for j in range(3):
            nis += y[i] * S_inv[i, j] * y[j]
    if nis > gate:
        return nis
    K = np.zeros((n, 3))
    for i in range(n):
        for j in range(3):
            acc = 0.0
            for k in range(3):
                acc += P[i, block + k] * S_inv[k, j]
            K[i, j] = acc
    for i in range(n):
        acc = 0.0
        for k in range(3):
            acc += K[i, k] * y[k]
        x[i] += acc
    IKH = np.eye(n)
    for i in range(n):
        for k in range(3):
            IKH[i, block + k] -= K[i, k]
    A = IKH @ P
    KR = K @ R
    P[:, :] = A @ IKH.T + KR @ K.T
    return nis


_gated_update = gated_update_block
