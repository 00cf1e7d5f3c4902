"""The simulated world: quadrotor, inner loop, ship, wind and sensors, stepped in time.

Frames: ``E`` East-North-Up, ``Q`` quadrotor body, ``C`` camera, ``M`` landing pad.

Physics runs on a fixed grid of ``quadrotor.physics_dt_s`` (RK4, see
:mod:`shipnav.models.quadrotor`), with the inner loop (:mod:`shipnav.sim.autopilot`)
every ``round(1 / (inner_loop.rate_hz dt))`` steps. Every other process is sampled on that
grid: tick k of a stream of period P happens at the first physics step at or after k P,
and is stamped with that step's time. Between two events the physics runs in one compiled
call with the wind held (the Dryden filter updates at ``sim.wind_rate_hz``).

Random streams (one Generator each, spawned from the seed in this order): wind, ship
waves, disturbances, IMU, quadrotor GPS, ship GPS, tag detector, barometer.

Camera: with ``[camera] vision = "rendered"`` each camera tick goes to
:class:`~shipnav.sim.camera_stream.RenderedCamera` (render, detect, pose, with its own seeded
streams) instead of the synthetic tag detector, and every ``log_every_n_frames``-th frame
is also returned as CameraInfo + CameraImage records.

Contact: the feet are four points on a circle of ``quadrotor.foot_radius_m`` about body z,
``touchdown.leg_height_m`` below the CG. The first time one reaches the deck plane (z = 0 of
M) over the hull footprint, a :class:`Contact` is recorded; from then on the vehicle is
fixed to the deck (moves with it) with its motors idle. A foot reaching sea level (z = 0 of E)
elsewhere is a contact too, with ``surface = "sea"`` (a crash; the vehicle is then held there
the same way). The ship's GPS antenna is at the
landing pad (origin of M).
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass

import numba
import numpy as np

from shipnav.beliefs import world_view
from shipnav.camera import Camera
from shipnav.config import Scenario
from shipnav.errors import UsageError
from shipnav.frames import Datum, Transform
from shipnav.metrics_core import TouchdownState, touchdown_state
from shipnav.models.quadrotor import S_F, S_P, S_Q, S_V, S_W, _deriv, hover_state, params_from_config, rk4_step
from shipnav.models.sensors import BaroSensor, GpsSensor, ImuSensor, TagSensor
from shipnav.models.ship import ShipMotion
from shipnav.models.wind import DrydenGusts
from shipnav.records import (
    NS_PER_S,
    AttitudeCommand,
    GpsSource,
    ImuSample,
    QuadTruth,
    Record,
    SensorBiasTruth,
    ShipTruth,
    TagDetections,
    WindTruth,
)
from shipnav.sim.autopilot import gains_from_config, rotor_commands
from shipnav.sim.camera_stream import RenderedCamera

__all__ = ["RNG_STREAMS", "Contact", "World"]

RNG_STREAMS = ("wind", "ship", "disturbance", "imu", "gps_quad", "gps_ship", "tag", "baro")
_NEAR_DECK_M = 0.3  # below this foot clearance, step the physics one step at a time
_MAX_CLOSING_MPS = 60.0  # bound on the horizontal closing speed of vehicle and ship


@dataclass(frozen=True, slots=True, eq=False)
class Contact(TouchdownState):
    """First time a foot reaches the deck plane: the touchdown figures and the truth they come from."""

    t_ns: int = 0
    surface: str = "deck"  # "sea": a foot reached sea level (z = 0 of E) off the hull, a crash whatever the speed
    quad: QuadTruth | None = None  # the quadrotor and the pad at the contact instant
    ship: ShipTruth | None = None


@numba.njit(cache=True)
def _advance(x, n_steps, phase, inner_every, cmd, f_cmd, wind_E, dist, prm, gains, dt, work, accel_out):  # pragma: no cover
    """``n_steps`` physics steps with the command and wind held; the acceleration at the end."""
    for k in range(n_steps):
        if phase == 0:
            rotor_commands(x, cmd, gains, prm, f_cmd)
        phase += 1
        if phase >= inner_every:
            phase = 0
        rk4_step(x, f_cmd, wind_E, dist[k], prm, dt, work)
    out = work[0:13]
    _deriv(x, x[13:17], wind_E, dist[n_steps - 1], prm, out)
    accel_out[0] = out[3]
    accel_out[1] = out[4]
    accel_out[2] = out[5]
    return phase


class _Stream:
    """Tick k at the first physics step at or after k * period."""

    __slots__ = ("dt_ns", "k", "next_step", "period_ns")

    def __init__(self, rate_hz: float, dt_ns: int) -> None:
        self.period_ns = max(1, round(NS_PER_S / rate_hz))
        self.dt_ns = dt_ns
        self.k = 1
        self.next_step = -(-self.period_ns // dt_ns)

    def advance(self) -> None:
        self.k += 1
        self.next_step = -(-(self.k * self.period_ns) // self.dt_ns)


@numba.njit(cache=True)
def _R_from_q(x):  # pragma: no cover - compiled
    """``R_E_Q`` of the state's attitude quaternion ``q_wxyz``."""
    w, a, b, c = x[S_Q], x[S_Q + 1], x[S_Q + 2], x[S_Q + 3]
    R = np.empty((3, 3))
    R[0, 0], R[0, 1], R[0, 2] = 1 - 2 * (b * b + c * c), 2 * (a * b - w * c), 2 * (a * c + w * b)
    R[1, 0], R[1, 1], R[1, 2] = 2 * (a * b + w * c), 1 - 2 * (a * a + c * c), 2 * (b * c - w * a)
    R[2, 0], R[2, 1], R[2, 2] = 2 * (a * c - w * b), 2 * (b * c + w * a), 1 - 2 * (a * a + b * b)
    return R


