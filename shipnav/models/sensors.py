"""Sensor models (docs/paper.md "Sensor models"): IMU with reported attitude, GPS, synthetic AprilTag.

Frames: ``E`` East-North-Up, ``Q`` quadrotor body, ``C`` camera, ``M`` landing pad. Each
sensor owns its numpy Generator; measurements are built from the truth passed in.

- First-order Gauss-Markov biases ``bdot = -b / tau + eps_b``, discretised exactly:
  ``b+ = exp(-dt / tau) b + sigma sqrt(1 - exp(-2 dt / tau)) n`` (steady-state std sigma).
- IMU: ``gyro = omega_Q + b_g + eps``, ``accel = R_E_Q^T (Pddot_E - g_vec) + b_a + eps`` with
  ``g_vec = [0, 0, -g]`` (reads +g on body z at rest), constant biases drawn per run. The
  autopilot's attitude ``R_E_Q_reported = Rz(b_psi + eps_psi) R_zyx(phi + eps_phi, theta + eps_theta, psi)``,
  i.e. ZYX Euler angles with white noise on roll and pitch, and yaw offset by the magnetometer
  bias ``b_psi = heading_bias_deg + g(t)``, g a Gauss-Markov process starting at 0.
- GPS: ``y = P + b_P + eps_P`` reported as latitude/longitude/altitude around the datum,
  ``cov_enu_m2 = diag(sigma_h^2, sigma_h^2, sigma_v^2)``; bias per axis Gauss-Markov
  (horizontal std, horizontal std, vertical std); no fixes during outages (the bias walks on).
- Barometer: static pressure ``p = p_ISA(h + d + eps)`` (:mod:`shipnav.atmosphere`, the day's sea-level
  pressure) at the altitude ``h = datum altitude + P_z``, with ``d`` a Gauss-Markov drift and ``eps`` white,
  both in metres; the reported variance is the white noise's in Pa^2. No ground effect near the deck.
- AprilTag (synthetic): the pose ``T_C_tag`` of each pad tag (axes of M, origin at the tag
  centre) with position noise in C and a small-rotation attitude noise
  ``R_meas = Exp(eps) R_C_tag``; corners projected from the noisy pose. Seen when all four
  corners are in the image, the distance is at most ``range_per_size * size``, the angle
  between the optical axis and the tag's (reversed) normal is at most ``max_off_axis_deg``,
  not occluded and not dropped.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from shipnav.atmosphere import pressure_from_altitude, pressure_per_metre
from shipnav.camera import Camera
from shipnav.config import BaroConfig, GpsConfig, ImuConfig, TagConfig
from shipnav.frames import GRAVITY_MPS2, Datum, Transform, enu_to_geodetic, so3_exp
from shipnav.records import NS_PER_S, BaroPressure, GpsFix, GpsSource, GpsVelocity, ImuSample, TagDetection, TagDetections

__all__ = ["BaroSensor", "GaussMarkov", "GpsSensor", "ImuSensor", "TagSensor", "tag_corners_tag"]


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


class GaussMarkov:
    """A vector of independent first-order Gauss-Markov processes (exact discretisation)."""

    def __init__(self, sigma: np.ndarray, tau_s: float, rng: np.random.Generator, initial: np.ndarray | None = None) -> None:
        self.sigma = np.asarray(sigma, dtype=float)
        self.tau_s = tau_s
        self._rng = rng
        self.value = self.sigma * rng.standard_normal(self.sigma.shape) if initial is None else np.array(initial, dtype=float)
        self._dt = -1.0
        self._phi = 0.0
        self._scale = np.zeros_like(self.sigma)

    def step(self, dt_s: float) -> np.ndarray:
        if dt_s != self._dt:
            self._dt = dt_s
            self._phi = math.exp(-dt_s / self.tau_s)
            self._scale = self.sigma * math.sqrt(-math.expm1(-2.0 * dt_s / self.tau_s))
        self.value = self._phi * self.value + self._scale * self._rng.standard_normal(self.sigma.shape)
        return self.value


class ImuSensor:
    """Gyro, accelerometer and the autopilot's attitude with its heading bias."""

    def __init__(self, cfg: ImuConfig, rng: np.random.Generator) -> None:
        self.cfg = cfg
        self._rng = rng
        self.gyro_bias_Q_radps = cfg.gyro_bias_std_radps * rng.standard_normal(3)
        self.accel_bias_Q_mps2 = cfg.accel_bias_std_mps2 * rng.standard_normal(3)
        self._heading_gm = GaussMarkov(np.array([math.radians(cfg.heading_bias_std_deg)]), cfg.heading_bias_tau_s, rng, np.zeros(1))
        self._b0 = math.radians(cfg.heading_bias_deg)
        self._noise = np.array(
            [cfg.gyro_noise_std_radps] * 3
            + [cfg.accel_noise_std_mps2] * 3
            + [math.radians(cfg.attitude_noise_std_deg)] * 2
            + [math.radians(cfg.yaw_noise_std_deg)]
        )
        self._gyro_cov = _frozen(np.eye(3) * cfg.gyro_noise_std_radps**2)
        self._accel_cov = _frozen(np.eye(3) * cfg.accel_noise_std_mps2**2)
        self._att_cov = _frozen(np.diag(self._noise[6:9] ** 2))
        self.period_s = 1.0 / cfg.rate_hz

    @property
    def heading_bias_rad(self) -> float:
        return self._b0 + float(self._heading_gm.value[0])

    def sample(self, stamp_ns: int, dt_s: float, R_E_Q: np.ndarray, omega_Q: np.ndarray, accel_E: np.ndarray) -> ImuSample:
        """One sample from the truth at ``stamp_ns``; ``dt_s`` since the previous one (bias walk)."""
        self._heading_gm.step(dt_s)
        n = self._noise * self._rng.standard_normal(9)
        gyro, accel, R_rep = _imu_outputs(
            np.asarray(R_E_Q, dtype=float), np.asarray(omega_Q, dtype=float), np.asarray(accel_E, dtype=float),
            self.gyro_bias_Q_radps, self.accel_bias_Q_mps2, n, self.heading_bias_rad,
        )  # fmt: skip
        return ImuSample(stamp_ns, gyro, accel, R_rep, self._gyro_cov, self._accel_cov, self._att_cov)


