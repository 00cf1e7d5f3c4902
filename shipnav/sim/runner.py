"""The closed-loop runner: world -> estimator -> mission -> world, recorded to a log.

One control tick per ``1 / control.relative_rate_hz`` (the mission runs its inertial
stages at ``control.inertial_rate_hz`` inside that). Between ticks the world integrates
the held attitude command and returns every record that arrives; measurements go to
the estimator (truth only to the ``truth`` oracle) and everything goes to the log.

The result is a :class:`MissionResult`, whose :meth:`MissionResult.summary` is the
summary JSON contract (docs/cli.md "Summary JSON"): ``scenario``, ``seed``, ``estimator``, ``outcome``,
``landed``, ``touchdown``, ``phases``, ``rms``, ``sim_time_s``, ``wall_time_s``, ``switch_transient``, ``wind_rms_mps``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from shipnav.config import Scenario
from shipnav.control.mission import Mission
from shipnav.estimation.base import create_estimator
from shipnav.frames import GRAVITY_MPS2, Datum, geodetic_to_enu, relative_position_bfi
from shipnav.metrics_core import nees_summary, rms_by_phase, wind_rms
from shipnav.records import (
    AttitudeCommand,
    GpsFix,
    GpsSource,
    MissionPhase,
    NavEstimate,
    Phase,
    QuadTruth,
    SensorBiasTruth,
    ShipTruth,
    WindTruth,
)
from shipnav.sim.world import Contact, World

__all__ = ["MissionResult", "PhaseSpan", "run_mission", "touchdown_outcome"]

NS = 1_000_000_000
TRUTH_TYPES = (QuadTruth, ShipTruth, WindTruth, SensorBiasTruth)
STAGE_C = (Phase.TRACK, Phase.DESCEND)


@dataclass(slots=True)
class PhaseSpan:
    name: str
    start_s: float
    end_s: float


@dataclass(slots=True)
class MissionResult:
    """Everything a closed-loop run reports (see :meth:`summary`)."""

    scenario: str
    seed: int
    estimator: str
    outcome: str
    contact: Contact | None
    phases: list[PhaseSpan]
    rms: dict[str, dict[str, float | None]]
    sim_time_s: float
    wall_time_s: float
    first_tag_s: float | None = None
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def landed(self) -> bool:
        return self.outcome == "landed"

    def summary(self) -> dict[str, Any]:
        """The summary JSON contract (extend freely, never rename)."""
        touchdown = {"t_s": None, "horizontal_error_m": None, "vertical_speed_mps": None, "tilt_deg": None, "surface": None}
        if self.contact is not None:
            touchdown = {
                "t_s": self.contact.t_ns / NS,
                "horizontal_error_m": self.contact.horizontal_error_m,
                "vertical_speed_mps": self.contact.vertical_speed_mps,
                "tilt_deg": float(self.contact.tilt_deg),
                "surface": self.contact.surface,
            }
        return {
            "scenario": self.scenario,
            "seed": self.seed,
            "estimator": self.estimator,
            "outcome": self.outcome,
            "landed": self.landed,
            "touchdown": touchdown,
            "phases": [{"name": p.name, "start_s": p.start_s, "end_s": p.end_s} for p in self.phases],
            "rms": self.rms,
            "sim_time_s": self.sim_time_s,
            "wall_time_s": self.wall_time_s,
            "first_tag_s": self.first_tag_s,
            **self.extra,
        }


def touchdown_outcome(contact: Contact, scenario: Scenario) -> str:
    """``landed`` (on the pad, gentle, level enough), ``crashed`` (on the pad, too hard or tilted, or in the sea) or ``missed``."""
    td = scenario.touchdown
    if contact.surface == "sea":
        return "crashed"
    if contact.horizontal_error_m > td.pad_radius_m:
        return "missed"
    if contact.vertical_speed_mps > td.max_vertical_speed_mps or contact.tilt_deg > td.max_tilt_deg:
        return "crashed"
    return "landed"


def run_mission(
    scenario: Scenario,
    *,
    estimator: str = "ekf",
    seed: int = 0,
    log: Any | None = None,
    progress: Callable[[float], None] | None = None,
) -> MissionResult:
    """Fly the whole mission once; write every record to ``log`` (a LogWriter) if given."""
    wall0 = time.perf_counter()
    world = World(scenario, seed)  # each sees its part: the world no belief, the estimator and the mission no world
    est = create_estimator(estimator, scenario)
    mission = Mission(scenario)
    uses_truth = bool(getattr(est, "uses_truth", False))
    datum = Datum(scenario.datum.lat_deg, scenario.datum.lon_deg, scenario.datum.alt_m)
    if log is not None:
        log.write_static_tf(0, world.camera.T_Q_C)

    tick_ns = round(NS / scenario.control.relative_rate_hz)
    end_ns = int(scenario.scenario.duration_s * NS)
    command = AttitudeCommand(0, 0.0, 0.0, 0.0, scenario.vehicle.mass_kg * GRAVITY_MPS2)
    phases: list[PhaseSpan] = []
    rms = _PhaseSamples()
    gps_quad: np.ndarray | None = None
    gps_ship: np.ndarray | None = None
    first_tag_s: float | None = None
    transient = _SwitchTransient()
    wind_t: list[float] = []
    wind_est: list[np.ndarray] = []
    wind_cov: list[np.ndarray] = []
    wind_true: list[np.ndarray] = []
    outcome = "timeout"
    t_ns = 0
    next_progress = 0.0
    while t_ns < end_ns:
        t_next = t_ns + tick_ns
        for record in world.step(command, t_next):
            if log is not None:
                log.write(record)
            if isinstance(record, TRUTH_TYPES):
                if uses_truth:
                    est.process(record)
                continue
            if isinstance(record, GpsFix):
                p = geodetic_to_enu(record.lat_deg, record.lon_deg, record.alt_m, datum)
                if record.source is GpsSource.QUAD:
                    gps_quad = p
                else:
                    gps_ship = p
            elif first_tag_s is None and getattr(record, "detections", None):
                first_tag_s = record.stamp_ns / NS
            est.process(record)
        t_ns = t_next
        if world.contact is not None:
            outcome = touchdown_outcome(world.contact, scenario)
            if log is not None:  # the truth at the contact instant, for the log's touchdown figures
                log.write(MissionPhase(world.contact.t_ns, Phase.TOUCHDOWN, f"contact ({world.contact.surface})"))
                log.write(world.contact.quad)
                log.write(world.contact.ship)
            break
        nav = est.estimate(t_ns)
        status = mission.update(t_ns, nav)
        command = status.command
        est.process(command)
        if status.phase_change is not None:
            if phases:
                phases[-1].end_s = t_ns / NS
            phases.append(PhaseSpan(status.phase_change.phase.value, t_ns / NS, t_ns / NS))
            if status.phase_change.phase is Phase.TRACK:
                transient.start(t_ns)
        if log is not None:
            if nav is not None:
                log.write(nav)
            log.write(command)
            if status.phase_change is not None:
                log.write(status.phase_change)
            for event in est.drain_events():
                log.write(event)
        else:
            est.drain_events()
        if nav is not None:
            rms.add(mission.phase, nav, world.quad_truth(), world.ship_truth(), gps_quad, gps_ship)
            wind_t.append(t_ns / NS)
            wind_est.append(nav.wind_E_mps)
            wind_cov.append(nav.cov_wind)
            wind_true.append(world.wind_truth().wind_E_mps)
        transient.add(t_ns, world.quad_truth(), world.ship_truth())
        if status.finished is not None:
            outcome = status.finished
            break
        if progress is not None and t_ns / end_ns >= next_progress:
            progress(t_ns / end_ns)
            next_progress += 0.01
    if phases:
        phases[-1].end_s = t_ns / NS
    if world.contact is not None and phases:
        phases.append(PhaseSpan(Phase.TOUCHDOWN.value, t_ns / NS, t_ns / NS))
    rms_out = rms.table()
    return MissionResult(
        scenario=scenario.scenario.name,
        seed=seed,
        estimator=estimator,
        outcome=outcome,
        contact=world.contact,
        phases=phases,
        rms=rms_out,
        sim_time_s=t_ns / NS,
        wall_time_s=time.perf_counter() - wall0,
        first_tag_s=first_tag_s,
        extra={
            "switch_transient": transient.summary(),
            "nees": rms.nees(),
            "wind_rms_mps": wind_rms(np.array(wind_t), np.array(wind_est), np.array(wind_cov), np.array(wind_true)),
        },
    )


class _SwitchTransient:
    """The true horizontal tracking error after the first switch to relative control.

    Integrator seeding is judged on it: ``peak_m`` is the largest error within ``WINDOW_S``
    of the switch, ``settling_s`` the time after which it stays below ``BAND_M`` (None if
    it never does within the window, or the run ended first).
    """

    WINDOW_S = 20.0
    BAND_M = 0.5

    def __init__(self) -> None:
        self.t0_ns: int | None = None
        self.samples: list[tuple[float, float]] = []
        self.done = False

    def start(self, t_ns: int) -> None:
        if self.t0_ns is None:
            self.t0_ns = t_ns

    def add(self, t_ns: int, quad: QuadTruth, ship: ShipTruth) -> None:
        if self.t0_ns is None or self.done:
            return
        dt_s = (t_ns - self.t0_ns) / NS
        if dt_s > self.WINDOW_S:
            self.done = True
            return
        self.samples.append((dt_s, float(np.hypot(*(ship.T_E_M.p[:2] - quad.T_E_Q.p[:2])))))

    def summary(self) -> dict[str, float | None]:
        if not self.samples:
            return {"peak_m": None, "settling_s": None, "window_s": self.WINDOW_S}
        errors = [e for _, e in self.samples]
        above = [t for t, e in self.samples if e > self.BAND_M]
        settling = 0.0 if not above else (above[-1] if above[-1] < self.samples[-1][0] else None)
        return {"peak_m": max(errors), "settling_s": settling, "window_s": self.WINDOW_S}


class _PhaseSamples:
    """The per-tick errors behind the summary's ``rms[phase][metric]`` (NaN where a tick has no value)."""

    # height_m: error of the inertial height above the pad the mission flies on in stages A-B (estimated
    # p_E_Q z - p_E_S z against the truth; both GPS frames' vertical biases included)
    METRICS = ("relative_estimate_m", "relative_gps_m", "tracking_m", "height_m")
    ORDER = (Phase.RENDEZVOUS, Phase.ACQUIRE, Phase.TRACK, Phase.DESCEND, Phase.ABORT)

    def __init__(self) -> None:
        self.phase: list[str] = []
        self.values: list[tuple[float, float, float]] = []
        self.rel_errors: list[np.ndarray] = []  # where the relative estimate is valid
        self.rel_covs: list[np.ndarray] = []
        self.quad_errors: list[np.ndarray] = []
        self.quad_covs: list[np.ndarray] = []
        self.values: list[tuple[float, float, float, float]] = []

    def add(
        self, phase: Phase, nav: NavEstimate, quad: QuadTruth, ship: ShipTruth, gps_quad: np.ndarray | None, gps_ship: np.ndarray | None
    ) -> None:
        true_rel = relative_position_bfi(quad.T_E_Q, ship.T_E_M.p)
        estimate = gps = tracking = math.nan
        if nav.relative_valid:
            estimate = float(np.hypot(*(nav.p_Qp_M[:2] - true_rel[:2])))
            self.rel_errors.append(nav.p_Qp_M - true_rel)
            self.rel_covs.append(nav.cov_relative[:3, :3])
        self.quad_errors.append(nav.p_E_Q - quad.T_E_Q.p)
        self.quad_covs.append(nav.cov_quad[:3, :3])
        if gps_quad is not None and gps_ship is not None:
            d_gps = gps_ship[:2] - gps_quad[:2]
            d_true = ship.T_E_M.p[:2] - quad.T_E_Q.p[:2]
            gps = float(np.hypot(*(d_gps - d_true)))
        if phase in STAGE_C:
            tracking = float(np.hypot(*true_rel[:2]))
        height = abs(float(nav.p_E_Q[2] - nav.p_E_S[2]) - float(quad.T_E_Q.p[2] - ship.T_E_M.p[2])) if nav.inertial_valid else math.nan
        self.phase.append(phase.value)
        self.values.append((estimate, gps, tracking, height))

    def nees(self) -> dict[str, dict[str, Any]]:
        """The run's NEES of the relative position (where valid) and of the quadrotor position
        (:func:`~shipnav.metrics_core.nees_summary`, the figures ``shipnav compare`` reports for a log)."""

        def one(errors: list[np.ndarray], covs: list[np.ndarray]) -> dict[str, Any]:
            e = np.array(errors, dtype=float).reshape(-1, 3)
            P = np.array(covs, dtype=float).reshape(-1, 3, 3)
            return {k: v for k, v in nees_summary(e, P).items() if k not in ("values", "keep")}

        return {"relative_position": one(self.rel_errors, self.rel_covs), "quad_position": one(self.quad_errors, self.quad_covs)}

    def table(self) -> dict[str, dict[str, float | None]]:
        """``{phase: {metric: rms}}`` (:func:`~shipnav.metrics_core.rms_by_phase`) in mission order, phases without a value left out."""
        if not self.values:
            return {}
        values = np.array(self.values, dtype=float)
        by_phase = rms_by_phase(np.array(self.phase), {k: values[:, i] for i, k in enumerate(self.METRICS)})
        return {
            p.value: by_phase[p.value] for p in self.ORDER if p.value in by_phase and any(v is not None for v in by_phase[p.value].values())
        }
