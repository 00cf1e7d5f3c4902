"""The paper's BFI relative filter for stage C (paper eq. 24).

Frames: E (ENU), Q (body), Qp (BFI, the paper's Q': origin at the quadrotor CG, yawed
with the body, level), C (camera), M (pad). ``R_E_Qp = Rz(psi)`` with psi the *true* yaw;
the filter never needs psi itself, only its change, so the magnetometer heading bias
never enters (the paper's point).

State (horizontal per the paper, plus the decoupled vertical axis for the descent)::

    x = [p, v],   p = p_Qp_M = R_Qp_E (P_s - P_E)            (the paper's P_r)
                  v = v_Qp_M = R_Qp_E (Pdot_s - Pdot_E)       (relative velocity in E, resolved in BFI)

``v`` is *not* the time derivative of ``p``'s coordinates: since
``d/dt R_Qp_E = -[w]x R_Qp_E`` with ``w = [0, 0, psidot]``,

    pdot = v - w x p,        vdot = -w x v + a_r,        a_r = R_Qp_E (Pddot_s - Pddot_E).

The paper writes the same motion for ``Pdot_r = pdot``, where the rotating frame shows up as
the ``-2 psidot x Pdot_r`` term of eq. 24; with ``v`` as the state the rotation is exact
and free of that term, and ``v`` is what the paper initialises the rate with
(``R_E^{Q'} (Pdot_s - Pdot_E)``). Over one step, with ``dpsi`` the integrated yaw change and
``a_r`` expressed in the BFI at the step start (paper: "the states are rotated by dpsi"),

    p+ = Rz(dpsi)^T (p + v dt + a_r dt^2 / 2),     v+ = Rz(dpsi)^T (v + a_r dt).

``dpsi`` integrates the ZYX Euler-rate relation ``psidot = (q sin phi + r cos phi) / cos theta``
(the paper integrates the plain z gyro ``r``; see
:func:`~shipnav.estimation.common.yaw_rate_from_gyro`). The ship is constant-velocity, so
``a_r = -R_Qp_E Pddot_E`` (paper eq. 10, the negated quadrotor dynamics), from either

- ``"thrust"`` (the paper): ``a_r = -(R_Qp_Q [0, 0, u_z] / m - g z + R_Qp_Q F_d(v_Q) / m)``,
  ``F_d = -mu_t . |v_Q| . v_Q`` with ``v_Q = -R_Q_Qp v`` (drag in ``-Pdot_r``, wind left out as
  in the paper), ``u_z`` the commanded collective thrust held between commands; or
- ``"accelerometer"``: ``a_r = -(R_Qp_Q f_Q - g z)``, the IMU specific force put into BFI
  with the reported roll and pitch: it contains the real drag, wind included.

Update: every tag detection is a measurement of ``p`` (``H = [I 0]``), see
:func:`~shipnav.estimation.common.body_to_bfi`. The tags of one frame share the roll/pitch
error of ``R_Qp_Q``, so they are not independent: each is gated on its own (chi-square, 3
dof), the accepted ones are fused in the body frame (information-weighted,
:func:`~shipnav.estimation.common.fuse_in_body`) and rotated into BFI once, with the
attitude term counted once. Latency: a detection is
applied at its *exposure* time: the filter keeps ``history_s`` of prediction steps with the
state before each; a late detection is inserted where it belongs (splitting the step it
falls in) and everything after it is re-applied. Initialisation (and re-initialisation after
a tag loss longer than ``tag_loss_timeout_s``): position from the detection, velocity from
the inertial estimates ``R_E_Qp^T (v_E_S - v_E_Q)`` (a caller-supplied prior).

The deck (``[estimator.ekf] deck_*``, the vehicle's beliefs). The pad's vertical motion (heave,
and roll and pitch at the pad) is a damped oscillator ``h'' = -w^2 h - 2 zeta w h' + eps`` of its
height ``h`` about its mean, with the forcing PSD ``4 zeta w^3 sigma_h^2`` that gives the stationary
std ``sigma_h``; the vertical channel is split into the height of the pad's *mean* above the
vehicle, ``r = p_z - h``, driven by the vehicle's acceleration alone, and ``h``: the filter state
is ``[p_x, p_y, r, v_x, v_y, r', h, h', tau_x, tau_x', tau_y, tau_y']`` and a tag measures
``p_z = r + h``. Without tags the heave is predicted by the oscillator and its variance grows
towards ``sigma_h^2``, so a coast over a heaving deck reports its height std honestly. The deck's
tilt ``tau`` (the rotation from level about the pad's x and y axes, ``R_Qp_M = Rz(psi) Exp([tau, 0])``)
is a damped oscillator per axis too, measured by the pad attitude of each frame. What the filter
reports (:meth:`BfiRelativeFilter.state_at`) is ``p_Qp_M``, ``v_Qp_M`` (``p_z = r + h``,
``v_z = r' + h'``), their 6x6 covariance and the pad attitude with the filtered tilt;
:meth:`BfiRelativeFilter.deck_at` gives the deck's motion (``h'``, ``h''``, tilt rates and
accelerations) for the touchdown.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Callable, Sequence
from typing import NamedTuple

import numba
import numpy as np

from shipnav.camera import Camera
from shipnav.config import EkfConfig, Scenario
from shipnav.estimation.common import (
    AttitudeBuffer,
    PadLayout,
    R_Qp_Q_from_roll_pitch,
    TagMeasurement,
    body_to_bfi,
    chi2_gate,
    fuse_in_body,
    roll_pitch_from_R,
    tag_in_body,
    yaw_rate_from_gyro,
)
from shipnav.frames import GRAVITY_MPS2, Transform, rot_z, so3_exp
from shipnav.records import EstimatorEvent, TagDetection

__all__ = ["BfiRelativeFilter", "DeckMotion", "VelocityPrior"]

_NS = 1e-9
_STEP, _MEAS, _INIT, _SKIP = 0, 1, 2, 3
N_STATE = 12
_R, _H, _TX, _TY = 2, 6, 8, 10  # indices: the pad mean's height, the heave, the tilt about x and about y (each oscillator: value, rate)
# reported [p, v] = _T @ x
_T = np.zeros((6, N_STATE))
for _i in range(6):
    _T[_i, _i] = 1.0
_T[2, _H] = 1.0
_T[5, _H + 1] = 1.0
# a tag frame measures [p (3), tau_x, tau_y] = _HM @ x
_HM = np.zeros((5, N_STATE))
_HM[:3] = _T[:3]
_HM[3, _TX] = 1.0
_HM[4, _TY] = 1.0


class DeckMotion(NamedTuple):
    """The deck's motion from the filter's oscillators."""

    v_z_mps: float  # the pad's vertical velocity (up)
    a_z_mps2: float  # its vertical acceleration
    omega_Qp: np.ndarray  # its angular velocity in Qp, rad/s
    alpha_Qp: np.ndarray  # its angular acceleration in Qp, rad/s^2
    cov: np.ndarray  # covariance of [v_z, omega_x, omega_y]


VelocityPrior = Callable[[int], tuple[np.ndarray, np.ndarray] | None]
"""``stamp_ns -> (v_Qp_M, cov)``: the inertial estimate of the relative velocity, or None."""


class _Frame:
    """The tags of one camera frame with the reported roll/pitch at its exposure; after its first
    (gated) application, ``fused`` holds the BFI measurement ``(z, R, R_Qp_M)`` re-used by replays."""

    __slots__ = ("accepted", "att_var", "fused", "pitch", "roll", "stamp_ns", "tags")

    def __init__(self, stamp_ns: int, tags: list[TagMeasurement], roll: float, pitch: float, att_var: tuple[float, float]) -> None:
        self.stamp_ns = stamp_ns
        self.tags = tags
        self.roll = roll
        self.pitch = pitch
        self.att_var = att_var
        self.fused: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self.accepted = 0


def _rz_T(dpsi: float) -> np.ndarray:
    c, s = math.cos(dpsi), math.sin(dpsi)
    return np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])


class BfiRelativeFilter:
    """Paper eq. 24 with the vertical axis added, latency-aware (see the module docstring).

    Feed it :meth:`process_imu` for every IMU sample, :meth:`process_thrust` for every
    attitude command (``"thrust"`` prediction only) and :meth:`process_detections` for every
    camera frame; ask :meth:`state_at` for the estimate.
    """

    @classmethod
    def from_scenario(cls, scenario: Scenario, cfg: EkfConfig | None = None) -> BfiRelativeFilter:
        """The filter for a scenario's pad, camera mount, nominal vehicle, IMU rate and tag-loss timeout (its beliefs only)."""
        return cls(
            scenario.estimator.ekf if cfg is None else cfg,
            PadLayout.from_config(scenario.tag),
            Camera.from_config(scenario.camera).T_Q_C,
            scenario.vehicle.mass_kg,
            scenario.vehicle.drag_coeff_Q,
            scenario.mission.tag_loss_timeout_s,
            scenario.estimator.sensors.imu_rate_hz,
        )

    def __init__(
        self,
        cfg: EkfConfig,
        layout: PadLayout,
        T_Q_C: Transform,
        mass_kg: float,
        drag_coeff_Q: Sequence[float],
        tag_loss_timeout_s: float,
        imu_rate_hz: float = 100.0,
    ) -> None:
        self.mode = cfg.relative_prediction
        self.layout = layout
        self.T_Q_C = T_Q_C
        self.mass_kg = float(mass_kg)
        self.mu_Q = np.asarray(drag_coeff_Q, dtype=float)
        self.timeout_ns = int(tag_loss_timeout_s * 1e9)
        self.history_ns = int(cfg.history_s * 1e9)
        qh, qv = cfg.relative_accel_noise_std_mps2**2, cfg.relative_vertical_accel_noise_std_mps2**2
        self._psd = np.array([qh, qh, qv])
        # the deck oscillators (heave, tilt x, tilt y): rows [omega0, zeta, forcing PSD], and their stationary stds (value, rate)
        self._osc = np.zeros((3, 3))
        self._osc_std = np.zeros((3, 2))
        periods = (cfg.deck_heave_period_s, *cfg.deck_tilt_periods_s)
        dampings = (cfg.deck_heave_damping, *cfg.deck_tilt_damping)
        stds = (cfg.deck_heave_std_m, *(math.radians(d) for d in cfg.deck_tilt_std_deg))
        for k, (period, zeta, std) in enumerate(zip(periods, dampings, stds, strict=True)):
            if period > 0.0:
                w0 = 2.0 * math.pi / period
                self._osc[k] = (w0, zeta, 4.0 * zeta * w0**3 * std**2)
                self._osc_std[k] = (std, w0 * std)
        self._tilt_on = bool(self._osc[1, 0] > 0.0 and self._osc[2, 0] > 0.0)
        self._thrust_mode = self.mode == "thrust"
        self._gyro_var = cfg.yaw_rate_noise_std_radps**2
        self._tag_std = cfg.tag_position_std_m
        self._tag_att_std = math.radians(cfg.tag_attitude_std_deg)
        self._att_var = math.radians(cfg.attitude_std_deg) ** 2
        self._v0_var = cfg.initial_velocity_std_mps**2
        self._gate = chi2_gate(cfg.gate_probability, 3)
        self._max_rejects = cfg.max_consecutive_rejects
        self.attitude = AttitudeBuffer(max(8, int(cfg.history_s * imu_rate_hz * 1.5) + 8))
        self.events: list[EstimatorEvent] = []
        # current state
        self.x = np.zeros(N_STATE)  # the internal state (module docstring); state_at reports p_Qp_M, v_Qp_M
        self.P = np.eye(N_STATE) * 1e6
        self.R_Qp_M = np.eye(3)
        self.stamp_ns: int | None = None
        self.initialised = False
        self.last_tag_ns: int | None = None
        self.init_ns: int | None = None  # exposure time of the detection that (re-)initialised the filter
        self._min_span_ns = int(cfg.min_tag_span_s * 1e9)
        self._max_coast_var = cfg.max_coast_std_m**2
        self._rejects = 0
        # last IMU sample's input: (stamp, yaw rate, a_in, roll, pitch, attitude variance)
        self._last: tuple[int, float, np.ndarray, float, float] | None = None
        self._att_var_imu = (self._att_var, self._att_var)
        self._thrust_N: float | None = None
        self._warned_thrust = False
        # history: [t_ns, kind, payload, x_before, P_before, R_before]
        self._hist: list[list] = []

    # ---------------------------------------------------------------- inputs
    def process_thrust(self, thrust_N: float) -> None:
        """The commanded collective thrust ``u_z`` (held until the next command)."""
        self._thrust_N = float(thrust_N)

    def _input(self, R_E_Q: np.ndarray, gyro_Q: np.ndarray, f_Q: np.ndarray, stamp_ns: int) -> tuple[float, np.ndarray, float, float]:
        roll, pitch = roll_pitch_from_R(R_E_Q)
        yaw_rate = yaw_rate_from_gyro(gyro_Q, roll, pitch)
        if self.mode == "accelerometer":
            a_in = -(R_Qp_Q_from_roll_pitch(roll, pitch) @ f_Q)
            a_in[2] += GRAVITY_MPS2
        else:
            thrust = self._thrust_N
            if thrust is None:
                thrust = self.mass_kg * GRAVITY_MPS2 / max(math.cos(roll) * math.cos(pitch), 0.2)
                if not self._warned_thrust:
                    self._warned_thrust = True
                    self.events.append(EstimatorEvent(stamp_ns, "ekf.bfi", "warning", "no AttitudeCommand yet: hover thrust assumed"))
            # -(R_Qp_Q e_z) u_z / m + g e_z, R_Qp_Q e_z = [sin(theta) cos(phi), -sin(phi), cos(theta) cos(phi)]
            k = thrust / self.mass_kg
            cr = math.cos(roll)
            a_in = np.array([-(math.sin(pitch) * cr * k), -(-math.sin(roll) * k), -(math.cos(pitch) * cr * k) + GRAVITY_MPS2])
        return yaw_rate, a_in, roll, pitch

    def process_imu(
        self, stamp_ns: int, R_E_Q_reported: np.ndarray, gyro_Q_radps: np.ndarray, specific_force_Q: np.ndarray, attitude_cov: np.ndarray
    ) -> None:
        """One IMU sample: buffer its roll/pitch and predict over the interval since the last
        sample with the trapezoid of the two samples' yaw rates and relative accelerations."""
        yaw_rate, a_in, roll, pitch = self._input(R_E_Q_reported, gyro_Q_radps, specific_force_Q, stamp_ns)
        self.attitude.push(stamp_ns, roll, pitch, math.atan2(float(R_E_Q_reported[1, 0]), float(R_E_Q_reported[0, 0])))
        if attitude_cov[0, 0] > 0.0 and attitude_cov[1, 1] > 0.0:
            self._att_var_imu = (float(attitude_cov[0, 0]), float(attitude_cov[1, 1]))
        last = self._last
        self._last = (stamp_ns, yaw_rate, a_in, roll, pitch)
        if last is None:
            return
        t0 = last[0] if self.stamp_ns is None else max(last[0], self.stamp_ns)
        dt = (stamp_ns - t0) * _NS
        if dt <= 0.0:
            return
        dpsi = 0.5 * (last[1] + yaw_rate) * dt
        c, s = math.cos(dpsi), math.sin(dpsi)
        a0x, a0y, a0z = last[2].tolist()
        ax, ay, az = a_in.tolist()
        # the trapezoid of the two inputs, the second one expressed in the BFI at t0
        a_mid = np.array([0.5 * (a0x + (c * ax - s * ay)), 0.5 * (a0y + (s * ax + c * ay)), 0.5 * (a0z + az)])
        step = (stamp_ns, dpsi, a_mid, 0.5 * (last[3] + roll), 0.5 * (last[4] + pitch))
        self._append(t0, _STEP, step)
        self._prune(stamp_ns)

    # ------------------------------------------------------------ prediction
    def _propagate(
        self, x: np.ndarray, P: np.ndarray, R_pad: np.ndarray, dt: float, dpsi: float, a_in: np.ndarray, roll: float, pitch: float
    ) -> None:
        """In place: one prediction step of paper eq. 24 (see the module docstring)."""
        if dt > 0.0:
            _propagate_bfi(
                x, P, R_pad, dt, dpsi, a_in, roll, pitch, self._thrust_mode, self.mu_Q, self.mass_kg, self._psd, self._gyro_var, self._osc
            )

    def _apply(self, entry: list, x: np.ndarray, P: np.ndarray, R_pad: np.ndarray, t_now: int, gate: bool) -> int:
        """Apply one history entry to ``(x, P, R_pad)`` at time ``t_now``; returns the new time."""
        kind, payload = entry[1], entry[2]
        if kind == _STEP:
            t1, dpsi, a_in, roll, pitch = payload
            self._propagate(x, P, R_pad, (t1 - entry[0]) * _NS, dpsi, a_in, roll, pitch)
            return t1
        if kind == _INIT:
            frame, v0, cov_v = payload
            z, R, R_Qp_M = self._fused(frame, frame.tags)
            self._initial(x, P, z, R, R_Qp_M, v0, cov_v, frame)
            R_pad[:] = R_Qp_M
            return entry[0]
        if kind == _MEAS:
            frame = payload
            if gate:
                kept = []
                p_pred = _T[:3] @ x
                P_pred = _T[:3] @ P @ _T[:3].T
                for tag in frame.tags:
                    z_i, R_i = body_to_bfi(tag.p_Q_M, tag.cov_Q_m2, frame.roll, frame.pitch, frame.att_var)
                    y = z_i - p_pred
                    nis = float(y @ np.linalg.solve(P_pred + R_i, y))
                    if nis > self._gate:
                        self.events.append(
                            EstimatorEvent(frame.stamp_ns, "ekf.bfi", "gate_reject", f"tag {tag.tag_id}: NIS {nis:.1f} > {self._gate:.1f}")
                        )
                    else:
                        kept.append(tag)
                if not kept:
                    entry[1] = _SKIP
                    self._rejects += 1
                    return entry[0]
                self._rejects = 0
                self.last_tag_ns = max(self.last_tag_ns or frame.stamp_ns, frame.stamp_ns)
                frame.fused = self._fused(frame, kept)
                frame.accepted = len(kept)
            z, R, R_Qp_M = frame.fused
            if self._tilt_on:
                zt = np.concatenate([z, _tilt_of(R_Qp_M)])
                Rt = np.zeros((5, 5))
                Rt[:3, :3] = R
                Rt[3, 3] = Rt[4, 4] = self._tilt_var(frame)
                _update(x, P, zt, Rt, _HM)
            else:
                _update(x, P, z, R, _HM[:3])
            R_pad[:] = R_Qp_M
            return entry[0]
        return entry[0]

    def _tilt_var(self, frame: _Frame) -> float:
        """Variance of the deck tilt measured by a frame: the tag's attitude error and the reported roll/pitch's."""
        return self._tag_att_std**2 + 0.5 * (frame.att_var[0] + frame.att_var[1])

    def _initial(
        self,
        x: np.ndarray,
        P: np.ndarray,
        z: np.ndarray,
        R: np.ndarray,
        R_Qp_M: np.ndarray,
        v0: np.ndarray,
        cov_v: np.ndarray,
        frame: _Frame,
    ) -> None:
        """The state from the first detection: the deck's heave at its stationary spread about 0 (so that ``r + h``
        has the measurement's variance), the tilt as measured with its rate at the stationary spread."""
        x[:] = 0.0
        P[:] = 0.0
        x[:3], x[3:6] = z, v0
        P[:3, :3] = R
        P[3:6, 3:6] = cov_v
        s_h, s_hd = self._osc_std[0]
        P[_R, _R] += s_h**2
        P[_H, _H] = s_h**2
        P[_R, _H] = P[_H, _R] = -(s_h**2)
        P[_H + 1, _H + 1] = s_hd**2
        if self._tilt_on:
            x[_TX], x[_TY] = _tilt_of(R_Qp_M)
            var = self._tilt_var(frame)
            for k, i in ((1, _TX), (2, _TY)):
                P[i, i] = var
                P[i + 1, i + 1] = self._osc_std[k, 1] ** 2

    @staticmethod
    def _fused(frame: _Frame, tags: Sequence[TagMeasurement]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        p_Q, cov_Q = fuse_in_body(tags)
        z, R = body_to_bfi(p_Q, cov_Q, frame.roll, frame.pitch, frame.att_var)
        return z, R, R_Qp_Q_from_roll_pitch(frame.roll, frame.pitch) @ tags[0].R_Q_M

    def _append(self, t_ns: int, kind: int, payload: object) -> None:
        entry = [t_ns, kind, payload, self.x.copy(), self.P.copy(), self.R_Qp_M.copy()]
        self._hist.append(entry)
        if self.initialised or kind == _INIT:
            self.stamp_ns = self._apply(entry, self.x, self.P, self.R_Qp_M, t_ns, gate=False)
            if kind == _INIT:
                self.initialised = True
        else:
            self.stamp_ns = payload[0] if kind == _STEP else t_ns  # type: ignore[index]

    def _prune(self, now_ns: int) -> None:
        hist = self._hist
        if len(hist) > 2 and hist[0][0] < now_ns - self.history_ns - 100_000_000:
            k = bisect.bisect_left(hist, now_ns - self.history_ns, key=lambda e: e[0])
            del hist[: max(0, min(k, len(hist) - 1))]

    # ---------------------------------------------------------------- update
    def convert(self, stamp_ns: int, detections: Sequence[TagDetection]) -> _Frame | None:
        """The detections of one frame -> body-frame pad measurements and the roll/pitch at the
        exposure time; drops (with an event) unknown ids, another family, missing poses, and
        frames outside the attitude buffer."""
        rpy = self.attitude.interpolate(stamp_ns)
        if rpy is None:
            self.events.append(EstimatorEvent(stamp_ns, "ekf.bfi", "tag_dropped", "exposure time outside the IMU attitude buffer"))
            return None
        tags: list[TagMeasurement] = []
        for det in detections:
            offset = self.layout.p_tag_pad.get(det.tag_id)
            if offset is None or det.family != self.layout.family or det.T_C_M is None:
                why = "no pose" if det.T_C_M is None else f"{det.family} id {det.tag_id} is not in the pad layout"
                self.events.append(EstimatorEvent(stamp_ns, "ekf.bfi", "tag_dropped", why))
                continue
            tags.append(tag_in_body(det.T_C_M, offset, self.T_Q_C, self._tag_std, self._tag_att_std, det.tag_id))
        if not tags:
            return None
        return _Frame(stamp_ns, tags, rpy[0], rpy[1], self._att_var_imu)

    def process_detections(self, stamp_ns: int, detections: Sequence[TagDetection], velocity_prior: VelocityPrior | None = None) -> int:
        """Fuse one camera frame (exposure ``stamp_ns``); returns how many tags were accepted."""
        frame = self.convert(stamp_ns, detections)
        if frame is None:
            return 0
        hist = self._hist
        if not hist or self._last is None:
            self.events.append(EstimatorEvent(stamp_ns, "ekf.bfi", "tag_dropped", "no IMU data yet"))
            return 0
        if stamp_ns < hist[0][0]:
            self.events.append(
                EstimatorEvent(
                    stamp_ns, "ekf.bfi", "tag_dropped", f"exposure {(self.stamp_ns - stamp_ns) * _NS:.3f} s ago, beyond history_s"
                )
            )
            return 0
        stale = (
            not self.initialised
            or self.last_tag_ns is None
            or stamp_ns - self.last_tag_ns > self.timeout_ns
            or self._rejects >= self._max_rejects
        )
        if stamp_ns >= self.stamp_ns:  # newer than the last IMU sample: hold its input
            _, yaw_rate, a_in, roll, pitch = self._last
            dt = (stamp_ns - self.stamp_ns) * _NS
            if dt > 0.0:
                self._append(self.stamp_ns, _STEP, (stamp_ns, yaw_rate * dt, a_in, roll, pitch))
        i = self._split_at(stamp_ns)
        if stale:
            v0, cov_v = np.zeros(3), np.eye(3) * self._v0_var
            prior = velocity_prior(stamp_ns) if velocity_prior is not None else None
            if prior is not None:
                v0, cov_v = prior
            why = "first detection" if not self.initialised else "re-initialised after tag loss or repeated rejections"
            self.events.append(EstimatorEvent(stamp_ns, "ekf.bfi", "init", why))
            hist.insert(i, [stamp_ns, _INIT, (frame, np.asarray(v0, float), np.asarray(cov_v, float)), None, None, None])
            del hist[:i]  # nothing before a (re-)initialisation matters any more
            i = 1
            x, P, R_pad, t = np.zeros(N_STATE), np.eye(N_STATE), np.eye(3), stamp_ns
            self.initialised = True
            self.last_tag_ns = self.init_ns = stamp_ns
            self._rejects = 0
            start = 0
        else:
            prev = hist[i - 1]  # i >= 1: stamp_ns >= hist[0][0]
            x, P, R_pad = prev[3].copy(), prev[4].copy(), prev[5].copy()
            t = self._apply(prev, x, P, R_pad, prev[0], gate=False)
            start = i
        new = None
        if not stale:
            new = [stamp_ns, _MEAS, frame, None, None, None]
            hist.insert(i, new)
        for entry in hist[start:]:
            entry[3], entry[4], entry[5] = x.copy(), P.copy(), R_pad.copy()
            t = self._apply(entry, x, P, R_pad, t, gate=entry is new)
        self.x, self.P, self.R_Qp_M, self.stamp_ns = x, P, R_pad, max(t, self.stamp_ns)
        return len(frame.tags) if stale else frame.accepted

    def _split_at(self, t_ns: int) -> int:
        """Index at which entries stamped ``t_ns`` go (after those at or before it), splitting the
        prediction step that straddles ``t_ns`` so that the measurement falls between its halves."""
        hist = self._hist
        i = bisect.bisect_right(hist, t_ns, key=lambda e: e[0])
        prev = hist[i - 1] if i > 0 else None
        if prev is not None and prev[1] == _STEP and prev[2][0] > t_ns:
            t1, dpsi, a_in, roll, pitch = prev[2]
            frac = (t_ns - prev[0]) / float(t1 - prev[0])
            prev[2] = (t_ns, dpsi * frac, a_in, roll, pitch)
            # the second half's acceleration is expressed in the BFI at the split point
            a2 = _rz_T(dpsi * frac) @ a_in
            hist.insert(i, [t_ns, _STEP, (t1, dpsi * (1.0 - frac), a2, roll, pitch), None, None, None])
            return i
        return i

    # ---------------------------------------------------------------- output
    def _internal_at(self, stamp_ns: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The internal ``(x, P, R_pad)`` propagated to ``stamp_ns`` with the last IMU input held; the filter is unchanged."""
        x, P, R_pad = self.x.copy(), self.P.copy(), self.R_Qp_M.copy()
        if self._last is not None and self.stamp_ns is not None and stamp_ns > self.stamp_ns:
            _, yaw_rate, a_in, roll, pitch = self._last
            dt = (stamp_ns - self.stamp_ns) * _NS
            self._propagate(x, P, R_pad, dt, yaw_rate * dt, a_in, roll, pitch)
        return x, P, R_pad

    def _pad_attitude(self, x: np.ndarray, R_pad: np.ndarray) -> np.ndarray:
        """``R_Qp_M``: the last measured one carried by the yaw, with the filtered tilt when the tilt is modelled."""
        if not self._tilt_on:
            return R_pad
        psi = math.atan2(float(R_pad[1, 0]), float(R_pad[0, 0]))
        return rot_z(psi) @ so3_exp(np.array([x[_TX], x[_TY], 0.0]))

    def state_at(self, stamp_ns: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(x, P, R_Qp_M)`` at ``stamp_ns`` (the last IMU input held; the filter is unchanged): ``x = [p_Qp_M, v_Qp_M]``,
        its 6x6 covariance and the pad attitude."""
        x, P, R_pad = self._internal_at(stamp_ns)
        return _T @ x, _T @ P @ _T.T, self._pad_attitude(x, R_pad)

    def deck_at(self, stamp_ns: int) -> DeckMotion:
        """The deck's motion at ``stamp_ns`` from the oscillators (:class:`DeckMotion`); zeros where a part is not modelled."""
        x, P, R_pad = self._internal_at(stamp_ns)
        R = self._pad_attitude(x, R_pad)
        (w_h, z_h, _), (w_x, z_x, _), (w_y, z_y, _) = self._osc
        a_z = -(w_h**2) * x[_H] - 2.0 * z_h * w_h * x[_H + 1]
        omega_M = np.array([x[_TX + 1], x[_TY + 1], 0.0])
        alpha_M = np.array([-(w_x**2) * x[_TX] - 2.0 * z_x * w_x * x[_TX + 1], -(w_y**2) * x[_TY] - 2.0 * z_y * w_y * x[_TY + 1], 0.0])
        J = np.zeros((3, N_STATE))
        J[0, _H + 1] = 1.0
        J[1:, _TX + 1] = R[:2, 0]
        J[1:, _TY + 1] = R[:2, 1]
        if not self._tilt_on:
            omega_M[:], alpha_M[:], J[1:] = 0.0, 0.0, 0.0
        return DeckMotion(float(x[_H + 1]), float(a_z), R @ omega_M, R @ alpha_M, J @ P @ J.T)

    def relative_valid(self, stamp_ns: int, P: np.ndarray) -> bool:
        """A tag was accepted within ``tag_loss_timeout_s`` of ``stamp_ns``, tags have been
        tracked over at least ``min_tag_span_s`` since the initialisation (after a glimpse the
        velocity is still the inertial filters', metres per second off with the heading bias),
        and the horizontal and vertical position stds of ``P`` (the reported 6x6 covariance at
        ``stamp_ns``) are at most ``max_coast_std_m`` (a coast on a poor velocity, or over a
        heaving deck, ends before the timeout)."""
        if not self.initialised or self.last_tag_ns is None or self.init_ns is None:
            return False
        return (
            stamp_ns - self.last_tag_ns <= self.timeout_ns
            and self.last_tag_ns - self.init_ns >= self._min_span_ns
            and max(P[0, 0], P[1, 1], P[2, 2]) <= self._max_coast_var
        )


def _tilt_of(R_Qp_M: np.ndarray) -> np.ndarray:
    """The deck's tilt ``tau`` from level about the pad's x and y axes: ``(u_y, -u_x)`` of the up direction in the pad's
    axes ``u = R^T e_z`` (``R = Rz(psi) Exp([tau, 0])`` to first order)."""
    u = np.asarray(R_Qp_M, dtype=float)[2]
    return np.array([u[1], -u[0]])


def _update(x: np.ndarray, P: np.ndarray, z: np.ndarray, R: np.ndarray, H: np.ndarray) -> None:
    """In place: the Kalman update with ``z ~ N(H x, R)``, Joseph form (stays symmetric positive definite)."""
    S = H @ P @ H.T + R
    K = np.linalg.solve(S, H @ P).T
    x += K @ (z - H @ x)
    IKH = np.eye(x.shape[0]) - K @ H
    P[:] = IKH @ P @ IKH.T + K @ R @ K.T


@numba.njit(cache=True)
def _propagate_bfi(x, P, R_pad, dt, dpsi, a_in, roll, pitch, thrust_mode, mu_Q, mass, psd, gyro_var, osc):  # pragma: no cover - compiled
    """One prediction step of paper eq. 24 in place (see the module docstring):

    ``p+ = Rz(dpsi)^T (p + v dt + a dt^2 / 2)``, ``v+ = Rz(dpsi)^T (v + a dt)``, ``R_pad+ = Rz(dpsi)^T R_pad``,
    ``P+ = F P F^T + Q(dt) + var_dpsi j j^T``. In ``"thrust"`` mode ``a = a_in - R_Qp_Q F_d(v_Q) / m``
    with ``v_Q = -R_Qp_Q^T v`` and ``D = d a / d v = -(2 / m) R_Qp_Q diag(mu |v_Q|) R_Qp_Q^T`` enters
    ``F = [[Rz^T, Rz^T (dt I + dt^2 / 2 D)], [0, Rz^T (I + dt D)]]``; otherwise ``D = 0``.
    ``Q`` is the white relative acceleration (``cv_process_noise``; horizontally isotropic, so
    unchanged by Rz); ``j = [x1, -x0, 0, x4, -x3, 0, 0...]`` is ``d x+ / d dpsi`` and
    ``var_dpsi = gyro_var dt^2`` the yaw increment's noise. ``x[:6]`` is ``[p_x, p_y, r, v_x, v_y, r']``; the
    deck oscillators ``osc[k] = (omega0, zeta, q)`` on ``x[6 + 2k], x[7 + 2k]`` step by ``F_k = I + A dt + A^2 dt^2 / 2``,
    ``A = [[0, 1], [-omega0^2, -2 zeta omega0]]``, with the white forcing's ``q [[dt^3/3, dt^2/2], [dt^2/2, dt]]``."""
    n = x.shape[0]
    a = np.empty(3)
    D = np.zeros((3, 3))
    if thrust_mode:
        cr, sr = math.cos(roll), math.sin(roll)
        cp, sp = math.cos(pitch), math.sin(pitch)
        R = np.empty((3, 3))  # R_Qp_Q = Ry(theta) Rx(phi)
        R[0, 0], R[0, 1], R[0, 2] = cp, sp * sr, sp * cr
        R[1, 0], R[1, 1], R[1, 2] = 0.0, cr, -sr
        R[2, 0], R[2, 1], R[2, 2] = -sp, cp * sr, cp * cr
        f = np.empty(3)
        mu_abs = np.empty(3)
        for i in range(3):
            v_Qi = -(R[0, i] * x[3] + R[1, i] * x[4] + R[2, i] * x[5])
            mu_abs[i] = mu_Q[i] * abs(v_Qi)
            f[i] = -mu_abs[i] * v_Qi
        for i in range(3):
            a[i] = a_in[i] - (R[i, 0] * f[0] + R[i, 1] * f[1] + R[i, 2] * f[2]) / mass
            for j in range(3):
                D[i, j] = (-2.0 / mass) * (R[i, 0] * mu_abs[0] * R[j, 0] + R[i, 1] * mu_abs[1] * R[j, 1] + R[i, 2] * mu_abs[2] * R[j, 2])
    else:
        for i in range(3):
            a[i] = a_in[i]
    c, s = math.cos(dpsi), math.sin(dpsi)
    h = 0.5 * dt * dt
    p0 = x[0] + x[3] * dt + h * a[0]
    p1 = x[1] + x[4] * dt + h * a[1]
    p2 = x[2] + x[5] * dt + h * a[2]
    v0 = x[3] + a[0] * dt
    v1 = x[4] + a[1] * dt
    v2 = x[5] + a[2] * dt
    x[0], x[1], x[2] = c * p0 + s * p1, -s * p0 + c * p1, p2
    x[3], x[4], x[5] = c * v0 + s * v1, -s * v0 + c * v1, v2
    # F = [[Rz^T, Rz^T B], [0, Rz^T C]], B = dt I + dt^2/2 D, C = I + dt D; Rz^T rows: [c, s, 0], [-s, c, 0], [0, 0, 1]
    F = np.zeros((n, n))
    F[0, 0], F[0, 1], F[1, 0], F[1, 1], F[2, 2] = c, s, -s, c, 1.0
    for j in range(3):
        b0 = dt * (1.0 if j == 0 else 0.0) + h * D[0, j]
        b1 = dt * (1.0 if j == 1 else 0.0) + h * D[1, j]
        b2 = dt * (1.0 if j == 2 else 0.0) + h * D[2, j]
        c0 = (1.0 if j == 0 else 0.0) + dt * D[0, j]
        c1 = (1.0 if j == 1 else 0.0) + dt * D[1, j]
        c2 = (1.0 if j == 2 else 0.0) + dt * D[2, j]
        F[0, 3 + j], F[1, 3 + j], F[2, 3 + j] = c * b0 + s * b1, -s * b0 + c * b1, b2
        F[3, 3 + j], F[4, 3 + j], F[5, 3 + j] = c * c0 + s * c1, -s * c0 + c * c1, c2
    for k in range(osc.shape[0]):
        b = 6 + 2 * k
        if b + 1 >= n:
            break
        w, z = osc[k, 0], osc[k, 1]
        a10, a11 = -w * w, -2.0 * z * w  # A = [[0, 1], [a10, a11]], A^2 = [[a10, a11], [a11 a10, a10 + a11^2]]
        F[b, b] = 1.0 + h * a10
        F[b, b + 1] = dt + h * a11
        F[b + 1, b] = dt * a10 + h * a11 * a10
        F[b + 1, b + 1] = 1.0 + dt * a11 + h * (a10 + a11 * a11)
        s0, s1 = x[b], x[b + 1]
        x[b] = F[b, b] * s0 + F[b, b + 1] * s1
        x[b + 1] = F[b + 1, b] * s0 + F[b + 1, b + 1] * s1
    FP = np.zeros((n, n))
    for i in range(n):
        for k in range(n):
            f = F[i, k]
            if f != 0.0:
                for j in range(n):
                    FP[i, j] += f * P[k, j]
    for i in range(n):
        for j in range(i, n):
            acc = 0.0
            for k in range(n):
                fjk = F[j, k]
                if fjk != 0.0:
                    acc += FP[i, k] * fjk
            P[i, j] = acc
            P[j, i] = acc
    d3 = dt**3 / 3.0
    for i in range(3):
        P[i, i] += d3 * psd[i]
        P[i, i + 3] += h * psd[i]
        P[i + 3, i] += h * psd[i]
        P[i + 3, i + 3] += dt * psd[i]
    for k in range(osc.shape[0]):
        b = 6 + 2 * k
        if b + 1 >= n:
            break
        q = osc[k, 2]
        P[b, b] += d3 * q
        P[b, b + 1] += h * q
        P[b + 1, b] += h * q
        P[b + 1, b + 1] += dt * q
    var_dpsi = gyro_var * dt * dt
    if var_dpsi > 0.0:
        j6 = (x[1], -x[0], 0.0, x[4], -x[3], 0.0)
        for r in range(6):
            for k in range(6):
                P[r, k] += var_dpsi * j6[r] * j6[k]
    for j in range(3):
        r0, r1 = R_pad[0, j], R_pad[1, j]
        R_pad[0, j] = c * r0 + s * r1
        R_pad[1, j] = -s * r0 + c * r1