@numba.njit(cache=True)
def _imu_outputs(R_E_Q, omega_Q, accel_E, gyro_bias, accel_bias, n, heading_bias):  # pragma: no cover - compiled
    """``gyro = omega_Q + b_g + eps``, ``accel = R_E_Q^T (Pddot_E - g_vec) + b_a + eps``,
    ``R_rep = R_zyx(phi + eps_phi, theta + eps_theta, psi + b_psi + eps_psi)`` (module docstring)."""
    gyro = np.empty(3)
    accel = np.empty(3)
    fx, fy, fz = accel_E[0], accel_E[1], accel_E[2] + GRAVITY_MPS2
    for i in range(3):
        gyro[i] = omega_Q[i] + gyro_bias[i] + n[i]
        accel[i] = (R_E_Q[0, i] * fx + R_E_Q[1, i] * fy + R_E_Q[2, i] * fz) + accel_bias[i] + n[3 + i]
    # ZYX angles of R_E_Q (frames.euler_zyx_from_R), then frames.R_from_euler_zyx of the reported ones
    pitch = -math.asin(max(-1.0, min(1.0, R_E_Q[2, 0])))
    roll = math.atan2(R_E_Q[2, 1], R_E_Q[2, 2])
    yaw = math.atan2(R_E_Q[1, 0], R_E_Q[0, 0])
    r, p, y = roll + n[6], pitch + n[7], yaw + heading_bias + n[8]
    cr, sr = math.cos(r), math.sin(r)
    cp, sp = math.cos(p), math.sin(p)
    cy, sy = math.cos(y), math.sin(y)
    R = np.empty((3, 3))
    R[0, 0], R[0, 1], R[0, 2] = cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr
    R[1, 0], R[1, 1], R[1, 2] = sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr
    R[2, 0], R[2, 1], R[2, 2] = -sp, cp * sr, cp * cr
    return gyro, accel, R