@numba.njit(cache=True)
def _feet_clearance(x, feet_Q, R_E_M, p_E_M, off_S, half_x, half_y):  # pragma: no cover - compiled
    """Lowest foot height ``z`` in M over the hull footprint (``|x_M + off_x| <= half_x``,
    ``|y_M + off_y| <= half_y``), +inf when no foot is over the hull.

    ``p_M = R_E_M^T (p_E_Q + R_E_Q f_Q - p_E_M)`` for each foot ``f_Q``.
    """
    R = _R_from_q(x)
    best = math.inf
    for i in range(feet_Q.shape[0]):
        d = np.empty(3)
        for r in range(3):
            d[r] = R[r, 0] * feet_Q[i, 0] + R[r, 1] * feet_Q[i, 1] + R[r, 2] * feet_Q[i, 2] + x[r] - p_E_M[r]
        mx = R_E_M[0, 0] * d[0] + R_E_M[1, 0] * d[1] + R_E_M[2, 0] * d[2]
        my = R_E_M[0, 1] * d[0] + R_E_M[1, 1] * d[1] + R_E_M[2, 1] * d[2]
        mz = R_E_M[0, 2] * d[0] + R_E_M[1, 2] * d[1] + R_E_M[2, 2] * d[2]
        if abs(mx + off_S[0]) <= half_x and abs(my + off_S[1]) <= half_y and mz < best:
            best = mz
    return best


