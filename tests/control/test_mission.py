import dataclasses
import math

import numpy as np
import pytest

from shipnav.config import Scenario
from shipnav.control.mission import Mission
from shipnav.frames import GRAVITY_MPS2, Rbar
from shipnav.records import NavEstimate, Phase

NS = 1_000_000_000


def nav(t_s, *, p_q=(0, 0, 10), p_s=(100, 0, 0), v_s=(0, 2, 0), rel=None, yaw=0.3):
    valid = rel is not None
    return NavEstimate(
        stamp_ns=int(t_s * NS),
        p_E_Q=np.array(p_q, float),
        v_E_Q=np.zeros(3),
        yaw_rad=yaw,
        p_E_S=np.array(p_s, float),
        v_E_S=np.array(v_s, float),
        p_Qp_M=np.array(rel if valid else (0, 0, 0), float),
        v_Qp_M=np.zeros(3),
        relative_valid=valid,
    )


def run(mission, navs):
    changes = []
    for n in navs:
        status = mission.update(n.stamp_ns, n)
        if status.phase_change is not None:
            changes.append(status.phase_change.phase)
    return changes


def _scenario(**mission):
    scn = Scenario()
    return dataclasses.replace(scn, mission=dataclasses.replace(scn.mission, **mission))


def test_switching_sequence_rendezvous_acquire_track_descend():
    m = Mission(_scenario(lean_compensation=False))
    seq = [nav(0.05 * k) for k in range(20)]  # far: rendezvous
    seq += [nav(1 + 0.05 * k, p_q=(95, 0, 10)) for k in range(20)]  # within switch radius: acquire
    seq += [nav(2 + 0.05 * k, p_q=(95, 0, 10), rel=(1.0, 0.5, -10)) for k in range(10)]  # tag: track
    seq += [nav(3 + 0.05 * k, p_q=(95, 0, 10), rel=(0.1, 0.1, -10)) for k in range(10)]  # close: descend
    hold = m.cfg_mission.tag_loss_hold_s
    seq += [nav(4 + 0.05 * k, p_q=(95, 0, 10)) for k in range(int((hold + 0.5) / 0.05))]  # tag lost: hold, then acquire
    assert run(m, seq) == [Phase.RENDEZVOUS, Phase.ACQUIRE, Phase.TRACK, Phase.DESCEND, Phase.DESCEND, Phase.ACQUIRE]


def test_integrator_seeding_rotates_into_bfi_and_back():
    m = Mission(_scenario(lean_compensation=False, tag_loss_hold_s=0.0))  # the seeded integral alone, straight back to B
    m.phase = Phase.ACQUIRE
    m.started = True
    I_E = np.array([0.4, -0.3])
    m.inertial.pid.seed(I_E)
    yaw = 0.7
    m.update(int(1 * NS), nav(1, p_q=(95, 0, 10), rel=(1.0, 0.0, -10), yaw=yaw))
    assert m.phase == Phase.TRACK
    # seeded I_r = Rbar(psi) I_E, then one integration step of K_i * e * dt on top
    k_i, dt = m.cfg_control.relative_gains[1], 1 / m.cfg_control.relative_rate_hz
    np.testing.assert_allclose(m.relative.pid.integral, Rbar(yaw) @ I_E + k_i * np.array([1.0, 0.0]) * dt, atol=1e-12)
    I_r = m.relative.pid.integral
    m.update(int(2 * NS), nav(2, p_q=(95, 0, 10), yaw=yaw))
    assert m.phase == Phase.ACQUIRE
    k_iE = m.cfg_control.inertial_gains[1]
    e_E = Rbar(yaw).T @ np.array([1.0, 0.0])  # back in B the target is the pad where the tag last put it
    np.testing.assert_allclose(m.inertial.pid.integral, Rbar(yaw).T @ I_r + k_iE * e_E * 0.1, atol=1e-9)


def test_without_seeding_integrators_restart_from_zero():
    scn = _scenario(lean_compensation=False)
    scn = dataclasses.replace(scn, control=dataclasses.replace(scn.control, integrator_seeding=False))
    m = Mission(scn)
    m.phase, m.started = Phase.ACQUIRE, True
    m.inertial.pid.seed(np.array([0.4, -0.3]))
    m.update(NS, nav(1, p_q=(95, 0, 10), rel=(1.0, 0.0, -10)))
    k_i, dt = m.cfg_control.relative_gains[1], 1 / m.cfg_control.relative_rate_hz
    np.testing.assert_allclose(m.relative.pid.integral, k_i * np.array([1.0, 0.0]) * dt)