@numba.njit(cache=True)
def _tag_image(R, p, corners, K, half_size):  # pragma: no cover - compiled
    """A tag at ``T_C_tag = (R, p)`` in the image: its corners' and centre's pixels (pinhole ``K``, as
    :meth:`~shipnav.models.camera.Camera.project`), the AprilTag library's homography
    ``H ~ K [h r1, -h r2, p]`` (tag coordinates in [-1, 1], y down the tag; ``H[2, 2] = 1``) and
    the mean side length in pixels."""
    n = corners.shape[0]
    px = np.empty((n, 2))
    for i in range(n):
        c = np.empty(3)
        for r in range(3):
            c[r] = corners[i, 0] * R[r, 0] + corners[i, 1] * R[r, 1] + corners[i, 2] * R[r, 2] + p[r]
        w = c[0] * K[2, 0] + c[1] * K[2, 1] + c[2] * K[2, 2]
        px[i, 0] = (c[0] * K[0, 0] + c[1] * K[0, 1] + c[2] * K[0, 2]) / w
        px[i, 1] = (c[0] * K[1, 0] + c[1] * K[1, 1] + c[2] * K[1, 2]) / w
    w = p[0] * K[2, 0] + p[1] * K[2, 1] + p[2] * K[2, 2]
    center = np.empty(2)
    center[0] = (p[0] * K[0, 0] + p[1] * K[0, 1] + p[2] * K[0, 2]) / w
    center[1] = (p[0] * K[1, 0] + p[1] * K[1, 1] + p[2] * K[1, 2]) / w
    M = np.empty((3, 3))
    for r in range(3):
        M[r, 0] = R[r, 0] * half_size
        M[r, 1] = -R[r, 1] * half_size
        M[r, 2] = p[r]
    H = np.empty((3, 3))
    for r in range(3):
        for c2 in range(3):
            H[r, c2] = K[r, 0] * M[0, c2] + K[r, 1] * M[1, c2] + K[r, 2] * M[2, c2]
    H22 = H[2, 2]
    for r in range(3):
        for c2 in range(3):
            H[r, c2] /= H22
    side = 0.0
    for i in range(n):
        j = (i + 1) % n
        side += math.hypot(px[j, 0] - px[i, 0], px[j, 1] - px[i, 1])
    return px, center, H, side / n


class GpsSensor:
    """A GPS receiver (quadrotor or ship): fixes around the datum, optional velocity, outages."""

    def __init__(self, cfg: GpsConfig, source: GpsSource, datum: Datum, rng: np.random.Generator) -> None:
        self.cfg = cfg
        self.source = source
        self.datum = datum
        self._rng = rng
        sh, sv = cfg.bias_std_m
        initial = None if cfg.initial_bias_E_m is None else np.asarray(cfg.initial_bias_E_m, dtype=float)
        self.bias = GaussMarkov(np.array([sh, sh, sv]), cfg.bias_tau_s, rng, initial)
        nh, nv = cfg.noise_std_m
        self._noise = np.array([nh, nh, nv])
        self._cov = _frozen(np.diag(self._noise**2))
        self._vel_cov = _frozen(np.eye(3) * cfg.velocity_noise_std_mps**2)
        self.period_s = 1.0 / cfg.rate_hz

    @property
    def bias_E_m(self) -> np.ndarray:
        return self.bias.value.copy()

    def in_outage(self, t_s: float) -> bool:
        return any(a <= t_s < b for a, b in self.cfg.outages_s)

    def sample(self, stamp_ns: int, dt_s: float, p_E: np.ndarray, v_E: np.ndarray) -> list[GpsFix | GpsVelocity]:
        """The records of one epoch (none in an outage or when disabled); the bias walks regardless."""
        bias = self.bias.step(dt_s)
        noise = self._rng.standard_normal(6)
        if not self.cfg.enabled or self.in_outage(stamp_ns / NS_PER_S):
            return []
        lat, lon, alt = enu_to_geodetic(p_E + bias + self._noise * noise[:3], self.datum)
        out: list[GpsFix | GpsVelocity] = [GpsFix(stamp_ns, self.source, lat, lon, alt, self._cov)]
        if self.cfg.velocity:
            out.append(GpsVelocity(stamp_ns, self.source, v_E + self.cfg.velocity_noise_std_mps * noise[3:], self._vel_cov))
        return out


