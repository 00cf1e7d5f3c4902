"""A seeded kinematic generator for the paper's filters: truth trajectories and the sensor
records a real run would deliver (IMU, GPS of both receivers, tag detections with latency,
attitude commands), consistent with the quadrotor model of docs/paper.md "Quadrotor model" (thrust along body z,
quadratic drag in the body frame from the airspeed, gravity).

The quadrotor follows the pad's smooth motion plus sinusoids at ``altitude_m`` and yaws; its
attitude and collective thrust are solved from the required force; the gyro comes from
finite differences of the attitude. The pad moves at constant velocity plus an optional
white-acceleration random walk (``pad_accel_psd``), and the deck rolls and pitches about
the pad origin. Tags are seen in every frame (no field of view), except in ``occlusions_s``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from shipnav.camera import Camera
from shipnav.config import Scenario
from shipnav.frames import GRAVITY_MPS2, Datum, R_from_euler_zyx, Transform, enu_to_geodetic, rot_x, rot_y, rot_z, so3_exp, so3_log
from shipnav.records import (
    AttitudeCommand,
    GpsFix,
    GpsSource,
    ImuSample,
    QuadTruth,
    SensorBiasTruth,
    ShipTruth,
    TagDetection,
    TagDetections,
)

NS = 1_000_000_000


@dataclass
class SynthConfig:
    duration_s: float = 20.0
    seed: int = 0
    imu_rate_hz: float = 100.0
    gps_rate_hz: float = 10.0
    cam_rate_hz: float = 20.0
    altitude_m: float = 6.0
    heading_bias_deg: float = 0.0
    yaw0_deg: float = 30.0
    yaw_rate_dps: float = 8.0
    yaw_wobble_deg: float = 20.0
    horizontal_amplitude_m: float = 1.5
    ship_v_E: tuple[float, float, float] = (0.0, 2.0, 0.0)
    wind_E: tuple[float, float, float] = (0.0, 0.0, 0.0)
    pad_accel_psd: tuple[float, float, float] = (0.0, 0.0, 0.0)
    deck_roll_deg: float = 2.0
    deck_pitch_deg: float = 1.0
    deck_heave_m: float = 0.0  # the pad's vertical motion: sum of two sinusoids of this total amplitude (m), near deck_heave_period_s
    deck_heave_period_s: float = 7.5
    tag_noise_m: float = 0.03
    tag_attitude_noise_deg: float = 1.0
    attitude_noise_deg: float = 0.5
    yaw_noise_deg: float = 1.0
    gyro_noise: float = 0.005
    gyro_bias_std: float = 0.002
    accel_noise: float = 0.05
    accel_bias_std: float = 0.02
    gps_noise: tuple[float, float] = (0.5, 1.0)
    gps_bias_std: tuple[float, float] = (3.0, 4.0)
    gps_bias_tau_s: float = 300.0
    latency_s: float = 0.0
    exposure_offset_s: float = 0.013
    occlusions_s: tuple[tuple[float, float], ...] = ()
    foreign_tag_every: int = 0  # every n-th frame carries a tag id the pad does not have
    gps_outlier_at_s: float | None = None
    gps_outlier_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    extra: dict = field(default_factory=dict)


@dataclass
class SynthRun:
    records: list  # in delivery order
    t_ns: np.ndarray  # IMU ticks
    p_Qp_M: np.ndarray
    v_Qp_M: np.ndarray
    p_E_Q: np.ndarray
    v_E_Q: np.ndarray
    p_E_M: np.ndarray
    v_E_M: np.ndarray
    gps_bias_quad: np.ndarray
    yaw: np.ndarray
    gps_bias_ship: np.ndarray


class _Trajectory:
    def __init__(self, cfg: SynthConfig, scenario: Scenario) -> None:
        self.cfg = cfg
        self.m = scenario.quadrotor.mass_kg
        self.mu = np.array(scenario.quadrotor.drag_coeff_Q)
        self.vs = np.array(cfg.ship_v_E, dtype=float)
        self.w = np.array(cfg.wind_E, dtype=float)
        self.A = cfg.horizontal_amplitude_m
        self.w1, self.w2, self.w3 = 2 * math.pi / 7.0, 2 * math.pi / 11.0, 2 * math.pi / 9.0

    def quad_pva(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        A, w1, w2, w3 = self.A, self.w1, self.w2, self.w3
        h = self.cfg.altitude_m
        p = self.vs * t + np.array([A * math.sin(w1 * t), A * (math.cos(w2 * t) - 1.0) + 0.5, h + 0.3 * math.sin(w3 * t)])
        v = self.vs + np.array([A * w1 * math.cos(w1 * t), -A * w2 * math.sin(w2 * t), 0.3 * w3 * math.cos(w3 * t)])
        a = np.array([-A * w1 * w1 * math.sin(w1 * t), -A * w2 * w2 * math.cos(w2 * t), -0.3 * w3 * w3 * math.sin(w3 * t)])
        return p, v, a

    def yaw(self, t: float) -> float:
        c = self.cfg
        return math.radians(c.yaw0_deg + c.yaw_rate_dps * t + c.yaw_wobble_deg * math.sin(2 * math.pi * t / 13.0))

    def attitude(self, t: float) -> tuple[np.ndarray, float, np.ndarray]:
        """(R_E_Q, u_z, drag force in Q) realising the trajectory's acceleration."""
        _, v, a = self.quad_pva(t)
        psi = self.yaw(t)
        need = self.m * (a + np.array([0.0, 0.0, GRAVITY_MPS2]))
        R = rot_z(psi)
        drag_Q = np.zeros(3)
        for _ in range(6):
            va_Q = R.T @ (self.w - v)
            drag_Q = self.mu * np.abs(va_Q) * va_Q
            Ft = need - R @ drag_Q
            u = float(np.linalg.norm(Ft))
            wv = rot_z(psi).T @ (Ft / u)
            roll = -math.asin(max(-1.0, min(1.0, wv[1])))
            pitch = math.atan2(wv[0], wv[2])
            R = R_from_euler_zyx(roll, pitch, psi)
        va_Q = R.T @ (self.w - v)
        drag_Q = self.mu * np.abs(va_Q) * va_Q
        u = float(np.linalg.norm(need - R @ drag_Q))
        return R, u, drag_Q


