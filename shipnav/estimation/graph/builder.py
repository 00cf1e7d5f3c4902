"""The keyframe builder of the shipnav graph (:class:`GraphBuilder`), shared by ``fgo`` and ``fgo-batch``.

Frames (``docs/paper.md``): ``E`` East-North-Up, ``Q`` quadrotor body, ``Qp`` BFI (yawed with
the quadrotor, level), ``C`` camera, ``M`` landing pad on the ship deck. The variables are in
:mod:`.state`, the noise models in :mod:`.noise`, and each source of factors in a unit of its
own: :mod:`.imu` (preintegration, bias walk), :mod:`.gps` (quadrotor and ship receivers with
their Gauss-Markov biases), :mod:`.attitude` (the reported attitude and the heading bias),
:mod:`.tag` (AprilTag poses behind a gate) and :mod:`.ship` (the deck's motion model).

Measurements are attached to keyframes by their *exposure* time: a GPS fix to the
nearest keyframe, a tag detection to the keyframe at or before its exposure, with the
small motion in between (IMU for the quadrotor, the twist for the ship) taken out of
the measurement. Late measurements (tag latency up to the window length) therefore land
where they belong.

:class:`GraphBuilder` turns the record stream into new factors and initial values and
hands them to a *solver* (:class:`~shipnav.estimation.graph.solver.FixedLagSolver` online;
``fgo-batch`` also records every factor for its global solve, :meth:`GraphBuilder.recorded_factors`).
It never prints or opens files.
"""

from __future__ import annotations

import math
import time
from collections import deque
from dataclasses import dataclass, field

import gtsam
import numpy as np
from gtsam.symbol_shorthand import B, G, H, S, V, W, X, Y

from shipnav.beliefs import belief_view
from shipnav.config import Scenario
from shipnav.estimation.graph.attitude import AttitudeReports
from shipnav.estimation.graph.baro import BaroUnit
from shipnav.estimation.graph.gps import QuadGps, ShipGps
from shipnav.estimation.graph.imu import add_imu_between, bias_walk_noise, held_sample, preintegrate
from shipnav.estimation.graph.noise import GraphNoise, deck_point_M_m, sigmas
from shipnav.estimation.graph.output import nav_estimate
from shipnav.estimation.graph.ship import ShipMotion
from shipnav.estimation.graph.solver import FixedLagSolver, SmootherError
from shipnav.estimation.graph.state import (
    COV_V,
    COV_Y,
    NS,
    KeyframeState,
    PadLever,
    insert_state,
    keys_of,
    pad_climb_rate,
    state_from_values,
)
from shipnav.estimation.graph.tag import TagMeasurement, TagRecord, TagUnit, tag_factor
from shipnav.frames import Datum, Transform, geodetic_to_enu, rot_z, yaw_from_R
from shipnav.records import BaroPressure, EstimatorEvent, GpsFix, GpsSource, ImuSample, NavEstimate, Record, TagDetections

__all__ = ["GraphBuilder", "PendingFactors"]


@dataclass(slots=True)
class PendingFactors:
    """Factors and values waiting for the next solver update; ``tag_slots``: the indices of the tag factors in ``graph``."""

    graph: gtsam.NonlinearFactorGraph = field(default_factory=gtsam.NonlinearFactorGraph)
    values: gtsam.Values = field(default_factory=gtsam.Values)
    stamps_s: dict[int, float] = field(default_factory=dict)
    tag_slots: list[int] = field(default_factory=list)