def test_acquire_timeout_aborts_and_retries_are_capped():
    m = Mission(Scenario())
    m.phase, m.started = Phase.ACQUIRE, True
    timeout = m.cfg_mission.acquire_timeout_s
    finished = None
    t = 0.0
    seen = []
    for _ in range(int(10 * (timeout + 20) * (m.cfg_mission.max_retries + 2))):
        t += 0.1
        climbing = m.phase == Phase.ABORT
        status = m.update(int(t * NS), nav(t, p_q=(95, 0, 30 if climbing else 10)))
        if status.phase_change is not None:
            seen.append(status.phase_change.phase)
        if status.finished:
            finished = status.finished
            break
    assert finished == "aborted"
    assert seen.count(Phase.ABORT) == m.cfg_mission.max_retries + 1


def test_descent_lowers_the_height_setpoint_at_the_descent_rate():
    m = Mission(Scenario())
    m.phase, m.started = Phase.TRACK, True
    m.update(NS, nav(1, rel=(0.05, 0.0, -8.0)))
    assert m.phase == Phase.DESCEND
    h0 = m.height_d_m
    for k in range(1, 21):
        m.update(NS + k * NS // 20, nav(1 + k / 20, rel=(0.05, 0.0, -8.0)))
    assert math.isclose(h0 - m.height_d_m, 20 * m.cfg_mission.descent_rate_mps / 20, rel_tol=1e-6)


def _descending(height_m):
    m = Mission(Scenario())
    m.phase, m.started = Phase.DESCEND, True
    m.height_d_m = height_m
    return m


def _nav_deck(t_s, height_m, deck_climb_mps, rel_xy=(0.0, 0.0)):
    n = nav(t_s, rel=(rel_xy[0], rel_xy[1], -height_m))
    return dataclasses.replace(n, v_Qp_M=np.array([0.0, 0.0, deck_climb_mps]))  # quad vertical speed 0


def test_touchdown_timing_waits_for_the_deck_to_stop_rising_and_the_pad_to_centre_then_commits():
    h = 0.9 * Scenario().mission.final_descent_height_m
    hover = Scenario().quadrotor.mass_kg * GRAVITY_MPS2
    m = _descending(h)
    m.update(NS, _nav_deck(1.0, h, +0.5))
    assert m.height_d_m == h and not m.committed  # deck rising: hold
    m.update(NS + NS // 20, _nav_deck(1.05, h, -0.2, rel_xy=(0.3, 0.0)))
    assert m.height_d_m == h and not m.committed  # deck falling but the pad off-centre: hold
    status = m.update(NS + NS // 10, _nav_deck(1.1, h, -0.2))
    assert m.committed and status.command.thrust_N < hover  # centred, deck falling: commit and descend
    m.update(NS + 3 * NS // 20, _nav_deck(1.15, h - 0.02, +0.6))
    assert m.committed  # once committed, no hold (the deck now rises: the climb-rate loop brakes)


def test_committed_descent_regulates_the_climb_rate_not_a_height_setpoint():
    m = _descending(0.4)
    m.update(NS, _nav_deck(1.0, 0.4, -0.2))
    assert m.committed
    rate = m.cfg_mission.final_descent_rate_mps
    thrust = []
    for k, climb in enumerate((0.0, -rate, -1.2 * rate)):  # quad climb relative to the deck: v_Qp_M.z = -climb (no wave-off)
        n = dataclasses.replace(_nav_deck(1.05 + 0.05 * k, 0.4, 0.0), v_Qp_M=np.array([0.0, 0.0, -climb]))
        thrust.append(m.update(n.stamp_ns, n).command.thrust_N)
        assert m.height_d_m == 0.4  # follows the estimated height: no error to wind up
    hover = Scenario().quadrotor.mass_kg * GRAVITY_MPS2
    assert thrust[0] < hover and abs(thrust[1] - hover) < 0.05 * hover and thrust[2] > hover


def test_descent_holds_while_the_pad_is_off_centre_for_the_footprint():
    m = _descending(3.0)
    half_footprint = 3.0 * m.tan_half_vfov
    off = 0.9 * m.cfg_mission.descent_footprint_fraction * half_footprint
    m.update(NS, _nav_deck(1.0, 3.0, 0.0, rel_xy=(off, 0.0)))
    assert m.height_d_m < 3.0  # inside the allowed offset: descends
    m2 = _descending(3.0)
    m2.update(NS, _nav_deck(1.0, 3.0, 0.0, rel_xy=(min(2 * 0.3, 1.5 * off / 0.9), 0.0)))
    assert m2.height_d_m == 3.0


def test_committed_final_descent_ignores_tag_loss_and_backs_off_if_it_lasts():
    m = _descending(0.45)
    m.update(NS, _nav_deck(1.0, 0.45, -0.2))
    assert m.committed
    cov = np.zeros((6, 6))
    cov[2, 2] = (3 * m.cfg_mission.max_height_std_m) ** 2
    lost = dataclasses.replace(_nav_deck(1.5, 0.3, 0.0), relative_valid=False, cov_relative=cov)
    m.update(NS + NS // 2, lost)
    assert m.phase == Phase.DESCEND  # blind by design: no revert to acquisition
    late = dataclasses.replace(lost, stamp_ns=NS + int((m.cfg_mission.max_blind_s + 0.1) * NS))
    status = m.update(late.stamp_ns, late)
    assert m.phase == Phase.DESCEND and "backing off" in status.phase_change.detail and not m.committed
    h = m.height_d_m
    m.update(late.stamp_ns + NS // 20, dataclasses.replace(late, stamp_ns=late.stamp_ns + NS // 20))
    assert m.height_d_m > h  # climbs while the height is uncertain, to see the tag again


def test_descent_backs_off_upwards_while_the_relative_height_is_uncertain():
    m = _descending(2.0)
    uncertain = _nav_deck(1.0, 2.0, 0.0)
    cov = np.zeros((6, 6))
    cov[2, 2] = (2 * m.cfg_mission.max_height_std_m) ** 2
    m.update(NS, dataclasses.replace(uncertain, cov_relative=cov))
    assert m.height_d_m > 2.0
    certain = _descending(2.0)
    certain.update(NS, uncertain)
    assert certain.height_d_m < 2.0


def test_search_spirals_out_at_a_constant_ground_speed():
    m = Mission(Scenario())
    r0, period = m.cfg_mission.search_radius_m, m.cfg_mission.search_period_s
    speed = 2 * math.pi * r0 / period
    radii, speeds = [], []
    for _ in range(int(3 * period / 0.1)):
        offset, v = m._search_step(0.1)
        radii.append(float(np.hypot(*offset)))
        speeds.append(float(np.hypot(*v)))
    assert radii[0] == pytest.approx(r0, rel=0.05)
    assert np.all(np.diff(radii) > 0)  # always outwards
    assert m.search_theta > 2 * math.pi and radii[-1] > 2 * r0  # more than a turn, past twice the first radius
    np.testing.assert_allclose(speeds, speed, rtol=0.02)  # the radial drift adds < 2%


def test_a_retry_searches_further_out_and_a_sighting_restarts_the_spiral():
    m = Mission(Scenario())
    est = _nav_deck(0.0, 10.0, 0.0)
    m._switch(0, Phase.ACQUIRE, est)
    for _ in range(200):
        m._search_step(0.1)
    searched = m.search_theta
    m._switch(NS, Phase.ABORT, est)
    m._switch(2 * NS, Phase.ACQUIRE, est, "retry 1")
    assert m.search_theta == searched  # not the same circle again
    m._switch(3 * NS, Phase.TRACK, est)
    m._switch(4 * NS, Phase.ACQUIRE, est)
    assert m.search_theta == 0.0


def test_the_pad_is_held_where_the_camera_looks_against_the_lean():
    m = Mission(Scenario())
    m.hold_slow_Qp = np.array([0.0, 2.0])  # wind from +y: the vehicle leans into it, the camera looks towards -y
    h = 10.0
    target = m.camera_target_Qp(h)
    np.testing.assert_allclose(target, [0.0, -h * 2.0 / GRAVITY_MPS2], atol=1e-9)
    assert np.allclose(m.camera_target_Qp(m.cfg_mission.final_descent_height_m), 0.0)  # over the pad for the final descent
    off = Mission(_scenario(lean_compensation=False))
    off.hold_slow_Qp = np.array([0.0, 2.0])
    assert np.allclose(off.camera_target_Qp(h), 0.0)


def test_tag_loss_holds_on_the_coasting_estimate_then_reverts_to_acquisition():
    m = _descending(2.0)
    m.update(NS, _nav_deck(1.0, 2.0, 0.0))
    lost = dataclasses.replace(_nav_deck(1.05, 2.0, 0.0), relative_valid=False)
    status = m.update(lost.stamp_ns, lost)
    assert m.phase == Phase.DESCEND and "holding" in status.phase_change.detail
    t = 1.05
    heights = []
    while t < 1.05 + m.cfg_mission.tag_loss_hold_s - 0.1:
        t += 0.05
        m.update(int(t * NS), dataclasses.replace(lost, stamp_ns=int(t * NS)))
        heights.append(m.height_d_m)
    assert m.phase == Phase.DESCEND  # no climb back to the acquisition altitude while the coast holds
    assert heights[-1] == pytest.approx(2.0 + m.cfg_mission.hold_climb_m) and max(heights) <= 2.0 + m.cfg_mission.hold_climb_m + 1e-9
    seen = m.update(int((t + 0.05) * NS), _nav_deck(t + 0.05, 3.0, 0.0))
    assert m.phase == Phase.DESCEND and "seen again" in seen.phase_change.detail
    m2 = _descending(2.0)
    m2.update(NS, _nav_deck(1.0, 2.0, 0.0))
    m2.update(lost.stamp_ns, lost)
    cov = np.zeros((6, 6))
    cov[0, 0] = (2 * m2.cfg_mission.hold_max_std_m) ** 2
    m2.update(lost.stamp_ns + NS // 20, dataclasses.replace(lost, stamp_ns=lost.stamp_ns + NS // 20, cov_relative=cov))
    assert m2.phase == Phase.ACQUIRE  # the coast is too uncertain to hold on


def test_touchdown_window_waits_for_the_deck_to_tilt_towards_the_lean():
    h = 0.9 * Scenario().mission.final_descent_height_m
    m = _descending(h)
    lean = math.tan(math.radians(m.cfg_mission.touchdown_window_tilt_deg + 3.0))
    m.hold_fast_Qp = np.array([lean * GRAVITY_MPS2, 0.0])  # a gust-scale lean; the slow one (where the camera looks) stays 0
    m.hold_ns = NS
    level = _nav_deck(1.0, h, -0.2, rel_xy=tuple(m.flare_drift_Qp(h)))  # the pad where the flare's drift ends
    m.update(NS, level)
    assert not m.committed  # the wind's lean is too far from a level deck
    tilt = math.radians(6.0)  # the deck rolls towards the lean: normal tilted the same way
    R = np.array([[math.cos(tilt), 0.0, math.sin(tilt)], [0.0, 1.0, 0.0], [-math.sin(tilt), 0.0, math.cos(tilt)]])
    m.hold_fast_Qp = np.array([lean * GRAVITY_MPS2, 0.0])
    m.update(NS + NS // 20, dataclasses.replace(level, stamp_ns=NS + NS // 20, R_Qp_M=R))
    m.hold_fast_Qp = np.array([lean * GRAVITY_MPS2, 0.0])
    m.update(NS + NS // 10, dataclasses.replace(level, stamp_ns=NS + NS // 10, R_Qp_M=R))
    assert m.committed


def test_a_committed_descent_closing_too_fast_is_waved_off():
    h = 0.45
    m = _descending(h)
    m.update(NS, _nav_deck(1.0, h, -0.2))
    assert m.committed
    fast = dataclasses.replace(_nav_deck(1.05, h, 0.0), v_Qp_M=np.array([0.0, 0.0, m.cfg_mission.touchdown_waveoff_closing_mps + 0.2]))
    status = m.update(fast.stamp_ns, fast)
    assert not m.committed and "wave-off" in status.phase_change.detail
    assert m.height_d_m == pytest.approx(m.cfg_mission.final_descent_height_m + m.cfg_mission.waveoff_climb_m)
    low = _descending(0.2)  # this low it is too late to wave off: keep going
    low.update(NS, _nav_deck(1.0, 0.2, -0.2))
    low.update(fast.stamp_ns, dataclasses.replace(fast, p_Qp_M=np.array([0.0, 0.0, -0.2])))
    assert low.committed


def test_flare_holds_the_thrust_within_the_tilt_limit_of_the_deck_normal():
    m = Mission(Scenario())
    limit = m.cfg_mission.touchdown_max_tilt_deg
    deck_tan = np.array([math.tan(math.radians(4.0)), 0.0])
    u = m._deck_cone(np.array([GRAVITY_MPS2 * math.tan(math.radians(20.0)), 0.0]), 0.0, deck_tan)
    assert math.degrees(math.atan2(u[0], GRAVITY_MPS2)) == pytest.approx(4.0 + limit, abs=1e-6)  # lean kept towards the deck's tilt
    small = np.array([0.3, -0.2])
    np.testing.assert_allclose(m._deck_cone(small, 0.0, deck_tan), small)


def test_near_the_deck_a_smaller_height_std_is_enough_to_back_off():
    m = _descending(0.9 * Scenario().mission.final_descent_height_m)
    h = m.height_d_m
    cov = np.zeros((6, 6))
    cov[2, 2] = (0.7 * m.cfg_mission.max_height_std_m) ** 2  # under the limit high up, over it near the deck
    m.update(NS, dataclasses.replace(_nav_deck(1.0, h, 0.5), cov_relative=cov))
    assert m.height_d_m > h and not m.committed
    high = _descending(3.0)
    high.update(NS, dataclasses.replace(_nav_deck(1.0, 3.0, 0.0), cov_relative=cov))
    assert high.height_d_m < 3.0  # descends


def _nav_model(t_s, height_m, v_deck, a_deck, omega=(0.0, 0.0, 0.0), alpha=(0.0, 0.0, 0.0)):
    """A centred pad with the estimator's deck model: the deck's vertical velocity and acceleration, rates in Qp."""
    n = _nav_deck(t_s, height_m, v_deck)
    return dataclasses.replace(
        n, deck_model=True, v_deck_mps=v_deck, a_deck_mps2=a_deck, omega_Qp_M=np.array(omega, float), alpha_Qp_M=np.array(alpha, float)
    )


def test_with_a_deck_model_the_commit_waits_for_the_deck_predicted_at_contact():
    h = 0.9 * Scenario().mission.final_descent_height_m
    m = _descending(h)
    m.update(NS, _nav_model(1.0, h, -0.2, +1.5))  # falling now, but rising 0.3 s later, at contact: wait
    assert not m.committed
    m = _descending(h)
    m.update(NS, _nav_model(1.0, h, -0.2, 0.0))  # falling through the contact: commit
    assert m.committed
    m = _descending(h)
    m.update(NS, _nav_model(1.0, h, -0.2, -1.5))  # falling faster than the deck-speed limit at contact: wait
    assert abs(m._deck_ahead(_nav_model(1.0, h, -0.2, -1.5), m._time_to_contact(h))[1]) > m.cfg_mission.touchdown_max_deck_speed_mps
    assert not m.committed


def test_with_a_deck_model_the_tilt_at_contact_is_predicted_from_the_deck_rates():
    h = 0.9 * Scenario().mission.final_descent_height_m
    m = _descending(h)
    est = _nav_model(1.0, h, -0.2, 0.0, omega=(0.0, 0.5, 0.0))  # rolling at 29 deg/s about y: tilted by contact
    t_c = m._time_to_contact(h)
    tan, _ = m._deck_ahead(est, t_c)
    assert math.degrees(math.atan(tan[0])) == pytest.approx(math.degrees(0.5 * t_c), rel=0.05)
    m.update(NS, est)
    assert not m.committed  # level lean (no wind), the deck predicted 25 deg off at contact: beyond the window
    m = _descending(h)
    m.update(NS, _nav_model(1.0, h, -0.2, 0.0, omega=(0.0, 0.5, 0.0), alpha=(0.0, -1.0 / t_c, 0.0)))  # the roll reverses in time
    assert m.committed


def test_a_committed_descent_is_waved_off_when_the_deck_is_predicted_too_fast_at_contact():
    h = 0.45
    m = _descending(h)
    m.update(NS, _nav_model(1.0, h, -0.2, 0.0))
    assert m.committed
    status = m.update(NS + NS // 20, _nav_model(1.05, h, -0.2, -3.0))  # the deck drops away fast: contact beyond the limit
    assert not m.committed and "wave-off" in status.phase_change.detail


def test_the_pad_is_aimed_downwind_by_the_flares_drift_when_the_lean_exceeds_the_cone():
    """In the flare the thrust gives up the lean beyond touchdown_max_tilt_deg: the vehicle drifts downwind by
    ``g (tan lean - tan cone) t^2 / 2`` over the flare, so the pad is held that far downwind of it; in calm air none."""
    m = _descending(0.5)
    cfg = m.cfg_mission
    m.hold_fast_Qp = np.array([math.tan(math.radians(5.0)) * GRAVITY_MPS2, 0.0])  # inside the cone
    assert np.all(m.flare_drift_Qp(0.5) == 0.0)
    lean = math.radians(20.0)
    m.hold_fast_Qp = np.array([0.0, math.tan(lean) * GRAVITY_MPS2])  # holding against a wind from +y
    t_f = (min(0.5, cfg.touchdown_flare_height_m) - Scenario().touchdown.leg_height_m) / cfg.final_descent_rate_mps
    expected = 0.5 * GRAVITY_MPS2 * (math.tan(lean) - math.tan(math.radians(cfg.touchdown_max_tilt_deg))) * t_f**2
    d = m.flare_drift_Qp(0.5)
    assert d[0] == pytest.approx(0.0, abs=1e-12)
    assert d[1] == pytest.approx(-expected, rel=1e-9)  # the pad downwind (-y) of the vehicle
    m.update(NS, _nav_deck(1.0, 0.5, -0.2, rel_xy=(0.0, 0.0)))
    assert not m.committed  # over the pad itself is off-centre by the drift: no commit
    m.hold_fast_Qp = np.array([0.0, math.tan(lean) * GRAVITY_MPS2])


def test_the_flares_drift_is_aimed_by_the_gust_scale_lean_not_the_steady_one():
    """The flare lasts about 0.4 s and the gusts are correlated over seconds: the lean of the last half second
    (FAST_LEAN_S) predicts the flare's, the steady one (lean_filter_s) does not. A gust beyond the cone in a light
    steady wind aims the drift, a lull in a strong steady wind does not (aiming by the steady lean instead crashed
    `rough` seed 15 and landed 10 of 20 against 12, with `paper` unchanged)."""
    g = GRAVITY_MPS2
    m = _descending(0.5)
    m.hold_slow_Qp = np.array([0.0, math.tan(math.radians(6.0)) * g])  # light steady wind
    m.hold_fast_Qp = np.array([0.0, math.tan(math.radians(16.0)) * g])  # a gust beyond the 11 deg cone
    assert m.flare_drift_Qp(0.5)[1] < -0.01  # the pad held downwind (-y) of the vehicle
    m.hold_slow_Qp, m.hold_fast_Qp = m.hold_fast_Qp, m.hold_slow_Qp  # a strong steady wind, a lull now
    assert np.all(m.flare_drift_Qp(0.5) == 0.0)


def test_yaw_to_wind_turns_the_lean_onto_the_wide_axis_and_carries_the_bfi_states():
    scn = Scenario()
    scn = dataclasses.replace(scn, mission=dataclasses.replace(scn.mission, yaw_to_wind_min_lean_deg=10.0))
    m = Mission(scn)
    m.phase, m.started = Phase.TRACK, True
    g = GRAVITY_MPS2
    m.hold_slow_Qp = np.array([math.tan(math.radians(15.0)) * g, 0.0])  # lean along body x: turn by -+90 deg
    rate = m._yaw_rate()
    assert abs(rate) == pytest.approx(math.radians(scn.mission.yaw_to_wind_rate_dps))
    m.hold_slow_Qp = np.array([0.1, math.tan(math.radians(15.0)) * g])  # nearly along y: a small correcting turn
    assert abs(m._yaw_rate()) < math.radians(scn.mission.yaw_to_wind_rate_dps)
    m.hold_slow_Qp = np.array([math.tan(math.radians(5.0)) * g, 0.0])  # below the threshold: no turn
    assert m._yaw_rate() == 0.0
    m.phase = Phase.RENDEZVOUS
    m.hold_slow_Qp = np.array([math.tan(math.radians(15.0)) * g, 0.0])
    assert m._yaw_rate() == 0.0
    assert Mission(Scenario())._yaw_rate() == 0.0  # off by default
    # a turn keeps the integrator and the lean fixed in E
    m.phase = Phase.TRACK
    n0 = dataclasses.replace(nav(1.0), yaw_rad=0.0)
    m._follow_yaw(n0)
    m.relative.pid.seed(np.array([1.0, 0.0]))
    m._follow_yaw(dataclasses.replace(n0, stamp_ns=2 * NS, yaw_rad=math.pi / 2))  # turned left by 90 deg
    assert m.relative.pid.integral == pytest.approx(np.array([0.0, -1.0]), abs=1e-12)
    assert m.hold_slow_Qp == pytest.approx(np.array([0.0, -math.tan(math.radians(15.0)) * g]), abs=1e-12)


def test_low_over_the_deck_in_acquisition_the_thrust_squares_up_to_the_deck():
    """A tag lost low reverts to B near the deck: the thrust is held within the flare's cone there too, not only in
    the descent (a deck that rises to the vehicle meets its feet square)."""
    m = Mission(Scenario())
    m.phase, m.started = Phase.ACQUIRE, True
    m.phase_start_ns = NS
    m.hold_ns = NS
    low = nav(1.0, p_q=(100.0, 0.0, 0.1), p_s=(110.0, 0.0, 0.0), v_s=(0.0, 0.0, 0.0), yaw=0.0)  # 0.1 m over the deck, 10 m off
    cmd = m.update(NS, low).command
    tilt = math.degrees(math.acos(math.cos(cmd.roll_rad) * math.cos(cmd.pitch_rad)))
    assert tilt <= m.cfg_mission.touchdown_max_tilt_deg + 0.5
    high = Mission(Scenario())
    high.phase, high.started, high.phase_start_ns = Phase.ACQUIRE, True, NS
    cmd = high.update(NS, nav(1.0, p_q=(100.0, 0.0, 3.0), p_s=(110.0, 0.0, 0.0), v_s=(0.0, 0.0, 0.0), yaw=0.0)).command
    assert math.degrees(math.acos(math.cos(cmd.roll_rad) * math.cos(cmd.pitch_rad))) > high.cfg_mission.touchdown_max_tilt_deg + 3.0


def test_a_tag_lost_near_the_deck_climbs_away_on_the_vehicles_own_vertical_velocity_in_acquisition():
    """Reverted to B after a loss near the deck (below the low hold's least height, within the heaving deck's reach),
    the vehicle climbs at 2 m/s on its own vertical velocity to the low hold's height, whatever the GPS height says; a
    loss high up does not."""
    hover = Scenario().quadrotor.mass_kg * GRAVITY_MPS2
    thrusts = []
    for h in (1.2, 5.0):
        m = _descending(h)
        m.update(NS, dataclasses.replace(_nav_deck(1.0, h, 0.0), p_E_Q=np.array([0.0, 0.0, h]), p_E_S=np.zeros(3)))
        lost = nav(1.05, p_q=(0.0, 0.0, h), p_s=(0.0, 0.0, 0.0), v_s=(0.0, 0.0, 0.0))
        cov = np.zeros((6, 6))
        cov[0, 0] = (2 * m.cfg_mission.hold_max_std_m) ** 2  # the coast too uncertain to hold on
        lost = dataclasses.replace(lost, cov_relative=cov)
        m.update(lost.stamp_ns, lost)
        assert m.phase == Phase.ACQUIRE
        # the GPS height says the vehicle is already at the hold height: only the own-velocity climb pushes on
        at = dataclasses.replace(lost, stamp_ns=lost.stamp_ns + NS // 10, p_E_Q=np.array([0.0, 0.0, m.height_d_m - 0.05]))
        thrusts.append(m.update(at.stamp_ns, at).command.thrust_N)
    assert thrusts[0] > 1.4 * hover  # near the deck: about 3 (1/s) x 2 m/s of climb acceleration
    assert thrusts[1] < 1.2 * hover