class World:
    """Steps the truth world and emits every record (see the module docstring)."""

    def __init__(self, scenario: Scenario, seed: int, *, record_truth: bool = True) -> None:
        if not isinstance(seed, int) or seed < 0:
            raise UsageError(f"seed must be a non-negative integer; got {seed!r}")
        scenario = world_view(scenario)  # the beliefs at their defaults: the truth never depends on them
        self.scenario = scenario
        self.seed = seed
        self.record_truth = record_truth
        seqs = np.random.SeedSequence(seed).spawn(len(RNG_STREAMS))
        rng = {name: np.random.default_rng(s) for name, s in zip(RNG_STREAMS, seqs, strict=True)}
        q = scenario.quadrotor
        self.params = params_from_config(q)
        self.gains = gains_from_config(scenario.inner_loop)
        self.dt_s = q.physics_dt_s
        self.dt_ns = round(q.physics_dt_s * NS_PER_S)
        self.dt_s = self.dt_ns / NS_PER_S
        self._inner_every = max(1, round(1.0 / (scenario.inner_loop.rate_hz * self.dt_s)))
        self._phase = 0
        init = scenario.initial
        self._x = hover_state(
            np.array(init.position_E_m, float), math.radians(init.yaw_deg), np.array(init.velocity_E_mps, float), self.params
        )
        self._f_cmd = self._x[S_F : S_F + 4].copy()
        self._work = np.zeros(80)
        self._accel = np.zeros(3)
        self._cmd = np.array([0.0, 0.0, 0.0, float(np.sum(self._f_cmd))])
        self._dist_rng = rng["disturbance"]
        self._dist_std = np.array([q.disturbance_force_std_N] * 3 + [q.disturbance_moment_std_Nm] * 3)
        self._no_dist = not np.any(self._dist_std > 0.0)
        self._zeros_dist = np.zeros((1, 6))

        self.ship = ShipMotion(scenario.ship, rng["ship"])
        self.wind_cfg = scenario.wind
        self._wind_mean = np.array(scenario.wind.mean_E_mps, dtype=float)
        self.gusts = DrydenGusts(scenario.wind, rng["wind"])
        self._wind_E = self._wind_mean.copy()
        self._update_wind(0.0)

        self.camera = Camera.from_config(scenario.camera)
        datum = Datum(scenario.datum.lat_deg, scenario.datum.lon_deg, scenario.datum.alt_m)
        self.imu = ImuSensor(scenario.imu, rng["imu"])
        self.gps_quad = GpsSensor(scenario.gps, GpsSource.QUAD, datum, rng["gps_quad"])
        self.gps_ship = GpsSensor(scenario.ship_gps, GpsSource.SHIP, datum, rng["gps_ship"])
        self.tags = TagSensor(scenario.tag, self.camera, rng["tag"])
        self.baro = BaroSensor(scenario.baro, datum, rng["baro"])
        # [camera] vision = "rendered": the camera stream renders and detects instead of TagSensor (sim/camera_stream.py)
        self.rendered = RenderedCamera(scenario, seed, self.camera, self.tags.occluded) if scenario.camera.vision == "rendered" else None
        self._last_imu: ImuSample | None = None

        dt_ns = self.dt_ns
        self._streams = {
            "wind": _Stream(scenario.sim.wind_rate_hz, dt_ns),
            "imu": _Stream(scenario.imu.rate_hz, dt_ns),
            "gps_quad": _Stream(scenario.gps.rate_hz, dt_ns),
            "gps_ship": _Stream(scenario.ship_gps.rate_hz, dt_ns),
            "baro": _Stream(scenario.baro.rate_hz, dt_ns),
            "camera": _Stream(scenario.camera.rate_hz, dt_ns),
            "truth": _Stream(scenario.sim.truth_rate_hz, dt_ns),
        }
        if not record_truth:
            del self._streams["truth"]
        self._last_step = dict.fromkeys(self._streams, 0)
        self._pending: list[tuple[int, int, TagDetections]] = []
        self._seq = 0
        self._n = 0
        self.t_ns = 0
        self.contact: Contact | None = None
        self._T_M_Q: Transform | None = None
        self._ship_cache: tuple[int, ShipTruth] | None = None
        # contact geometry
        leg = scenario.touchdown.leg_height_m
        r = q.foot_radius_m / math.sqrt(2.0)
        self._feet_Q = np.array([[r, r, -leg], [-r, r, -leg], [-r, -r, -leg], [r, -r, -leg]])
        amp = self.ship._amp
        off = self.ship.pad_offset_S
        max_angle = min(float(np.sum(amp[1]) + np.sum(amp[2])), 0.5 * math.pi)
        self._deck_top_m = float(np.sum(amp[0])) + abs(off[2]) + math.hypot(off[0], off[1]) * math.sin(max_angle) + 0.5
        self._hull_half = (0.5 * scenario.ship.deck.ship_beam_m, 0.5 * scenario.ship.deck.ship_length_m)
        # highest any deck point over the hull can be: the deck plane is z = off_z in S, at height
        # heave - cos(pitch) sin(roll) x + sin(pitch) y + cos(pitch) cos(roll) off_z, |roll| <= sum of its amplitudes
        sin_roll = math.sin(min(float(np.sum(amp[1])), 0.5 * math.pi))
        sin_pitch = math.sin(min(float(np.sum(amp[2])), 0.5 * math.pi))
        self._hull_top_m = float(np.sum(amp[0])) + abs(off[2]) + self._hull_half[0] * sin_roll + self._hull_half[1] * sin_pitch
        self._feet_low_m = scenario.touchdown.leg_height_m + q.foot_radius_m  # no foot is lower than this below the CG
        self._hull_radius = math.hypot(*self._hull_half) + q.foot_radius_m
        self._far_until_n = 0

    # ------------------------------------------------------------------ truth access
    def quad_truth(self) -> QuadTruth:
        stamp = self._n * self.dt_ns
        if self._T_M_Q is not None:
            return self._docked_truth(stamp)
        x = self._x
        return QuadTruth(stamp, Transform(_R_from_q(x), x[S_P : S_P + 3].copy()), x[S_V : S_V + 3].copy(), x[S_W : S_W + 3].copy())

    def ship_truth(self) -> ShipTruth:
        return self._ship_at(self._n)

    def wind_truth(self) -> WindTruth:
        return WindTruth(self._n * self.dt_ns, self._wind_E.copy())

    def bias_truth(self) -> SensorBiasTruth:
        return SensorBiasTruth(
            self._n * self.dt_ns,
            self.imu.heading_bias_rad,
            self.gps_quad.bias_E_m,
            self.gps_ship.bias_E_m,
            self.imu.gyro_bias_Q_radps.copy(),
            self.imu.accel_bias_Q_mps2.copy(),
        )

    @property
    def rotor_thrusts_N(self) -> np.ndarray:
        return self._x[S_F : S_F + 4].copy()

    def _ship_at(self, n: int) -> ShipTruth:
        cache = self._ship_cache
        if cache is not None and cache[0] == n:
            return cache[1]
        st = self.ship.pad_state(n * self.dt_s)
        st = ShipTruth(n * self.dt_ns, st.T_E_M, st.v_E_M, st.omega_M_radps)
        self._ship_cache = (n, st)
        return st

    # ------------------------------------------------------------------ stepping
    def step(self, command: AttitudeCommand, until_ns: int) -> list[Record]:
        """Hold ``command`` and advance to ``until_ns``; every record arriving in (t, until_ns], in arrival order."""
        self._cmd[0] = command.roll_rad
        self._cmd[1] = command.pitch_rad
        self._cmd[2] = command.yaw_rate_radps
        self._cmd[3] = command.thrust_N
        out: list[tuple[int, int, Record]] = []
        n_target = until_ns // self.dt_ns
        streams = self._streams
        while self._n < n_target:
            n_next = min(n_target, min(s.next_step for s in streams.values()))
            if self._T_M_Q is None:
                self._fly(n_next)
            else:
                self._n = n_next
            self._events(out)
        self.t_ns = max(self.t_ns, until_ns)
        pending = self._pending
        while pending and pending[0][0] <= until_ns:
            arrival, seq, rec = heapq.heappop(pending)
            out.append((arrival, seq, rec))
        out.sort(key=lambda item: (item[0], item[1]))
        return [rec for _, _, rec in out]

    def _fly(self, n_next: int) -> None:
        """Physics from step ``self._n`` to ``n_next`` (single steps near the deck, contact checks)."""
        while self._n < n_next:
            clearance = self._clearance_bound()
            k = n_next - self._n if clearance > _NEAR_DECK_M else 1
            if self._no_dist:
                dist = self._zeros_dist if k == 1 else np.zeros((k, 6))
            else:
                dist = self._dist_rng.standard_normal((k, 6)) * self._dist_std
            self._phase = _advance(
                self._x, k, self._phase, self._inner_every, self._cmd, self._f_cmd, self._wind_E, dist, self.params, self.gains,
                self.dt_s, self._work, self._accel,
            )  # fmt: skip
            self._n += k
            # the vertical bound first: with every foot above the highest deck point there is no contact
            if clearance < 2.0 * _NEAR_DECK_M + 5.0 and self._x[S_P + 2] - self._feet_low_m <= self._hull_top_m and self._check_contact():
                return
            if self._x[S_P + 2] - self._feet_low_m <= 0.0 and self._check_sea():
                return

    def _clearance_bound(self) -> float:
        """Cheap lower bound-ish of the feet's height above the deck (exact check happens when small)."""
        z = float(self._x[S_P + 2]) - self.scenario.touchdown.leg_height_m - self.scenario.quadrotor.foot_radius_m
        if z > self._deck_top_m + 5.0:
            return z - self._deck_top_m
        if self._n < self._far_until_n:
            return math.inf
        e, n, *_ = self.ship.track(self._n * self.dt_s)
        far = math.hypot(float(self._x[S_P]) - e, float(self._x[S_P + 1]) - n) - self._hull_radius
        if far > 5.0:
            # cannot close (far - 5) m faster than _MAX_CLOSING_MPS: no check needed until then
            self._far_until_n = self._n + int((far - 5.0) / _MAX_CLOSING_MPS / self.dt_s)
            return far
        # a lower bound of the exact clearance (the feet's height above the highest deck point
        # over the hull): when it is clear of the near-deck band, the exact value changes nothing
        vertical = z - self._hull_top_m
        if vertical > _NEAR_DECK_M:
            return vertical
        return self._foot_clearance()

    def _foot_clearance(self) -> float:
        T_E_M = self._ship_at(self._n).T_E_M
        return _feet_clearance(self._x, self._feet_Q, T_E_M.R, T_E_M.p, self.ship.pad_offset_S, *self._hull_half)

    def _check_sea(self) -> bool:
        """A foot at or below sea level (the deck was not hit first): contact with the sea."""
        lowest = float(np.min((_R_from_q(self._x) @ self._feet_Q.T)[2]) + self._x[S_P + 2])
        if lowest > 0.0:
            return False
        return self._record_contact(lowest, "sea")

    def _check_contact(self) -> bool:
        clearance = self._foot_clearance()
        if clearance > 0.0:
            return False
        return self._record_contact(clearance, "deck")

    def _record_contact(self, clearance: float, surface: str) -> bool:
        ship = self._ship_at(self._n)
        quad = self.quad_truth()
        state = touchdown_state(quad, ship)
        self.contact = Contact(state.p_M_m, state.v_rel_M_mps, state.tilt_deg, self._n * self.dt_ns, surface, quad, ship)
        R_M_E, R_E_Q, p_M = ship.T_E_M.R.T, quad.T_E_Q.R, state.p_M_m
        # rest on the deck: lift the vehicle by the penetration, then move with the deck
        p_M_rest = p_M - np.array([0.0, 0.0, clearance])
        self._T_M_Q = Transform(R_M_E @ R_E_Q, p_M_rest)
        self._x[S_F : S_F + 4] = 0.0
        self._f_cmd[:] = 0.0
        return True

    def _docked_state(self, n: int) -> tuple[Transform, np.ndarray, np.ndarray]:
        ship = self._ship_at(n)
        assert self._T_M_Q is not None
        T_E_Q = ship.T_E_M @ self._T_M_Q
        omega_E = ship.T_E_M.R @ ship.omega_M_radps
        v = ship.v_E_M + np.cross(omega_E, T_E_Q.p - ship.T_E_M.p)
        return T_E_Q, v, T_E_Q.R.T @ omega_E

    def _docked_truth(self, stamp: int) -> QuadTruth:
        T_E_Q, v, omega_Q = self._docked_state(self._n)
        return QuadTruth(stamp, T_E_Q, v, omega_Q)

    def _docked_accel(self) -> np.ndarray:
        assert self._T_M_Q is not None
        h = 1e-3
        t = self._n * self.dt_s
        vs = []
        for ts in (t - h, t + h):
            st = self.ship.pad_state(ts)
            omega_E = st.T_E_M.R @ st.omega_M_radps
            vs.append(st.v_E_M + np.cross(omega_E, st.T_E_M.R @ self._T_M_Q.p))
        return (vs[1] - vs[0]) / (2.0 * h)

    def _update_wind(self, dt_s: float) -> None:
        v_air = self._x[S_V : S_V + 3] - self._wind_mean
        airspeed = math.sqrt(float(v_air @ v_air))
        gust = self.gusts.step(dt_s, airspeed, float(self._x[S_P + 2])) if self.wind_cfg.gusts and dt_s > 0.0 else (0.0, 0.0, 0.0)
        if not self.wind_cfg.gusts:
            self._wind_E[:] = self._wind_mean
        elif dt_s == 0.0:
            self._wind_E[:] = self._wind_mean + self.gusts.gust_E(self.gusts.gust_uvw(altitude_m=float(self._x[S_P + 2])))
        else:
            self._wind_E[:] = self._wind_mean + self.gusts.gust_E(gust)

    def _events(self, out: list[tuple[int, int, Record]]) -> None:
        n = self._n
        stamp = n * self.dt_ns
        for name, stream in self._streams.items():
            if stream.next_step != n:
                continue
            dt_s = (n - self._last_step[name]) * self.dt_s
            self._last_step[name] = n
            stream.advance()
            records: list[Record] = []
            if name == "wind":
                self._update_wind(dt_s)
            elif name == "imu":
                if self._T_M_Q is None:
                    records.append(self.imu.sample(stamp, dt_s, _R_from_q(self._x), self._x[S_W : S_W + 3], self._accel))
                else:
                    truth = self.quad_truth()
                    records.append(self.imu.sample(stamp, dt_s, truth.T_E_Q.R, truth.omega_Q_radps, self._docked_accel()))
                self._last_imu = records[-1]
            elif name == "gps_quad":
                if self._T_M_Q is None:
                    records.extend(self.gps_quad.sample(stamp, dt_s, self._x[S_P : S_P + 3], self._x[S_V : S_V + 3]))
                else:
                    truth = self.quad_truth()
                    records.extend(self.gps_quad.sample(stamp, dt_s, truth.T_E_Q.p, truth.v_E_Q))
            elif name == "gps_ship":
                ship = self._ship_at(n)
                records.extend(self.gps_ship.sample(stamp, dt_s, ship.T_E_M.p, ship.v_E_M))
            elif name == "baro":
                up_m = float(self._x[S_P + 2]) if self._T_M_Q is None else float(self.quad_truth().T_E_Q.p[2])
                records.extend(self.baro.sample(stamp, dt_s, up_m))
            elif name == "camera":
                if self.rendered is None:
                    det = self.tags.detect(stamp, self.quad_truth().T_E_Q, self._ship_at(n).T_E_M)
                else:
                    quad = self.quad_truth()
                    det, images = self.rendered.frame(stamp, quad.T_E_Q, quad.omega_Q_radps, self._ship_at(n).T_E_M, self._last_imu)
                    records.extend(images)
                self._seq += 1
                heapq.heappush(self._pending, (det.arrival_ns, self._seq, det))
            elif name == "truth":
                records.extend((self.quad_truth(), self.ship_truth(), self.wind_truth(), self.bias_truth()))
            for rec in records:
                self._seq += 1
                out.append((stamp, self._seq, rec))