class GraphBuilder:
    """Record stream -> keyframes, factors and the solver's estimate (shared by ``fgo`` and ``fgo-batch``).

    ``record_all`` keeps every factor added (for the batch solve, :meth:`recorded_factors`)
    and the latest estimate of every keyframe in :attr:`history`. ``solve_every``: update
    the smoother every this many keyframes (``fgo-batch``'s causal pass only provides
    initial values and gates tags, so it need not solve at every keyframe); in between, a
    new keyframe's estimate is its IMU / twist prediction and the tag gate uses the last
    solved covariance.
    """

    def __init__(
        self, scenario: Scenario, source: str, *, record_all: bool = False, solve_every: int = 1, keyframe_rate_hz: float | None = None
    ) -> None:
        scenario = belief_view(scenario)
        self.scenario = scenario
        self.source = source
        self.cfg = scenario.estimator.fgo
        self.noise = GraphNoise.from_scenario(scenario)
        self.datum = Datum(scenario.datum.lat_deg, scenario.datum.lon_deg, scenario.datum.alt_m)
        self.keyframe_rate_hz = self.cfg.keyframe_rate_hz if keyframe_rate_hz is None else keyframe_rate_hz
        self.dt_ns = round(NS / self.keyframe_rate_hz)
        self.record_all = record_all
        self.solve_every = max(1, int(solve_every))
        self._recorded = gtsam.NonlinearFactorGraph()
        self._recorded_tag_slots: set[int] = set()
        self._recorded_values = gtsam.Values()
        self.history: dict[int, KeyframeState] = {}
        self.lever = PadLever(-deck_point_M_m(scenario))  # r: the pad as seen from P
        self.tags = TagUnit(scenario, self.noise, self.lever)
        self.quad_gps = QuadGps(self.noise)
        self.ship_gps = ShipGps(self.noise, self.lever)
        self.attitude = AttitudeReports(self.noise)
        s = scenario.estimator.sensors
        self.baro = BaroUnit(s.baro_noise_std_m, s.baro_drift_std_m, s.baro_drift_tau_s, scenario.datum.alt_m)
        self.ship = ShipMotion(self.cfg, self.noise, self.lever, self.dt_ns / NS)
        self.bias_walk = bias_walk_noise(self.noise, self.dt_ns / NS)  # over one keyframe interval
        self.imu_horizon_ns = round((self.cfg.lag_s + 1.0) * NS)  # IMU samples kept for late tags
        self.segment_k = 0  # the first keyframe since the last (re)start
        self.relative_timeout_ns = round(scenario.mission.tag_loss_timeout_s * NS)
        self.events: list[EstimatorEvent] = []
        self.update_times_s: list[float] = []
        self.n_resets = 0
        self.accepted_tag_ns: list[int] = []
        self.tag_records: list[TagRecord] = []  # record_all: each accepted tag factor, to rebuild it (TagRecord)
        self._reset_state()

    # ------------------------------------------------------------------ state
    def _reset_state(self) -> None:
        self.solver = self._new_solver()
        self.t0_ns: int | None = None
        self.k_latest = -1
        self.latest: KeyframeState | None = None
        self.estimate_values = gtsam.Values()
        self.pending = PendingFactors()
        self.state_cache: dict[int, KeyframeState] = {}  # _state_at's, until the next smoother update or restart
        self.pim: gtsam.PreintegratedImuMeasurements | None = None
        self.pim_start_ns = 0
        self.attitude_reports: list[np.ndarray] = []  # R_E_Q at the latest keyframe from each report since (_add_attitude_report)
        self.last_imu: ImuSample | None = None
        self.imu_buffer: deque[ImuSample] = deque()
        self.wait_gps: list[tuple[GpsSource, int, np.ndarray]] = []
        self.wait_tags: list[TagMeasurement] = []
        self.ship_fixes: deque[tuple[int, np.ndarray]] = deque(maxlen=100)
        self.quad_fix: tuple[int, np.ndarray] | None = None
        self.first_tag: TagMeasurement | None = None
        self.first_imu_ns: int | None = None
        self.last_tag_ns: int | None = None

    def _new_solver(self) -> FixedLagSolver:
        c = self.cfg
        return FixedLagSolver(c.lag_s, c.marginalize_quantum_s, c.relinearize_threshold, c.relinearize_skip, c.relinearize_threshold_m)

    def event(self, stamp_ns: int, kind: str, detail: str) -> None:
        """Log an :class:`~shipnav.records.EstimatorEvent` of this estimator."""
        self.events.append(EstimatorEvent(stamp_ns, self.source, kind, detail))

    def t_s(self, stamp_ns: int) -> float:
        return (stamp_ns - (self.t0_ns or 0)) / NS

    def kf_stamp(self, k: int) -> int:
        assert self.t0_ns is not None
        return self.t0_ns + k * self.dt_ns

    @property
    def initialized(self) -> bool:
        return self.latest is not None

    # ------------------------------------------------------------------ what record_all kept
    def recorded_factors(self, *, tags: bool) -> gtsam.NonlinearFactorGraph:
        """Every factor added so far (``record_all``), those waiting for the solver included; ``tags=False``: without
        the tag factors (``fgo-batch`` rebuilds them from :attr:`tag_records`)."""
        graph = gtsam.NonlinearFactorGraph()
        for factors, tag_slots in ((self._recorded, self._recorded_tag_slots), (self.pending.graph, set(self.pending.tag_slots))):
            for i in range(factors.size()):
                factor = factors.at(i)
                if factor is not None and (tags or i not in tag_slots):
                    graph.add(factor)
        return graph

    def recorded_values(self) -> gtsam.Values:
        """The initial values of every keyframe so far (``record_all``), then the causal pass's latest estimates."""
        values = gtsam.Values(self._recorded_values)
        values.insert(self.pending.values)  # keyframes since the causal pass's last smoother update
        return values

    # ------------------------------------------------------------------ input
    def process(self, record: Record) -> None:
        if isinstance(record, ImuSample):
            self._on_imu(record)
        elif isinstance(record, GpsFix):
            z = geodetic_to_enu(record.lat_deg, record.lon_deg, record.alt_m, self.datum)
            if record.source is GpsSource.SHIP:
                self.ship_fixes.append((record.stamp_ns, z))
            else:
                self.quad_fix = (record.stamp_ns, z)
            if self.initialized:
                self.wait_gps.append((record.source, record.stamp_ns, z))
        elif isinstance(record, BaroPressure):
            self.baro.add(self, record)
        elif isinstance(record, TagDetections):
            for tag in self.tags.measurements(record):
                if self.initialized:
                    self.wait_tags.append(tag)
                else:
                    self.first_tag = tag

    def _on_imu(self, imu: ImuSample) -> None:
        if self.first_imu_ns is None:
            self.first_imu_ns = imu.stamp_ns
        self.imu_buffer.append(imu)
        horizon = self.imu_horizon_ns
        while self.imu_buffer and self.imu_buffer[0].stamp_ns < imu.stamp_ns - horizon:
            self.imu_buffer.popleft()
        if not self.initialized:
            self.last_imu = imu
            self._try_initialize(imu)
            return
        assert self.pim is not None and self.last_imu is not None
        t_prev = self.last_imu.stamp_ns
        held = held_sample(self.last_imu, imu, self.cfg.imu_integration)
        while self.kf_stamp(self.k_latest + 1) <= imu.stamp_ns:
            t_kf = self.kf_stamp(self.k_latest + 1)
            self._integrate(held, t_prev, t_kf)
            t_prev = t_kf
            if imu.stamp_ns == t_kf:
                self._add_attitude_report(imu)
            self._new_keyframe()
        self._integrate(held, t_prev, imu.stamp_ns)
        if imu.stamp_ns > self.kf_stamp(self.k_latest):
            self._add_attitude_report(imu)
        self.last_imu = imu

    def _add_attitude_report(self, imu: ImuSample) -> None:
        """Keep the reported attitude of a sample in the open keyframe interval, carried back to the interval's first
        keyframe with the gyro (``R_rep dR^T``); :meth:`_new_keyframe` uses all of them or the last."""
        self.attitude_reports.append(np.asarray(imu.R_E_Q_reported, dtype=float) @ self.pim.deltaRij().matrix().T)  # type: ignore[union-attr]

    def _integrate(self, held: tuple[np.ndarray, np.ndarray], t0_ns: int, t1_ns: int) -> None:
        dt = (t1_ns - t0_ns) / NS
        if dt > 0.0:
            self.pim.integrateMeasurement(*held, dt)  # type: ignore[union-attr]

    # ------------------------------------------------------------------ initialisation
    def _try_initialize(self, imu: ImuSample) -> None:
        if self.quad_fix is None:
            return
        waited_s = (imu.stamp_ns - (self.first_imu_ns or imu.stamp_ns)) / NS
        ship_span_s = (self.ship_fixes[-1][0] - self.ship_fixes[0][0]) / NS if len(self.ship_fixes) >= 2 else 0.0
        if not (ship_span_s >= self.cfg.ship_init_wait_s or self.first_tag is not None or waited_s >= self.cfg.ship_init_wait_s + 1.5):
            return
        self.initialize_at(imu.stamp_ns, self._initial_state(imu), fresh=True)

    def _initial_state(self, imu: ImuSample) -> tuple[KeyframeState, np.ndarray]:
        """A first guess from the latest measurements and the prior sigmas of each variable (x, v, b, s, w, g, h, y)."""
        R_rep = np.asarray(imu.R_E_Q_reported, dtype=float)
        assert self.quad_fix is not None
        T_E_Q = gtsam.Pose3(gtsam.Rot3(R_rep), self.quad_fix[1])
        ship_yaw_std = 0.5
        if len(self.ship_fixes) >= 2:
            t = np.array([(s - self.ship_fixes[-1][0]) / NS for s, _ in self.ship_fixes])
            P = np.array([p for _, p in self.ship_fixes])
            A = np.column_stack([np.ones_like(t), t])
            coef, *_ = np.linalg.lstsq(A, P, rcond=None)
            p_ship, v_ship = coef[0], coef[1]
            speed = float(np.linalg.norm(v_ship[:2]))
            course = math.atan2(v_ship[1], v_ship[0]) if speed > 0.5 else 0.0
            ship_yaw_std = 0.5 if speed > 0.5 else math.pi
            R_E_M = rot_z(course - math.pi / 2.0)  # M: x starboard, y forward
            pos_std = 10.0
        elif self.first_tag is not None:
            T = Transform(T_E_Q.rotation().matrix(), T_E_Q.translation()) @ self.first_tag.T_Q_M
            p_ship, v_ship, R_E_M, pos_std = T.p, np.zeros(3), T.R, 10.0
        else:
            p_ship, v_ship, R_E_M, pos_std = T_E_Q.translation().copy(), np.zeros(3), np.eye(3), 1e3
        twist = np.concatenate([np.zeros(3), R_E_M.T @ v_ship])
        state = KeyframeState(
            k=0,
            stamp_ns=imu.stamp_ns,
            T_E_Q=T_E_Q,
            v_E_Q=np.zeros(3),
            imu_bias=gtsam.imuBias.ConstantBias(),
            T_E_M=gtsam.Pose3(gtsam.Rot3(R_E_M), np.asarray(p_ship, dtype=float)),
            twist_M=twist,
            gps_bias_quad=np.zeros(3),
            gps_bias_ship=np.zeros(3),
            heading_bias=0.0,
        )
        n = self.noise
        prior = {
            "x": np.array([0.1, 0.1, 1.0, 10.0, 10.0, 10.0]),
            "v": np.full(3, 3.0),
            "b": n.bias_prior_sigmas,
            "s": np.array([0.1, 0.1, ship_yaw_std, pos_std, pos_std, pos_std]),
            "w": np.array([0.05, 0.05, 0.02, 1.0, 1.0, 1.0]),
            "g": n.gps_quad_bias_ss,
            "h": n.gps_ship_bias_ss,
            "y": np.array([n.heading_prior_std]),
        }
        return state, prior  # type: ignore[return-value]

    def initialize_at(self, stamp_ns: int, guess: tuple[KeyframeState, dict[str, np.ndarray]], *, fresh: bool) -> None:
        """Start (or restart after a failure) the graph with a keyframe at ``stamp_ns`` and priors."""
        state, prior = guess
        if fresh or self.t0_ns is None:
            self.t0_ns = stamp_ns
            k = 0
        else:
            self.solver = self._new_solver()
            self.estimate_values = gtsam.Values()
            self.pending = PendingFactors()
            self.state_cache = {}
            k = self.k_latest + 1
            self.t0_ns = stamp_ns - k * self.dt_ns
        state.k, state.stamp_ns = k, stamp_ns
        self.segment_k = k
        g = self.pending.graph
        g.add(gtsam.PriorFactorPose3(X(k), state.T_E_Q, sigmas(prior["x"])))
        g.add(gtsam.PriorFactorVector(V(k), state.v_E_Q, sigmas(prior["v"])))
        g.add(gtsam.PriorFactorConstantBias(B(k), state.imu_bias, sigmas(prior["b"])))
        T_E_P, twist_P = self.lever.point(state.T_E_M, state.twist_M)
        g.add(gtsam.PriorFactorPose3(S(k), T_E_P, sigmas(prior["s"])))
        g.add(gtsam.PriorFactorVector(W(k), twist_P, sigmas(prior["w"])))
        g.add(gtsam.PriorFactorVector(G(k), state.gps_bias_quad, sigmas(prior["g"])))
        g.add(gtsam.PriorFactorVector(H(k), state.gps_bias_ship, sigmas(prior["h"])))
        g.add(gtsam.PriorFactorDouble(Y(k), state.heading_bias, gtsam.noiseModel.Isotropic.Sigma(1, float(prior["y"][0]))))
        insert_state(self.pending.values, state, self.lever)
        for key in keys_of(k):
            self.pending.stamps_s[key] = self.t_s(stamp_ns)
        self.k_latest = k
        self.baro.start(self, k, state)
        self._add_keyframe_measurements(k, [] if self.last_imu is None else [np.asarray(self.last_imu.R_E_Q_reported, dtype=float)])
        self.pim = gtsam.PreintegratedImuMeasurements(self.noise.imu_params, state.imu_bias)
        self.attitude_reports = []
        self.pim_start_ns = stamp_ns
        self.latest = state
        self._solve(stamp_ns)

    # ------------------------------------------------------------------ keyframes
    def _new_keyframe(self) -> None:
        assert self.latest is not None and self.pim is not None
        k0, k1 = self.k_latest, self.k_latest + 1
        t1_ns = self.kf_stamp(k1)
        dt = self.dt_ns / NS
        prev = self.latest
        nav = self.pim.predict(gtsam.NavState(prev.T_E_Q, prev.v_E_Q), prev.imu_bias)
        guess = KeyframeState(
            k=k1,
            stamp_ns=t1_ns,
            T_E_Q=nav.pose(),
            v_E_Q=np.asarray(nav.velocity(), dtype=float),
            imu_bias=prev.imu_bias,
            T_E_M=ShipMotion.predict(prev.T_E_M, prev.twist_M, dt),
            twist_M=prev.twist_M,
            gps_bias_quad=self.quad_gps.phi(dt) * prev.gps_bias_quad,
            gps_bias_ship=self.ship_gps.phi(dt) * prev.gps_bias_ship,
            heading_bias=prev.heading_bias,
        )
        g = self.pending.graph
        add_imu_between(g, k0, k1, self.pim, self.bias_walk)
        self.ship.add_between(g, k0, k1, self.t_s(prev.stamp_ns), self.t_s(t1_ns), self.segment_k)
        g.add(self.quad_gps.bias_step(k0, k1, dt))
        g.add(self.ship_gps.bias_step(k0, k1, dt))
        g.add(self.attitude.heading_step(k0, k1, dt))
        insert_state(self.pending.values, guess, self.lever)
        for key in keys_of(k1):
            self.pending.stamps_s[key] = self.t_s(t1_ns)
        self.k_latest = k1
        self.baro.on_keyframe(self, k0, k1, dt)
        self.latest = guess
        reports = self.attitude_reports if self.cfg.attitude_reports == "all" else self.attitude_reports[-1:]
        dR = self.pim.deltaRij().matrix()
        self._add_keyframe_measurements(k1, [R @ dR for R in reports])
        self.pim = gtsam.PreintegratedImuMeasurements(self.noise.imu_params, prev.imu_bias)
        self.attitude_reports = []
        self.pim_start_ns = t1_ns
        if k1 % self.solve_every == 0:
            self._solve(t1_ns)
        else:
            guess.cov = prev.cov

    def _add_keyframe_measurements(self, k: int, reports: list[np.ndarray]) -> None:
        """The reported attitude at keyframe ``k`` (the mean of ``reports``, std / sqrt(n)), then every waiting measurement."""
        factor = self.attitude.factor(k, reports)
        if factor is not None:
            self.pending.graph.add(factor)
        self._flush_measurements()

    def _state_at(self, k: int) -> KeyframeState | None:
        """Keyframe ``k``'s latest estimate (solved, else its initial value), None outside the window; read-only."""
        st = self.state_cache.get(k)
        if st is not None:
            return st
        if self.estimate_values.exists(X(k)):
            st = state_from_values(self.estimate_values, k, self.kf_stamp(k), self.lever)
        elif self.pending.values.exists(X(k)):
            st = state_from_values(self.pending.values, k, self.kf_stamp(k), self.lever)
        else:
            return None
        self.state_cache[k] = st
        return st

    def _flush_measurements(self) -> None:
        """Attach every waiting measurement whose keyframe exists (by exposure time)."""
        assert self.t0_ns is not None
        keep_gps = []
        for source, stamp_ns, z in self.wait_gps:
            k = round((stamp_ns - self.t0_ns) / self.dt_ns)
            if k > self.k_latest:
                keep_gps.append((source, stamp_ns, z))
                continue
            st = self._state_at(k) if k >= 0 else None
            if st is None:
                self.event(stamp_ns, "late_measurement", f"{source.value} GPS fix older than the window: dropped")
                continue
            dt = (stamp_ns - self.kf_stamp(k)) / NS
            unit = self.quad_gps if source is GpsSource.QUAD else self.ship_gps
            self.pending.graph.add(unit.fix_factor(k, st, z, dt))
        self.wait_gps = keep_gps
        keep_tags = []
        for tag in self.wait_tags:
            k = (tag.stamp_ns - self.t0_ns) // self.dt_ns
            if k > self.k_latest or (self.last_imu is not None and tag.stamp_ns > self.last_imu.stamp_ns and k == self.k_latest):
                keep_tags.append(tag)
                continue
            st = self._state_at(k) if k >= 0 else None
            if st is None:
                self.event(tag.stamp_ns, "late_measurement", f"tag {tag.tag_id} older than the window: dropped")
                continue
            self._add_tag(k, st, tag)
        self.wait_tags = keep_tags
        self.baro.flush(self)

    def _add_tag(self, k: int, st: KeyframeState, tag: TagMeasurement) -> None:
        """Tag factor at keyframe ``k``: ``T_Qk_Mk = T_Qk_Qe T_Qe_Me T_Me_Mk`` (exposure ``e``), gated."""
        dt = (tag.stamp_ns - st.stamp_ns) / NS
        pim = preintegrate(self.noise.imu_params, st, tag.stamp_ns, self.imu_buffer, self.last_imu, self.cfg.imu_integration)
        T_Qe_Me = gtsam.Pose3(gtsam.Rot3(tag.T_Q_M.R), tag.T_Q_M.p)
        record = TagRecord(k, pim, T_Qe_Me, dt, self.tags.noise, self.lever)
        Z = record.measurement(st.T_E_Q, st.v_E_Q, st.imu_bias, st.twist_M)
        cov = self.latest.cov if self.latest is not None else None
        d2 = self.tags.d2(st, Z, cov if self.last_tag_ns is not None else None)
        gate_d2 = self.tags.gate_d2
        if d2 > gate_d2:
            self.event(tag.stamp_ns, "tag_gate", f"tag {tag.tag_id} rejected: d2 {d2:.1f} > {gate_d2:.1f}")
            return
        self.event(tag.stamp_ns, "tag_gate", f"tag {tag.tag_id} accepted: d2 {d2:.1f}")
        self.pending.tag_slots.append(self.pending.graph.size())
        self.pending.graph.add(tag_factor(k, Z, self.tags.noise, self.lever))
        if self.last_tag_ns is None or tag.stamp_ns > self.last_tag_ns:
            self.last_tag_ns = tag.stamp_ns
        if self.record_all:
            self.accepted_tag_ns.append(tag.stamp_ns)
            self.tag_records.append(record)

    # ------------------------------------------------------------------ solve
    def _solve(self, stamp_ns: int) -> None:
        p = self.pending
        self.pending = PendingFactors()
        if self.record_all:
            offset = self._recorded.size()
            self._recorded.push_back(p.graph)
            self._recorded_tag_slots.update(offset + i for i in p.tag_slots)
            self._recorded_values.insert(p.values)
        t_start = time.perf_counter()
        try:
            self.state_cache = {}
            self.estimate_values = self.solver.update(p.graph, p.values, p.stamps_s)
            k = self.k_latest
            st = state_from_values(self.estimate_values, k, self.kf_stamp(k), self.lever)
            speed = max(float(np.linalg.norm(st.v_E_Q)), float(np.linalg.norm(st.twist_M[3:])))
            if not math.isfinite(speed) or speed > self.cfg.max_speed_mps:
                raise SmootherError(f"divergence: estimated speed {speed:.1f} m/s > {self.cfg.max_speed_mps} m/s")
            st.cov = self.lever.cov_to_pad(self.solver.covariance([X(k), V(k), S(k), W(k), Y(k)]))
            if self.ship.heave is not None and k > self.segment_k and self.estimate_values.exists(W(k - 1)):
                prev = self.lever.pad(self.estimate_values.atPose3(S(k - 1)), self.estimate_values.atVector(W(k - 1)))
                st.a_deck_mps2 = (st.v_deck_mps - pad_climb_rate(*prev)) / (self.dt_ns / NS)  # the rate of the heave rate
        except SmootherError as exc:
            self._recover(stamp_ns, str(exc))
            return
        self.update_times_s.append(time.perf_counter() - t_start)
        self.latest = st
        if self.record_all:
            for kk in range(max(0, k - round(self.cfg.lag_s * self.keyframe_rate_hz) - 1), k + 1):
                if self.estimate_values.exists(X(kk)):
                    self.history[kk] = state_from_values(self.estimate_values, kk, self.kf_stamp(kk), self.lever)

    def _recover(self, stamp_ns: int, reason: str) -> None:
        """Numerical failure: restart the graph from the last good state and the latest measurements."""
        self.n_resets += 1
        self.event(stamp_ns, "reset", f"smoother failure ({reason}); re-initialised from the latest measurements")
        last = self.latest
        if last is None or self.last_imu is None or self.quad_fix is None:
            self._reset_state()
            return
        state, prior = self._initial_state(self.last_imu)
        # keep what is still credible from the last good estimate, with inflated priors
        if math.isfinite(float(np.linalg.norm(last.v_E_Q))) and float(np.linalg.norm(last.v_E_Q)) < self.cfg.max_speed_mps:
            state.v_E_Q = last.v_E_Q
            state.T_E_M = last.T_E_M
            state.twist_M = last.twist_M
            state.gps_bias_quad, state.gps_bias_ship = last.gps_bias_quad, last.gps_bias_ship
            state.heading_bias = last.heading_bias
            prior["s"] = np.array([0.1, 0.1, 0.3, 5.0, 5.0, 5.0])
        self.last_tag_ns = None
        self.wait_tags.clear()
        self.initialize_at(self.last_imu.stamp_ns, (state, prior), fresh=False)

    # ------------------------------------------------------------------ output
    def _propagated(self) -> tuple[KeyframeState, gtsam.NavState] | None:
        """The latest keyframe and the quadrotor's state at the last IMU sample, predicted from it with the IMU since."""
        st = self.latest
        if st is None or self.pim is None:
            return None
        return st, self.pim.predict(gtsam.NavState(st.T_E_Q, st.v_E_Q), st.imu_bias)

    def velocity_estimate(self) -> tuple[np.ndarray, np.ndarray, float, float, np.ndarray] | None:
        """What the wind observer reads of :meth:`nav_estimate` (which costs ten times as much), the same numbers: the
        quadrotor's velocity and its covariance (``cov_quad[3:, 3:]``: the marginal's ``v`` block, which it maps one to
        one), the yaw, the heading bias's variance, and the latest keyframe's accelerometer bias (Q)."""
        latest = self._propagated()
        if latest is None:
            return None
        st, nav = latest
        yaw = yaw_from_R(nav.pose().rotation().matrix())
        v_E_Q = np.asarray(nav.velocity(), dtype=float)
        accel_bias = np.asarray(st.imu_bias.accelerometer(), dtype=float)
        if st.cov is None:
            return v_E_Q, np.zeros((3, 3)), yaw, 0.0, accel_bias
        return v_E_Q, st.cov[COV_V, COV_V].copy(), yaw, float(st.cov[COV_Y, COV_Y]), accel_bias

    def nav_estimate(self, stamp_ns: int, st: KeyframeState | None = None) -> NavEstimate | None:
        """The estimate at ``stamp_ns``: the latest keyframe propagated with the IMU (quadrotor) and the twist (ship)."""
        if st is None:
            latest = self._propagated()
            if latest is None:
                return None
            st, nav = latest
            t_nav_ns = self.last_imu.stamp_ns if self.last_imu is not None else st.stamp_ns
            t_nav_ns = max(t_nav_ns, st.stamp_ns)
            # extrapolate the last bit (estimate asked a little after the last IMU sample) at constant velocity
            extra = max(0.0, (stamp_ns - t_nav_ns) / NS)
            T_E_Q = nav.pose()
            v_E_Q = np.asarray(nav.velocity(), dtype=float)
            T_E_Q = gtsam.Pose3(T_E_Q.rotation(), T_E_Q.translation() + v_E_Q * extra)
        else:  # a smoothed keyframe (fgo-batch): constant velocity to the asked time
            v_E_Q = st.v_E_Q
            T_E_Q = gtsam.Pose3(st.T_E_Q.rotation(), st.T_E_Q.translation() + v_E_Q * ((stamp_ns - st.stamp_ns) / NS))
        relative_valid = self.last_tag_ns is not None and stamp_ns - self.last_tag_ns <= self.relative_timeout_ns
        return nav_estimate(st, T_E_Q, v_E_Q, stamp_ns, relative_valid, self.ship.tilt_oscillators())
