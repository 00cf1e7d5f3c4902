import dataclasses
import math

import numpy as np

from shipnav.config import Scenario
from shipnav.control.mission import Mission
from shipnav.frames import Rbar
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


def test_switching_sequence_rendezvous_acquire_track_descend():
    m = Mission(Scenario())
    seq = [nav(0.05 * k) for k in range(20)]  # far: rendezvous
    seq += [nav(1 + 0.05 * k, p_q=(95, 0, 10)) for k in range(20)]  # within switch radius: acquire
    seq += [nav(2 + 0.05 * k, p_q=(95, 0, 10), rel=(1.0, 0.5, -10)) for k in range(10)]  # tag: track
    seq += [nav(3 + 0.05 * k, p_q=(95, 0, 10), rel=(0.1, 0.1, -10)) for k in range(10)]  # close: descend
    seq += [nav(4 + 0.05 * k, p_q=(95, 0, 10)) for k in range(10)]  # tag lost: back to acquire
    assert run(m, seq) == [Phase.RENDEZVOUS, Phase.ACQUIRE, Phase.TRACK, Phase.DESCEND, Phase.ACQUIRE]


def test_integrator_seeding_rotates_into_bfi_and_back():
    m = Mission(Scenario())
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
    e_E = np.array([100 - 95, 0.0])
    np.testing.assert_allclose(m.inertial.pid.integral, Rbar(yaw).T @ I_r + k_iE * e_E * 0.1, atol=1e-9)


def test_without_seeding_integrators_restart_from_zero():
    scn = Scenario()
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
