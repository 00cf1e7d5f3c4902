"""The mission state machine: rendezvous -> acquire -> track -> descend -> touchdown.

Paper stages: A (rendezvous on GPS + IMU), B (acquire the tag, inertial control around
the ship estimate), C (relative tracking and descent in BFI). Switching rules:

- A -> B inside ``switch_radius_m`` of the ship estimate, or when the time to
  rendezvous drops below ``min_time_to_rendezvous_s``;
- B -> C when the estimator reports a valid relative estimate (a tag was seen);
- C -> B when the estimator reports the relative estimate invalid (the paper's
  coast-then-revert rule: the ekf coasts until the tag-loss timeout or until its coast is too
  uncertain), except in the committed final descent, where the tags leave the view by design;
- TRACK -> DESCEND while the horizontal relative error is below ``descent_threshold_m``;
  the descent pauses while the pad is off-centre for the camera footprint, and at
  ``final_descent_height_m`` it waits for the touchdown timing (:meth:`Mission._hold_descent`),
  then regulates the climb rate relative to the deck; with no contact after ``max_blind_s`` it
  backs off until the tag is seen again;
- any -> ABORT when the deck is out of reach (no tag within ``acquire_timeout_s`` of
  acquisition, or the pad is far off under the vehicle low over the deck): climb and
  retry, at most ``max_retries`` times, then the mission ends as ``aborted``.

Integrators are seeded across switches (paper "Controller switching"): moving to
relative control ``I_r = Rbar(psi) I_E``; back, ``I_E = Rbar(psi)^T I_r``; from
rendezvous to acquisition ``I_E = Rbar(xi)^T [I_at, I_ct]``. With seeding disabled they
restart from zero. With the wind explicit (``[control] wind_feedforward``, :meth:`Mission.wind_E`),
every stage feeds forward the drag of the estimated airspeed at its desired velocity, so an
integrator holds only what that leaves out and the seed carries that; the wind's drag at the
new stage's velocity comes from the estimate (:meth:`Mission._feedforward`).

While a tag is not seen in B, the set-point spirals out around the ship estimate after a
short wait (a search pattern): an Archimedean spiral whose radius grows by
``search_radius_m`` per turn, flown at the ground speed of a ``search_radius_m`` circle in
``search_period_s``. The GPS-only relative position is metres off (two GPS biases), so a
fixed circle could miss the pad for good. A retry after an abort without a sighting takes the
spiral up where the last search left it, so each retry searches further out.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from shipnav.beliefs import belief_view
from shipnav.config import Scenario
from shipnav.control.position import (
    AltitudeController,
    InertialController,
    RelativeController,
    RendezvousController,
    drag_feedforward,
    invert_command,
    saturate_norm,
)
from shipnav.control.rendezvous import plan_intercept
from shipnav.frames import GRAVITY_MPS2, Rbar, so3_exp
from shipnav.records import AttitudeCommand, MissionPhase, NavEstimate, Phase

__all__ = ["Mission", "MissionStatus"]

NS = 1_000_000_000
SEARCH_DELAY_S = 3.0
REPLAN_PERIOD_S = 2.0
FAST_LEAN_S = 0.5  # low-pass of the wind-holding acceleration for the touchdown window (gust-scale)
DECK_RATE_S = 0.3  # low-pass of the deck tilt rate (finite differences of the estimated pad attitude)
WAVEOFF_MIN_HEIGHT_M = 0.3  # below this height a committed descent is too close to climb away: no wave-off
WAVEOFF_MARGIN_DEG = 2.0  # a committed descent is waved off beyond the window tilt plus this
PAD_FIX_MAX_AGE_S = 60.0  # the pad's offset from the ship estimate, measured on the tag, is used this long
HOLD_CLIMB_RATE_MPS = 1.0  # climb rate of a hold after a tag loss (away from a heaving deck, quickly)
LEAN_LIMIT_MIN_HEIGHT_M = 4.0  # track_max_lean_deviation_deg applies above this height
COMMIT_CENTRING_HEIGHT_M = 0.5  # the commit's centring tolerance is the footprint fraction at (at most) this height
HOLD_HEIGHT_STD_M = 0.3  # while holding, the coasting relative height is used while its std is at most this
LOW_HEIGHT_STD_FRACTION = 0.5  # below twice the wait height, back off once the height std passes this fraction of max_height_std_m
CONTACT_MAX_S = 1.5  # the deck is predicted at most this far ahead (the time to contact, capped)
CLOSING_SIGMAS = 1.0  # the closing speed predicted at the commit: the descent rate plus this many stds of the relative climb rate
LOW_BACKOFF_CLIMB_MPS = 2.0  # backing off below twice the wait height: climb this fast in E, whatever the coasting height says
LOW_BACKOFF_GAIN = 3.0  # 1/s, the gain of that climb-rate loop on the vehicle's own vertical velocity
YAW_GAIN = 0.5  # 1/s, the yaw-to-wind turn's rate per radian of the lean's angle from the body's y axis
LOW_CONE_FRACTION = 0.6  # below this fraction of the wait height, uncommitted in any phase but A: the thrust squares up to the deck too


@dataclass(frozen=True, slots=True)
class MissionStatus:
    """What the mission did at one tick."""

    command: AttitudeCommand
    phase_change: MissionPhase | None
    finished: str | None  # 'aborted' when the retries are used up, else None


class Mission:
    """Runs the stages and their controllers on the estimator's :class:`NavEstimate`."""

    def __init__(self, scenario: Scenario) -> None:
        scenario = belief_view(scenario)  # the world's sections at their defaults: the mission flies on its beliefs
        self.scn = scenario
        c, m = scenario.control, scenario.mission
        self.cfg_control, self.cfg_mission = c, m
        self.mass = scenario.vehicle.mass_kg
        self.drag = np.asarray(scenario.vehicle.drag_coeff_Q, dtype=float)
        self.max_tilt = math.radians(scenario.inner_loop.max_tilt_deg)
        self.rendezvous = RendezvousController(c)
        self.inertial = InertialController(c)
        self.relative = RelativeController(c)
        self.relative_inertial = InertialController(c)  # ablation: stage-C feedback in E
        self.relative_inertial.pid.kp, self.relative_inertial.pid.ki, self.relative_inertial.pid.kd = c.relative_gains
        self.altitude = AltitudeController(c)
        self.phase = Phase.RENDEZVOUS
        self.phase_start_ns = 0
        self.retries = 0
        self.height_d_m = m.acquisition_altitude_m
        self.last_inertial_ns: int | None = None
        self.last_tick_ns: int | None = None
        self.last_plan_ns: int | None = None
        self.held = AttitudeCommand(0, 0.0, 0.0, 0.0, self.mass * GRAVITY_MPS2)
        self.abort_target_m = m.acquisition_altitude_m + m.abort_climb_m
        self.started = False
        self.committed = False  # the final, blind descent has begun (at committed_ns)
        self.committed_ns = 0
        self.search_theta = 0.0  # angle along the search spiral (ACQUIRE)
        self.hold_slow_Qp = np.zeros(2)  # wind-holding acceleration, low-passed over lean_filter_s
        self.hold_fast_Qp = np.zeros(2)  # the same over FAST_LEAN_S
        self.hold_ns: int | None = None  # stamp of the last lean-filter update
        self.deck_tan = np.zeros(2)  # estimated deck normal as a tangent (n_x / n_z, n_y / n_z) in Qp
        self.deck_tan_rate = np.zeros(2)
        self.deck_ns: int | None = None
        self.lost_ns: int | None = None  # holding on the coasting estimate since (tag lost in stage C)
        self.lost_height_m = 0.0
        self.low_hold_until_ns: int | None = None  # ACQUIRE after a failed coast: hold low on the pad's last fix until then
        self.pad_offset_E = np.zeros(2)  # pad (tag) minus ship estimate (GPS), horizontal, at pad_fix_ns
        self.pad_fix_ns: int | None = None
        self.height_offset_m = 0.0  # tag height minus GPS height at pad_fix_ns
        self.waveoffs = 0
        self.wind_on = False  # the controllers' feed-forward uses the estimated wind (wind_E)
        self.wind_used_E = np.zeros(2)  # the wind in the last feed-forward
        self.psi_ns: int | None = None  # the yaw of the last tick (to carry the BFI states through a turn)
        self.psi_last = 0.0
        self.note = ""  # set by the control step when it decides something within the phase
        cam = scenario.camera
        self.tan_half_vfov = (cam.height_px / cam.width_px) * math.tan(math.radians(cam.hfov_deg) / 2)

    # -- switching -----------------------------------------------------------------
    def _switch(self, t_ns: int, phase: Phase, est: NavEstimate, detail: str = "") -> MissionPhase:
        old = self.phase
        seeding = self.cfg_control.integrator_seeding
        stage_c = (Phase.TRACK, Phase.DESCEND)
        if old == Phase.RENDEZVOUS and phase != Phase.RENDEZVOUS:
            self.inertial.pid.seed(self.rendezvous.integral_E() if seeding else np.zeros(2))
        if old not in stage_c and phase in stage_c:
            self.search_theta = 0.0  # the pad is found: a later search starts around it anew
            I_r = Rbar(est.yaw_rad) @ self.inertial.pid.integral if seeding else np.zeros(2)
            self.relative.pid.seed(I_r)
            self.relative_inertial.pid.seed(self.inertial.pid.integral if seeding else np.zeros(2))
        if old in stage_c and phase not in stage_c:
            if self.cfg_control.relative_feedback_frame == "bfi":
                I_E = Rbar(est.yaw_rad).T @ self.relative.pid.integral
            else:
                I_E = self.relative_inertial.pid.integral
            self.inertial.pid.seed(I_E if seeding else np.zeros(2))
        if phase == Phase.DESCEND and old != Phase.DESCEND:
            self.height_d_m = -float(est.p_Qp_M[2])  # TRACK -> DESCEND: the tag's height
        if phase != old:
            self.committed = False
        if phase == Phase.ACQUIRE and old != Phase.ACQUIRE:
            self.height_d_m = self.cfg_mission.acquisition_altitude_m
            self.low_hold_until_ns = None
            if old in stage_c and self.lost_ns is not None:  # the coast gave out: hold low on the pad's last fix first
                self.low_hold_until_ns = self.lost_ns + int(self.cfg_mission.tag_loss_hold_s * NS)
                low_floor = 2.0 * self.cfg_mission.final_descent_height_m  # not lower than the heaving deck's reach
                self.height_d_m = min(
                    max(self.lost_height_m, low_floor) + self.cfg_mission.hold_climb_m, self.cfg_mission.acquisition_altitude_m
                )
        if phase != old:
            self.lost_ns = None
        self.phase = phase
        self.phase_start_ns = t_ns
        return MissionPhase(t_ns, phase, detail)

    def _height(self, est: NavEstimate) -> tuple[float, float]:
        """Height above the deck and climb rate relative to it: from the tag in stage C, else GPS
        (corrected by the tag's height offset from GPS when the tag was seen in the last ``PAD_FIX_MAX_AGE_S``)."""
        coasting = self.lost_ns is not None and math.sqrt(max(float(est.cov_relative[2, 2]), 0.0)) <= HOLD_HEIGHT_STD_M
        if est.relative_valid or self.committed or coasting:  # committed or holding: the coasting relative estimate beats GPS
            return -float(est.p_Qp_M[2]), -float(est.v_Qp_M[2])
        offset = self.height_offset_m if self._pad_fix_fresh(est.stamp_ns) else 0.0
        return float(est.p_E_Q[2] - est.p_E_S[2]) + offset, float(est.v_E_Q[2] - est.v_E_S[2])

    def _pad_fix_fresh(self, t_ns: int) -> bool:
        return self.pad_fix_ns is not None and t_ns - self.pad_fix_ns <= int(PAD_FIX_MAX_AGE_S * NS)

    def _remember_pad(self, est: NavEstimate) -> None:
        """While the tag is seen: the pad's horizontal offset and height offset from the GPS-based ship estimate."""
        pad_E = est.p_E_Q[:2] + Rbar(est.yaw_rad).T @ est.p_Qp_M[:2]
        self.pad_offset_E = pad_E - est.p_E_S[:2]
        self.height_offset_m = -float(est.p_Qp_M[2]) - float(est.p_E_Q[2] - est.p_E_S[2])
        self.pad_fix_ns = est.stamp_ns

    def _coast_usable(self, est: NavEstimate) -> bool:
        """The coasting relative estimate is good enough to hold on (horizontal std at most ``hold_max_std_m``)."""
        var = max(float(est.cov_relative[0, 0]), float(est.cov_relative[1, 1]), 0.0)
        return math.sqrt(var) <= self.cfg_mission.hold_max_std_m

    # -- wind ---------------------------------------------------------------------------
    def wind_E(self, est: NavEstimate) -> np.ndarray:
        """The estimated horizontal wind in E the controllers use: the estimate's while ``[control] wind_feedforward``
        and its horizontal std is at most ``wind_max_std_mps``, else zero (the drag of the ground speed alone). The std
        is the one given the estimator's heading (``cov_wind_given_heading`` where reported): the controllers rotate the
        wind into BFI by the same ``yaw_rad``, so its heading error cancels there."""
        c = self.cfg_control
        P = np.asarray(est.cov_wind if est.cov_wind_given_heading is None else est.cov_wind_given_heading, dtype=float)
        if not c.wind_feedforward or max(float(P[0, 0]), float(P[1, 1])) > c.wind_max_std_mps**2:
            return np.zeros(2)
        return np.asarray(est.wind_E_mps, dtype=float)[:2]

    def _feedforward(self, est: NavEstimate, v_d_E: np.ndarray, psi: float) -> np.ndarray:
        """The drag feed-forward of the stage (in Qp): the drag of the estimated airspeed ``v_d - W`` at the desired
        ground velocity ``v_d_E`` (:func:`~shipnav.control.position.drag_feedforward`, nominal vehicle).

        When the wind starts (or stops) being used, the active integrator hands over: it gives up (takes back) the
        wind's part of the feed-forward, so the command does not jump; at the stage switches the integrators carry
        only what the feed-forward does not explain."""
        w = self.wind_E(est)
        on = bool(np.any(w != 0.0))
        u_f = drag_feedforward(Rbar(psi) @ (np.asarray(v_d_E, dtype=float)[:2] - w), self.drag, self.mass)
        if on != self.wind_on:
            delta = u_f - drag_feedforward(Rbar(psi) @ (np.asarray(v_d_E, dtype=float)[:2] - self.wind_used_E), self.drag, self.mass)
            self._integrator_handover(delta, psi)
            self.wind_on = on
        self.wind_used_E = w.copy()
        return u_f

    def _integrator_handover(self, delta_Qp: np.ndarray, psi: float) -> None:
        """Take ``delta_Qp`` (a change of the feed-forward, in Qp) out of the active stage's integrator, per axis at most
        what it holds (it never crosses zero: what it has not learnt of the wind it cannot give up)."""
        delta_E = Rbar(psi).T @ delta_Qp

        def give(integral: np.ndarray, delta: np.ndarray) -> np.ndarray:
            out = integral - delta
            return np.where(np.sign(out) == np.sign(integral), out, 0.0)

        if self.phase == Phase.RENDEZVOUS:
            self.rendezvous.seed_E(give(self.rendezvous.integral_E(), delta_E))
        elif self.phase in (Phase.ACQUIRE, Phase.ABORT):
            self.inertial.pid.seed(give(self.inertial.pid.integral, delta_E))
        elif self.cfg_control.relative_feedback_frame == "bfi":
            self.relative.pid.seed(give(self.relative.pid.integral, delta_Qp))
        else:
            self.relative_inertial.pid.seed(give(self.relative_inertial.pid.integral, delta_E))

    # -- lean and deck ------------------------------------------------------------------
    def _update_lean(self, t_ns: int, hold_Qp: np.ndarray) -> None:
        """Low-pass the wind-holding acceleration (integral term + feed-forward, in Qp) into the lean predictors."""
        if self.hold_ns is None:
            self.hold_slow_Qp = hold_Qp.copy()
            self.hold_fast_Qp = hold_Qp.copy()
        else:
            dt = max(0.0, (t_ns - self.hold_ns) / NS)
            a_slow = 1.0 - math.exp(-dt / self.cfg_mission.lean_filter_s)
            a_fast = 1.0 - math.exp(-dt / FAST_LEAN_S)
            self.hold_slow_Qp = self.hold_slow_Qp + a_slow * (hold_Qp - self.hold_slow_Qp)
            self.hold_fast_Qp = self.hold_fast_Qp + a_fast * (hold_Qp - self.hold_fast_Qp)
        self.hold_ns = t_ns

    def _update_deck(self, est: NavEstimate) -> None:
        """The estimated deck normal (``R_Qp_M`` z axis) as a tangent, and its filtered rate."""
        n = np.asarray(est.R_Qp_M, dtype=float)[:, 2]
        tan = n[:2] / max(float(n[2]), 0.1)
        if self.deck_ns is not None and est.stamp_ns > self.deck_ns:
            dt = (est.stamp_ns - self.deck_ns) / NS
            a = 1.0 - math.exp(-dt / DECK_RATE_S)
            self.deck_tan_rate = self.deck_tan_rate + a * ((tan - self.deck_tan) / dt - self.deck_tan_rate)
        self.deck_tan = tan
        self.deck_ns = est.stamp_ns

    def camera_target_Qp(self, height: float) -> np.ndarray:
        """Where the pad should be in Qp for the fixed camera to look at it: ``-h u_hold / g`` (the camera,
        along ``-z`` of the body, points away from the lean), tapered to zero between twice the wait height
        and the wait height, so that the final descent starts over the pad."""
        m = self.cfg_mission
        if not m.lean_compensation:
            return np.zeros(2)
        h_f = m.final_descent_height_m
        taper = 1.0 if h_f <= 0.0 else min(max((height - h_f) / h_f, 0.0), 1.0)
        lean = saturate_norm(self.hold_slow_Qp / GRAVITY_MPS2, math.tan(self.max_tilt))
        return -max(height, 0.0) * taper * lean

    def _aim_Qp(self, height: float) -> np.ndarray:
        """Where stage C holds the pad in Qp: where the camera looks (:meth:`camera_target_Qp`; committed, over the
        pad), plus, in the descent below twice the wait height, the flare's drift (:meth:`flare_drift_Qp`)."""
        aim = np.zeros(2) if self.committed else self.camera_target_Qp(height)
        if self.phase == Phase.DESCEND and height <= 2.0 * self.cfg_mission.final_descent_height_m:
            aim = aim + self.flare_drift_Qp(height)
        return aim

    def flare_drift_Qp(self, height: float) -> np.ndarray:
        """Where the pad should be in Qp so that the flare's drift ends over it: in the flare the thrust is held within
        ``touchdown_max_tilt_deg`` of the deck normal, so a lean beyond that cone (the wind-holding acceleration over
        ``FAST_LEAN_S``) gives way and the vehicle accelerates downwind by ``g (tan lean - tan cone)`` until contact:
        ``d = a t^2 / 2`` over the flare still ahead (from ``min(h, touchdown_flare_height_m)``); the pad is held that
        far downwind. Zero when the lean is inside the cone (calm air)."""
        hold = self.hold_fast_Qp
        norm = float(np.hypot(*hold))
        a_drift = norm - GRAVITY_MPS2 * math.tan(math.radians(self.cfg_mission.touchdown_max_tilt_deg))
        if a_drift <= 0.0:
            return np.zeros(2)
        t_f = self._time_to_contact(min(height, self.cfg_mission.touchdown_flare_height_m))
        return -(hold / norm) * 0.5 * a_drift * t_f * t_f

    def _time_to_contact(self, height: float) -> float:
        """Seconds to contact at the committed descent rate, capped at ``CONTACT_MAX_S``."""
        return min(max(height - self.scn.touchdown.leg_height_m, 0.0) / self.cfg_mission.final_descent_rate_mps, CONTACT_MAX_S)

    def _deck_ahead(self, est: NavEstimate, t_s: float) -> tuple[np.ndarray, float]:
        """The deck normal (as a tangent ``(n_x / n_z, n_y / n_z)`` in Qp) and the pad's vertical velocity ``t_s`` ahead.

        With the estimator's deck model (``est.deck_model``): ``n(t) = Exp(omega t + alpha t^2 / 2) n`` and
        ``v_z(t) = v_z + a_z t`` from its rates and accelerations; otherwise the pad attitude's filtered rate of change
        carried linearly and the deck's climb rate ``v_E_Q.z + v_Qp_M.z`` held."""
        if not est.deck_model:
            return self.deck_tan + self.deck_tan_rate * t_s, float(est.v_E_Q[2] + est.v_Qp_M[2])
        n = np.asarray(est.R_Qp_M, dtype=float)[:, 2]
        turn = np.asarray(est.omega_Qp_M, dtype=float) * t_s + 0.5 * np.asarray(est.alpha_Qp_M, dtype=float) * t_s * t_s
        n_t = so3_exp(turn) @ n
        return n_t[:2] / max(float(n_t[2]), 0.1), float(est.v_deck_mps + est.a_deck_mps2 * t_s)

    def _window_tilt_deg(self, est: NavEstimate, height: float) -> float:
        """Angle between the thrust that holds against the wind now and the deck normal predicted at contact."""
        lean = self.hold_fast_Qp / GRAVITY_MPS2
        deck, _ = self._deck_ahead(est, self._time_to_contact(height))
        a = np.array([lean[0], lean[1], 1.0])
        b = np.array([deck[0], deck[1], 1.0])
        c = float(a @ b) / (float(np.linalg.norm(a)) * float(np.linalg.norm(b)))
        return math.degrees(math.acos(max(-1.0, min(1.0, c))))

    def _closing_at_contact(self, est: NavEstimate) -> float:
        """The closing speed on the deck predicted at contact: the committed descent rate, relative to the deck, plus
        ``CLOSING_SIGMAS`` stds of the estimated relative climb rate (what the vehicle may be off by, flying on the estimate)."""
        return self.cfg_mission.final_descent_rate_mps + CLOSING_SIGMAS * math.sqrt(max(float(est.cov_relative[5, 5]), 0.0))

    def _deck_cone(self, u: np.ndarray, a_z: float, deck_tan: np.ndarray) -> np.ndarray:
        """Clamp the thrust direction ``(u, g + a_z)`` to ``touchdown_max_tilt_deg`` of the deck normal ``deck_tan``."""
        a_up = max(GRAVITY_MPS2 + a_z, 0.2 * GRAVITY_MPS2)
        t = np.array([u[0], u[1], a_up])
        t /= np.linalg.norm(t)
        n = np.array([deck_tan[0], deck_tan[1], 1.0])
        n /= np.linalg.norm(n)
        cos_max = math.cos(math.radians(self.cfg_mission.touchdown_max_tilt_deg))
        c = float(t @ n)
        if c >= cos_max:
            return u
        w = t - c * n
        w /= max(float(np.linalg.norm(w)), 1e-12)
        t2 = cos_max * n + math.sqrt(1.0 - cos_max * cos_max) * w
        return a_up * t2[:2] / t2[2]

    # -- one tick --------------------------------------------------------------------
    def update(self, t_ns: int, est: NavEstimate | None) -> MissionStatus:
        """Advance the state machine to ``t_ns`` and return the command to hold until the next tick."""
        if est is None:  # estimator not initialised: hover
            return MissionStatus(AttitudeCommand(t_ns, 0.0, 0.0, 0.0, self.mass * GRAVITY_MPS2), None, None)
        change: MissionPhase | None = None
        if not self.started:
            self.started = True
            self.phase_start_ns = t_ns
            change = MissionPhase(t_ns, self.phase, "start")
        dt_rel = 1.0 / self.cfg_control.relative_rate_hz
        m = self.cfg_mission
        in_phase_s = (t_ns - self.phase_start_ns) / NS
        horizontal_error = float(np.hypot(*est.p_Qp_M[:2])) if est.relative_valid else math.inf
        if est.relative_valid:
            self._remember_pad(est)
        self._follow_yaw(est)
        self._update_deck(est)
        height, climb = self._height(est)
        if est.relative_valid and not self.committed:  # the error that gates the descent: from where the camera looks
            horizontal_error = float(np.hypot(*(est.p_Qp_M[:2] - self._aim_Qp(height))))

        # transitions
        new: tuple[Phase, str] | None = None
        if self.phase == Phase.RENDEZVOUS:
            plan = plan_intercept(est.p_E_Q, est.p_E_S, est.v_E_S, self.cfg_control.approach_speed_mps)
            distance = float(np.hypot(*(est.p_E_S[:2] - est.p_E_Q[:2])))
            if est.relative_valid:
                new = (Phase.TRACK, "tag seen during rendezvous")
            elif distance < m.switch_radius_m or plan.t_r_s < m.min_time_to_rendezvous_s:
                new = (Phase.ACQUIRE, f"{distance:.1f} m from the ship, t_r {plan.t_r_s:.1f} s")
        elif self.phase == Phase.ACQUIRE:
            if est.relative_valid:
                new = (Phase.TRACK, "tag acquired")
            elif in_phase_s > m.acquire_timeout_s:
                new = (Phase.ABORT, f"no tag within {m.acquire_timeout_s:g} s")
        elif self.phase in (Phase.TRACK, Phase.DESCEND):
            lost = not est.relative_valid and not self.committed  # the last centimetres are blind by design
            if lost and self.lost_ns is None and m.tag_loss_hold_s > 0.0 and self._coast_usable(est):
                self.lost_ns, self.lost_height_m = t_ns, height
                self.height_d_m = height
                new = (self.phase, f"tag lost at {height:.2f} m: holding on the coasting estimate")
            elif lost and (self.lost_ns is None or t_ns - self.lost_ns > int(m.tag_loss_hold_s * NS) or not self._coast_usable(est)):
                held = "" if self.lost_ns is None else f" (held {(t_ns - self.lost_ns) / NS:.1f} s)"
                if self.lost_ns is None and m.tag_loss_hold_s > 0.0:  # no coast to hold on: hold low on the pad's last fix
                    self.lost_ns, self.lost_height_m = t_ns, height
                new = (Phase.ACQUIRE, "tag lost" + held)
            elif lost:
                pass  # holding: no descent decisions on a coasting estimate
            elif self.lost_ns is not None:
                new = (self.phase, f"tag seen again after {(t_ns - self.lost_ns) / NS:.1f} s of holding")
                self.lost_ns = None
            elif self.phase == Phase.TRACK and horizontal_error < m.descent_threshold_m:
                new = (Phase.DESCEND, f"relative error {horizontal_error:.2f} m")
            elif self.phase == Phase.DESCEND and self.committed and t_ns - self.committed_ns > int(m.max_blind_s * NS):
                self.committed = False  # the deck fell away under a coasting estimate: back off until the tag is seen
                new = (Phase.DESCEND, f"no touchdown {m.max_blind_s:g} s into the final descent: backing off")
            elif self.phase == Phase.DESCEND and est.relative_valid and height < 1.0 and horizontal_error > self.scn.touchdown.pad_radius_m:
                new = (Phase.ABORT, f"pad {horizontal_error:.2f} m off at {height:.2f} m")
        elif self.phase == Phase.ABORT and height > self.abort_target_m - 0.5:
            self.retries += 1
            if self.retries > m.max_retries:
                return MissionStatus(self.held, None, "aborted")
            new = (Phase.ACQUIRE, f"retry {self.retries}")
        if new is None and self.phase == Phase.DESCEND and self.committed:
            new = self._waveoff(est, height, climb)
        if new is not None:
            change = self._switch(t_ns, new[0], est, new[1])  # the same phase: a note (hold, wave-off, back-off)

        # control: stage C at the relative rate, stages A-B at the inertial rate
        stage_c = self.phase in (Phase.TRACK, Phase.DESCEND)
        inertial_period_ns = int(NS / self.cfg_control.inertial_rate_hz)
        due = stage_c or self.last_inertial_ns is None or t_ns - self.last_inertial_ns >= inertial_period_ns - NS // 1000
        if not due and change is None:
            return MissionStatus(self.held, None, None)
        if stage_c:
            dt = dt_rel
        else:
            dt = inertial_period_ns / NS if self.last_inertial_ns is None else max(1e-3, (t_ns - self.last_inertial_ns) / NS)
            self.last_inertial_ns = t_ns
        self.note = ""
        self.held = self._control(t_ns, est, height, climb, dt)
        if change is None and self.note:  # a decision inside the phase worth logging (commit to touchdown)
            change = MissionPhase(t_ns, self.phase, self.note)
        return MissionStatus(self.held, change, None)

    def _search_step(self, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """Advance the search spiral ``r = R0 (1 + theta / 2 pi)`` by ``dt``; its offset and velocity."""
        m = self.cfg_mission
        r0 = m.search_radius_m
        growth = r0 / (2 * math.pi)  # dr / dtheta
        rate = (2 * math.pi * r0 / m.search_period_s) / (r0 + growth * self.search_theta)  # constant ground speed
        self.search_theta += rate * dt
        radius = r0 + growth * self.search_theta
        radial = np.array([math.cos(self.search_theta), math.sin(self.search_theta)])
        tangential = np.array([-radial[1], radial[0]])
        return radius * radial, rate * (radius * tangential + growth * radial)

    def _hold_descent(self, est: NavEstimate, height: float, horizontal_error: float) -> bool:
        """Whether to hold the height this tick instead of descending.

        Above the final height: hold while the pad is off-centre (from where the camera looks, see
        :meth:`camera_target_Qp`) by more than a fraction of the camera's half footprint at this
        height (``h tan(vfov/2)``), so the small tag stays in view. At the final height (touchdown
        timing, the paper's future work): commit to touchdown only in a quiescent window: the pad
        that well centred, the lean that holds against the wind within ``touchdown_window_tilt_deg``
        of the deck normal predicted at contact, the pad's vertical speed predicted at contact at
        most ``max_deck_rise_mps`` and at most ``touchdown_max_deck_speed_mps`` in magnitude
        (:meth:`_deck_ahead`), and the closing speed predicted at contact at most
        ``touchdown_waveoff_closing_mps`` (:meth:`_closing_at_contact`); once committed, keep going
        unless :meth:`_waveoff` says otherwise.
        """
        m = self.cfg_mission
        allowed = max(m.descent_footprint_fraction * max(height, 0.0) * self.tan_half_vfov, 0.05)
        if height > m.final_descent_height_m:
            return horizontal_error > min(2 * m.descent_threshold_m, allowed)
        if self.committed:
            return False
        centred = horizontal_error <= max(m.descent_footprint_fraction * min(height, COMMIT_CENTRING_HEIGHT_M) * self.tan_half_vfov, 0.05)
        t_c = self._time_to_contact(height)
        _, deck_climb = self._deck_ahead(est, t_c)  # the pad's vertical velocity predicted at contact
        tilt = self._window_tilt_deg(est, height)
        closing = self._closing_at_contact(est)
        quiet = (
            math.sqrt(max(float(est.cov_relative[2, 2]), 0.0)) <= m.max_height_std_m  # the height is measured, not coasted
            and deck_climb <= m.max_deck_rise_mps
            and abs(deck_climb) <= m.touchdown_max_deck_speed_mps
            and closing <= m.touchdown_waveoff_closing_mps
            and tilt <= m.touchdown_window_tilt_deg
        )
        self.committed = centred and (not m.touchdown_timing or quiet)
        if self.committed:
            self.committed_ns = est.stamp_ns
            self.note = (
                f"committed at {height:.2f} m: deck climb {deck_climb:+.2f} m/s at contact in {t_c:.1f} s, "
                f"closing {closing:.2f} m/s, lean {tilt:.1f} deg off the deck"
            )
        return not self.committed

    def _waveoff(self, est: NavEstimate, height: float, climb: float) -> tuple[Phase, str] | None:
        """Wave off a committed descent, above ``WAVEOFF_MIN_HEIGHT_M``, that would meet the deck outside the limits:
        closing on the deck faster than ``touchdown_waveoff_closing_mps``, the deck
        predicted to move faster than ``touchdown_max_deck_speed_mps`` at contact, or a lean against the wind more than
        ``WAVEOFF_MARGIN_DEG`` beyond the window's tilt from the predicted deck normal. It climbs back
        ``waveoff_climb_m`` above the final height and waits for the next window."""
        m = self.cfg_mission
        if not m.touchdown_timing or height <= WAVEOFF_MIN_HEIGHT_M:
            return None
        tilt = self._window_tilt_deg(est, height)
        _, deck_climb = self._deck_ahead(est, self._time_to_contact(height))
        closing = -climb
        if (
            closing <= m.touchdown_waveoff_closing_mps
            and tilt <= m.touchdown_window_tilt_deg + WAVEOFF_MARGIN_DEG
            and abs(deck_climb) <= m.touchdown_max_deck_speed_mps
        ):
            return None
        self.committed = False
        self.waveoffs += 1
        self.height_d_m = m.final_descent_height_m + m.waveoff_climb_m
        return (
            Phase.DESCEND,
            f"wave-off {self.waveoffs} at {height:.2f} m: closing {closing:.2f} m/s, deck {deck_climb:+.2f} m/s at contact, "
            f"lean {tilt:.1f} deg off the deck",
        )

    def _control(self, t_ns: int, est: NavEstimate, height: float, climb: float, dt: float) -> AttitudeCommand:
        m, psi = self.cfg_mission, est.yaw_rad
        climb_d = 0.0
        low_backoff = False  # climb away from the deck on the vehicle's own vertical velocity (the coasting height is unsure)
        if self.phase == Phase.RENDEZVOUS:
            if self.last_plan_ns is None or t_ns - self.last_plan_ns >= int(REPLAN_PERIOD_S * NS):
                plan = plan_intercept(est.p_E_Q, est.p_E_S, est.v_E_S, self.cfg_control.approach_speed_mps)
                self.rendezvous.set_course(plan.xi_rad, est.p_E_Q)
                self.last_plan_ns = t_ns
            xi = self.rendezvous.xi_rad
            v_d_E = self.cfg_control.approach_speed_mps * np.array([math.cos(xi), math.sin(xi)])
            u_f = self._feedforward(est, v_d_E, psi)
            u = self.rendezvous.update(est.p_E_Q, est.v_E_Q, psi, u_f, dt)
            self.height_d_m = m.acquisition_altitude_m
            self._update_lean(t_ns, Rbar(psi) @ self.rendezvous.integral_E() + u_f)
        elif self.phase in (Phase.ACQUIRE, Phase.ABORT):
            target, v_target = est.p_E_S[:2].copy(), est.v_E_S[:2].copy()
            if self._pad_fix_fresh(t_ns):  # the ship estimate corrected by where the tag last put the pad
                target += self.pad_offset_E
            target -= Rbar(psi).T @ self.camera_target_Qp(height)  # stand off so that the camera looks at it
            in_phase_s = (t_ns - self.phase_start_ns) / NS
            holding_low = self.phase == Phase.ACQUIRE and self.low_hold_until_ns is not None and t_ns < self.low_hold_until_ns
            if self.phase == Phase.ACQUIRE and self.low_hold_until_ns is not None and not holding_low:
                self.low_hold_until_ns = None  # not seen again while holding low: search at the acquisition altitude
                self.height_d_m = m.acquisition_altitude_m
                self.phase_start_ns = t_ns  # the search starts after its delay from here
                in_phase_s = 0.0
            if self.phase == Phase.ACQUIRE and not holding_low and in_phase_s > SEARCH_DELAY_S and m.search_radius_m > 0:
                offset, v_offset = self._search_step(dt)
                target += offset
                v_target += v_offset
            if self.phase == Phase.ABORT:
                self.height_d_m = self.abort_target_m
            u_f = self._feedforward(est, v_target, psi)
            u = self.inertial.update(target - est.p_E_Q[:2], v_target - est.v_E_Q[:2], psi, u_f, dt)
            self._update_lean(t_ns, Rbar(psi) @ self.inertial.pid.integral + u_f)
        else:  # stage C: relative control in BFI (paper eqs. 25-26)
            u_f = self._feedforward(est, est.v_E_S[:2], psi)
            target_Qp = np.zeros(3)
            target_Qp[:2] = self._aim_Qp(height)
            p_err = est.p_Qp_M - target_Qp
            if self.cfg_control.relative_feedback_frame == "bfi":
                u = self.relative.update(p_err, est.v_Qp_M, u_f, dt)
                self._update_lean(t_ns, self.relative.pid.integral + u_f)
            else:  # ablation: tag error rotated into E with the believed yaw, damping from the inertial filters
                e_E = Rbar(psi).T @ p_err[:2]
                u = self.relative_inertial.update(e_E, est.v_E_S[:2] - est.v_E_Q[:2], psi, u_f, dt)
                self._update_lean(t_ns, Rbar(psi) @ self.relative_inertial.pid.integral + u_f)
            horizontal_error = float(np.hypot(*p_err[:2]))
            if self.lost_ns is not None:  # tag lost: hold on the coasting estimate, climbing a little to see more
                ceiling = min(self.lost_height_m + m.hold_climb_m, m.acquisition_altitude_m)
                if self.height_d_m < ceiling:
                    self.height_d_m = min(ceiling, self.height_d_m + HOLD_CLIMB_RATE_MPS * dt)
                    climb_d = HOLD_CLIMB_RATE_MPS
            elif (
                self.phase == Phase.DESCEND
                and not self.committed
                and math.sqrt(max(est.cov_relative[2, 2], 0.0))
                > m.max_height_std_m * (LOW_HEIGHT_STD_FRACTION if height < 2.0 * m.final_descent_height_m else 1.0)
            ):
                # tag lost low over a heaving deck: back off upwards until it is seen again
                self.height_d_m = max(self.height_d_m, height) + HOLD_CLIMB_RATE_MPS * dt
                climb_d = HOLD_CLIMB_RATE_MPS
                low_backoff = height < 2.0 * m.final_descent_height_m
            elif self.phase == Phase.DESCEND and not self._hold_descent(est, height, horizontal_error):
                rate = m.final_descent_rate_mps if self.committed else m.descent_rate_mps
                # committed: descend at the rate relative to the deck, no height error to wind up
                self.height_d_m = height if self.committed else self.height_d_m - rate * dt
                climb_d = -rate
        if (
            self.phase in (Phase.TRACK, Phase.DESCEND)
            and not self.committed
            and m.track_max_lean_deviation_deg < 90.0
            and height > LEAN_LIMIT_MIN_HEIGHT_M
        ):
            # the camera turns with the body: keep the manoeuvre's tilt small about the wind's lean (high up, where a
            # drift costs less of the view than a tilt does)
            limit = GRAVITY_MPS2 * math.tan(math.radians(m.track_max_lean_deviation_deg))
            u = self.hold_slow_Qp + saturate_norm(u - self.hold_slow_Qp, limit)
        u = saturate_norm(u, self.cfg_control.max_horizontal_accel_mps2)
        a_z = self.altitude.update(height, climb, self.height_d_m, climb_d, dt)
        if self.lost_ns is not None and height < 2.0 * m.final_descent_height_m:
            low_backoff = True  # the tag lost near the deck: holding on the coast is not safe, climb
        # reverted to B after a loss below the low hold's least height (the heaving deck's reach): climb away on the
        # vehicle's own vertical velocity to the low hold's height (the GPS height does not see the deck's heave), the
        # thrust squared up to the deck meanwhile
        climbing_away = (
            self.phase == Phase.ACQUIRE
            and self.low_hold_until_ns is not None
            and self.lost_height_m < 2.0 * m.final_descent_height_m + m.hold_climb_m
            and height < self.height_d_m
        )
        if low_backoff or climbing_away:
            a_z = LOW_BACKOFF_GAIN * (LOW_BACKOFF_CLIMB_MPS - float(est.v_E_Q[2]))
        # uncommitted this low, in any phase near the deck (the deck came up to it, or a loss reverted to B down here)
        low = climbing_away or (self.phase != Phase.RENDEZVOUS and height < LOW_CONE_FRACTION * m.final_descent_height_m)
        if (self.committed and height <= m.touchdown_flare_height_m) or low:  # the feet meet a tilting deck: square up to it
            deck_tan, _ = self._deck_ahead(est, self._time_to_contact(height))
            u = self._deck_cone(u, a_z, deck_tan)
        roll, pitch, thrust = invert_command(u, a_z, self.mass, self.max_tilt)
        return AttitudeCommand(t_ns, roll, pitch, self._yaw_rate(), thrust)

    # -- heading -------------------------------------------------------------------------
    def _follow_yaw(self, est: NavEstimate) -> None:
        """Carry the states held in Qp (the stage-C integrator, the lean predictors) through the yaw change since the
        last tick, so that they stay fixed in E: a vector fixed in E turns by ``-dpsi`` in Qp."""
        if self.psi_ns is not None:
            dpsi = math.remainder(est.yaw_rad - self.psi_last, math.tau)
            if dpsi != 0.0:
                R = Rbar(dpsi)
                self.hold_slow_Qp = R @ self.hold_slow_Qp
                self.hold_fast_Qp = R @ self.hold_fast_Qp
                self.relative.pid.seed(R @ self.relative.pid.integral)
        self.psi_ns, self.psi_last = est.stamp_ns, est.yaw_rad

    def _yaw_rate(self) -> float:
        """The yaw rate that turns the predicted lean onto the body's y axis, the camera's wide (60 deg) axis, outside
        the rendezvous and the committed descent while that lean exceeds ``yaw_to_wind_min_lean_deg``; else 0."""
        m = self.cfg_mission
        if m.yaw_to_wind_min_lean_deg >= 90.0 or self.phase == Phase.RENDEZVOUS or self.committed:
            return 0.0
        hold = self.hold_slow_Qp
        if math.degrees(math.atan(float(np.hypot(*hold)) / GRAVITY_MPS2)) <= m.yaw_to_wind_min_lean_deg:
            return 0.0
        beta = math.atan2(float(hold[1]), float(hold[0]))  # the lean's direction in Qp; wanted: +-90 deg
        error = math.remainder(beta - math.pi / 2.0, math.pi)  # turning by +dpsi turns it by -dpsi
        limit = math.radians(m.yaw_to_wind_rate_dps)
        return max(-limit, min(limit, YAW_GAIN * error))