def quiet(**overrides: object) -> SynthConfig:
    """A noise-free, bias-free configuration (for checking the prediction against the truth)."""
    base = dict(
        tag_noise_m=0.0,
        tag_attitude_noise_deg=0.0,
        attitude_noise_deg=0.0,
        yaw_noise_deg=0.0,
        gyro_noise=0.0,
        gyro_bias_std=0.0,
        accel_noise=0.0,
        accel_bias_std=0.0,
        gps_noise=(0.0, 0.0),
        gps_bias_std=(0.0, 0.0),
    )
    base.update(overrides)
    return SynthConfig(**base)  # type: ignore[arg-type]


def truth_velocity_prior(synth: SynthRun):
    """A velocity prior for the BFI filter from the truth (linear interpolation between IMU ticks)."""

    def prior(stamp_ns: int) -> tuple[np.ndarray, np.ndarray]:
        t = synth.t_ns
        v = np.array([np.interp(stamp_ns, t, synth.v_Qp_M[:, i]) for i in range(3)])
        return v, np.eye(3) * 1e-6

    return prior


def generate(cfg: SynthConfig, scenario: Scenario | None = None) -> SynthRun:
    scenario = scenario or Scenario()
    rng = np.random.default_rng(cfg.seed)
    r_imu, r_gps, r_ship_gps, r_tag, r_pad, r_bias = rng.spawn(6)
    traj = _Trajectory(cfg, scenario)
    camera = Camera.from_config(scenario.camera)
    datum = Datum(scenario.datum.lat_deg, scenario.datum.lon_deg, scenario.datum.alt_m)
    dt = 1.0 / cfg.imu_rate_hz
    n = round(cfg.duration_s * cfg.imu_rate_hz) + 1
    gyro_bias = r_bias.normal(0.0, cfg.gyro_bias_std, 3)
    accel_bias = r_bias.normal(0.0, cfg.accel_bias_std, 3)
    heading_bias = math.radians(cfg.heading_bias_deg)
    sb = np.array([cfg.gps_bias_std[0], cfg.gps_bias_std[0], cfg.gps_bias_std[1]])
    b_quad, b_ship = r_bias.normal(0.0, 1.0, 3) * sb, r_bias.normal(0.0, 1.0, 3) * sb
    # pad: constant velocity plus a white-acceleration random walk
    pad_q = np.array(cfg.pad_accel_psd, dtype=float)
    p0_M = np.array([0.0, 0.0, 0.0])
    dev_p, dev_v = np.zeros((n, 3)), np.zeros((n, 3))
    for k in range(1, n):
        acc = r_pad.normal(0.0, 1.0, 3) * np.sqrt(pad_q / dt)
        dev_p[k] = dev_p[k - 1] + dev_v[k - 1] * dt + 0.5 * acc * dt * dt
        dev_v[k] = dev_v[k - 1] + acc * dt
    vs = traj.vs
    heading_M = math.atan2(vs[1], vs[0]) - math.pi / 2 if np.linalg.norm(vs[:2]) > 0 else 0.0

    # heave: two sinusoids at 0.8 and 1.25 times the period, random phases (a narrow band, as a ship's deck moves)
    w_h = 2 * math.pi / cfg.deck_heave_period_s
    phases = r_pad.uniform(0, 2 * math.pi, 2)
    heave = [(0.6 * cfg.deck_heave_m, 1.25 * w_h, phases[0]), (0.4 * cfg.deck_heave_m, 0.8 * w_h, phases[1])]

    def pad_state(t: float, k_float: float) -> tuple[Transform, np.ndarray]:
        k0 = min(int(k_float), n - 2)
        w = k_float - k0
        dp = dev_p[k0] * (1 - w) + dev_p[k0 + 1] * w
        dv = dev_v[k0] * (1 - w) + dev_v[k0 + 1] * w
        roll_d = math.radians(cfg.deck_roll_deg) * math.sin(2 * math.pi * t / 9.0)
        pitch_d = math.radians(cfg.deck_pitch_deg) * math.sin(2 * math.pi * t / 5.0 + 1.0)
        R = rot_z(heading_M) @ rot_x(pitch_d) @ rot_y(roll_d)
        z, vz = 0.0, 0.0
        for amp, w, phase in heave:
            z += amp * math.sin(w * t + phase)
            vz += amp * w * math.cos(w * t + phase)
        return Transform(R, p0_M + vs * t + dp + np.array([0.0, 0.0, z])), vs + dv + np.array([0.0, 0.0, vz])

    records: list[tuple[int, int, object]] = []  # (delivery_ns, order, record)
    t_ns = np.zeros(n, dtype=np.int64)
    out = {k: np.zeros((n, 3)) for k in ("p_Qp_M", "v_Qp_M", "p_E_Q", "v_E_Q", "p_E_M", "v_E_M", "bq", "bs")}
    yaw_true = np.zeros(n)
    att_std = math.radians(cfg.attitude_noise_deg)
    h = 1e-4
    tau = cfg.gps_bias_tau_s
    for k in range(n):
        t = k * dt
        stamp = round(t * NS)
        t_ns[k] = stamp
        p, v, a = traj.quad_pva(t)
        R, u_z, _ = traj.attitude(t)
        Rm, _, _ = traj.attitude(t - h)
        Rp, _, _ = traj.attitude(t + h)
        omega = so3_log(Rm.T @ Rp) / (2 * h)
        f_Q = R.T @ (a + np.array([0.0, 0.0, GRAVITY_MPS2]))
        T_E_M, v_M = pad_state(t, float(k))
        roll, pitch, psi = _rpy(R)
        yaw_true[k] = psi
        R_rep = R_from_euler_zyx(
            roll + r_imu.normal(0.0, att_std),
            pitch + r_imu.normal(0.0, att_std),
            psi + heading_bias + r_imu.normal(0.0, math.radians(cfg.yaw_noise_deg)),
        )
        imu = ImuSample(
            stamp,
            omega + gyro_bias + r_imu.normal(0.0, cfg.gyro_noise, 3),
            f_Q + accel_bias + r_imu.normal(0.0, cfg.accel_noise, 3),
            R_rep,
        )
        records.append((stamp, 0, imu))
        records.append((stamp, 1, AttitudeCommand(stamp, roll, pitch, 0.0, u_z)))
        T_E_Q = Transform(R, p)
        records.append((stamp, 2, QuadTruth(stamp, T_E_Q, v, omega)))
        records.append((stamp, 2, ShipTruth(stamp, T_E_M, v_M)))
        R_Qp_E = rot_z(psi).T
        out["p_Qp_M"][k] = R_Qp_E @ (T_E_M.p - p)
        out["v_Qp_M"][k] = R_Qp_E @ (v_M - v)
        out["p_E_Q"][k], out["v_E_Q"][k], out["p_E_M"][k], out["v_E_M"][k] = p, v, T_E_M.p, v_M
        # GPS (Gauss-Markov bias, exact discretisation at the IMU rate)
        phi = math.exp(-dt / tau)
        b_quad = phi * b_quad + r_bias.normal(0.0, 1.0, 3) * sb * math.sqrt(1 - phi * phi)
        b_ship = phi * b_ship + r_bias.normal(0.0, 1.0, 3) * sb * math.sqrt(1 - phi * phi)
        out["bq"][k] = b_quad
        out["bs"][k] = b_ship
        gps_every = round(cfg.imu_rate_hz / cfg.gps_rate_hz)
        if k % gps_every == 0:
            ng = np.array([cfg.gps_noise[0], cfg.gps_noise[0], cfg.gps_noise[1]])
            yq = p + b_quad + r_gps.normal(0.0, 1.0, 3) * ng
            if cfg.gps_outlier_at_s is not None and abs(t - cfg.gps_outlier_at_s) < 0.5 * dt:
                yq = yq + np.array(cfg.gps_outlier_m)
            ys = T_E_M.p + b_ship + r_ship_gps.normal(0.0, 1.0, 3) * ng
            cov = np.diag(ng**2)
            records.append((stamp, 3, GpsFix(stamp, GpsSource.QUAD, *enu_to_geodetic(yq, datum), cov_enu_m2=cov)))
            records.append((stamp, 3, GpsFix(stamp, GpsSource.SHIP, *enu_to_geodetic(ys, datum), cov_enu_m2=cov)))
            records.append((stamp, 2, SensorBiasTruth(stamp, heading_bias, b_quad.copy(), b_ship.copy(), gyro_bias, accel_bias)))
    # tag detections at exposure times off the IMU grid
    n_frames = int(cfg.duration_s * cfg.cam_rate_hz)
    for j in range(1, n_frames):
        t_e = j / cfg.cam_rate_hz + cfg.exposure_offset_s
        if t_e > cfg.duration_s - 1e-3 or any(a <= t_e < b for a, b in cfg.occlusions_s):
            continue
        p, _, _ = traj.quad_pva(t_e)
        R, _, _ = traj.attitude(t_e)
        T_E_M, _ = pad_state(t_e, t_e * cfg.imu_rate_hz)
        T_C_E = (Transform(R, p) @ camera.T_Q_C).inverse()
        dets = []
        for tag in scenario.tag.pad:
            T_M_tag = Transform(np.eye(3), np.array([tag.offset_M_m[0], tag.offset_M_m[1], 0.0]))
            T_C_tag = T_C_E @ T_E_M @ T_M_tag
            noisy = Transform(
                T_C_tag.R @ so3_exp(r_tag.normal(0.0, math.radians(cfg.tag_attitude_noise_deg), 3)),
                T_C_tag.p + r_tag.normal(0.0, cfg.tag_noise_m, 3),
            )
            dets.append(TagDetection(scenario.tag.family, tag.tag_id, np.zeros((4, 2)), T_C_M=noisy))
        if cfg.foreign_tag_every and j % cfg.foreign_tag_every == 0:
            bogus = Transform(np.eye(3), np.array([3.0, -2.0, 4.0]))
            dets.append(TagDetection(scenario.tag.family, 7, np.zeros((4, 2)), T_C_M=bogus))
        stamp = round(t_e * NS)
        arrival = stamp + round(cfg.latency_s * NS)
        records.append((arrival, 4, TagDetections(stamp, arrival, tuple(dets))))
    records.sort(key=lambda r: (r[0], r[1]))
    return SynthRun(
        [r[2] for r in records],
        t_ns,
        out["p_Qp_M"],
        out["v_Qp_M"],
        out["p_E_Q"],
        out["v_E_Q"],
        out["p_E_M"],
        out["v_E_M"],
        out["bq"],
        yaw_true,
        out["bs"],
    )