class BaroSensor:
    """The quadrotor's barometer: static pressure at its altitude, with a Gauss-Markov drift and white noise (metres)."""

    def __init__(self, cfg: BaroConfig, datum: Datum, rng: np.random.Generator) -> None:
        self.cfg = cfg
        self._rng = rng
        self._alt0 = datum.alt_m
        initial = None if cfg.initial_drift_m is None else np.array([cfg.initial_drift_m])
        self.drift = GaussMarkov(np.array([cfg.drift_std_m]), cfg.drift_tau_s, rng, initial)
        per_m = pressure_per_metre(datum.alt_m, cfg.sea_level_pressure_pa)
        self._variance_pa2 = (cfg.noise_std_m * per_m) ** 2

    @property
    def drift_m(self) -> float:
        return float(self.drift.value[0])

    def sample(self, stamp_ns: int, dt_s: float, up_E_m: float) -> list[BaroPressure]:
        """The reading at height ``up_E_m`` (E's z) at ``stamp_ns``, ``dt_s`` after the previous one (none when disabled)."""
        drift = float(self.drift.step(dt_s)[0])
        noise = self.cfg.noise_std_m * float(self._rng.standard_normal())
        if not self.cfg.enabled:
            return []
        pressure = pressure_from_altitude(self._alt0 + up_E_m + drift + noise, self.cfg.sea_level_pressure_pa)
        return [BaroPressure(stamp_ns, pressure, self._variance_pa2)]


def tag_corners_tag(size_m: float) -> np.ndarray:
    """Corners in the tag frame (axes of M), AprilTag order: bottom-left, bottom-right, top-right, top-left
    as seen from above with +y (forward) up the tag."""
    h = 0.5 * size_m
    return np.array([[-h, -h, 0.0], [h, -h, 0.0], [h, h, 0.0], [-h, h, 0.0]])


class TagSensor:
    """Synthetic AprilTag detector: noisy pad-tag poses in C, with visibility and latency."""

    def __init__(self, cfg: TagConfig, camera: Camera, rng: np.random.Generator) -> None:
        self.cfg = cfg
        self.camera = camera
        self._rng = rng
        self.T_C_Q = camera.T_Q_C.inverse()
        self._tags = [(t.tag_id, t.size_m, np.array([t.offset_M_m[0], t.offset_M_m[1], 0.0]), tag_corners_tag(t.size_m)) for t in cfg.pad]
        self._cos_off_axis = math.cos(math.radians(cfg.max_off_axis_deg))
        self.latency_ns = round(cfg.latency_s * NS_PER_S)
        self._att_std = math.radians(cfg.attitude_noise_std_deg)

    def occluded(self, t_s: float) -> bool:
        return any(a <= t_s < b for a, b in self.cfg.occlusions_s)

    def visible(self, T_C_tag: Transform, size_m: float, corners_tag: np.ndarray) -> bool:
        """Geometric visibility of one tag (all corners in the image, range, obliqueness)."""
        x, y, z = T_C_tag.p.tolist()
        if math.sqrt(x * x + y * y + z * z) > self.cfg.range_per_size * size_m:
            return False
        if -float(T_C_tag.R[2, 2]) < self._cos_off_axis:
            return False
        return bool(np.all(self.camera.in_view(T_C_tag @ corners_tag)))

    def detect(self, stamp_ns: int, T_E_Q: Transform, T_E_M: Transform) -> TagDetections:
        """The frame exposed at ``stamp_ns``, delivered ``latency_s`` later."""
        T_C_M = self.T_C_Q @ T_E_Q.inverse() @ T_E_M
        draws = self._rng.standard_normal((len(self._tags), 6))
        drops = self._rng.uniform(size=len(self._tags))
        found: list[TagDetection] = []
        if not self.occluded(stamp_ns / NS_PER_S):
            for i, (tag_id, size, offset, corners) in enumerate(self._tags):
                T_C_tag = Transform(T_C_M.R, T_C_M.R @ offset + T_C_M.p)
                if not self.visible(T_C_tag, size, corners) or drops[i] < self.cfg.dropout_prob:
                    continue
                R_meas = so3_exp(self._att_std * draws[i, 3:]) @ T_C_tag.R
                p_meas = T_C_tag.p + self.cfg.position_noise_std_m * draws[i, :3]
                found.append(self._detection(tag_id, size, corners, Transform(R_meas, p_meas)))
        return TagDetections(stamp_ns, stamp_ns + self.latency_ns, tuple(found))

    def _detection(self, tag_id: int, size: float, corners: np.ndarray, T: Transform) -> TagDetection:
        corners_px, center_px, H, side_px = _tag_image(T.R, T.p, corners, self.camera.K, 0.5 * size)
        margin = min(250.0, 4.0 * side_px)  # grows with the tag's size in pixels, like the real detector's
        return TagDetection(self.cfg.family, tag_id, corners_px, margin, 0, T, center_px, H)