def _rpy(R: np.ndarray) -> tuple[float, float, float]:
    pitch = -math.asin(max(-1.0, min(1.0, float(R[2, 0]))))
    return math.atan2(float(R[2, 1]), float(R[2, 2])), pitch, math.atan2(float(R[1, 0]), float(R[0, 0]))


TRUTH = (QuadTruth, ShipTruth, SensorBiasTruth)


@dataclass
class Trace:
    idx: np.ndarray  # IMU tick indices where an estimate was taken
    p_Qp_M: np.ndarray
    v_Qp_M: np.ndarray
    cov_rel: np.ndarray
    valid: np.ndarray
    p_E_Q: np.ndarray
    v_E_Q: np.ndarray
    p_E_S: np.ndarray
    cov_quad: np.ndarray
    estimates: list


def run(estimator, synth: SynthRun, every: int = 1, feed_truth: bool = False) -> Trace:
    """Feed the records in delivery order; after every ``every``-th IMU sample take ``estimate(stamp)``."""
    index = {int(t): i for i, t in enumerate(synth.t_ns)}
    rows = []
    k_imu = 0
    for rec in synth.records:
        if isinstance(rec, TRUTH) and not feed_truth:
            continue
        estimator.process(rec)
        if isinstance(rec, ImuSample):
            k_imu += 1
            if k_imu % every == 0:
                est = estimator.estimate(rec.stamp_ns)
                if est is not None:
                    rows.append((index[rec.stamp_ns], est))
    idx = np.array([r[0] for r in rows])
    ests = [r[1] for r in rows]
    return Trace(
        idx,
        np.array([e.p_Qp_M for e in ests]),
        np.array([e.v_Qp_M for e in ests]),
        np.array([e.cov_relative for e in ests]),
        np.array([e.relative_valid for e in ests]),
        np.array([e.p_E_Q for e in ests]),
        np.array([e.v_E_Q for e in ests]),
        np.array([e.p_E_S for e in ests]),
        np.array([e.cov_quad for e in ests]),
        ests,
    )
