"""The controllers' wind feed-forward: its sign, the confidence gate, the switch, the integrator hand-over."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from shipnav.config import Scenario
from shipnav.control.mission import Mission
from shipnav.control.position import drag_feedforward
from shipnav.frames import Rbar
from shipnav.records import NavEstimate, Phase

NS = 1_000_000_000


def _nav(t_s: float, wind=(5.0, 0.0, 0.0), wind_std=0.3, *, yaw=0.0, v_s=(0.0, 0.0, 0.0)) -> NavEstimate:
    return NavEstimate(
        stamp_ns=int(t_s * NS),
        p_E_Q=np.array([0.0, 0.0, 10.0]),
        v_E_Q=np.zeros(3),
        yaw_rad=yaw,
        p_E_S=np.array([5.0, 0.0, 0.0]),
        v_E_S=np.array(v_s, float),
        p_Qp_M=np.zeros(3),
        v_Qp_M=np.zeros(3),
        relative_valid=False,
        wind_E_mps=np.array(wind, float),
        cov_wind=np.eye(3) * wind_std**2,
    )


def _mission(**control) -> Mission:
    scn = Scenario()
    if control:
        scn = dataclasses.replace(scn, control=dataclasses.replace(scn.control, **control))
    return Mission(scn)


def test_hovering_in_a_wind_feeds_forward_against_the_drag():
    """Air moving east at 5 m/s past a vehicle held still: the drag pushes it east, so the feed-forward accelerates
    it west, mu v^2 / m = 0.04 * 25 / 1.5."""
    m = _mission()
    u_f = m._feedforward(_nav(0.0), np.zeros(2), 0.0)
    assert u_f[0] == pytest.approx(-0.04 * 25.0 / 1.5)
    assert u_f[1] == pytest.approx(0.0)


def test_feedforward_is_in_the_yawed_frame():
    """Yawed by 90 deg, the westward acceleration is along -y of Qp (x of Qp points north)."""
    m = _mission()
    u_f = m._feedforward(_nav(0.0, yaw=math.pi / 2), np.zeros(2), math.pi / 2)
    assert u_f[1] == pytest.approx(0.04 * 25.0 / 1.5) and abs(u_f[0]) < 1e-12
    assert np.allclose(Rbar(math.pi / 2).T @ u_f, [-0.04 * 25.0 / 1.5, 0.0])


def test_flying_with_the_wind_needs_less_than_the_ground_speed_drag():
    """At the wind's own velocity the airspeed is zero: no drag to feed forward (the old one fed forward 5 m/s)."""
    m = _mission()
    assert np.allclose(m._feedforward(_nav(0.0), np.array([5.0, 0.0]), 0.0), 0.0)
    assert drag_feedforward(np.array([5.0, 0.0]), np.array([0.04, 0.04, 0.08]), 1.5)[0] > 0.6


@pytest.mark.parametrize(("control", "std"), [({"wind_feedforward": False}, 0.3), ({}, 2.0)])
def test_switched_off_or_unsure_the_feedforward_is_the_ground_speed_drag(control, std):
    m = _mission(**control)
    v_d = np.array([0.0, 3.0])
    assert np.allclose(m._feedforward(_nav(0.0, wind_std=std), v_d, 0.0), drag_feedforward(v_d, m.drag, m.mass))


def test_the_integrator_hands_the_wind_over_to_the_feedforward():
    """When the estimate becomes usable, the active integrator gives up the wind's part, so the command does not jump;
    it never gives up more than it holds."""
    m = _mission()
    m.phase = Phase.ACQUIRE
    wind_part = 0.04 * 25.0 / 1.5
    m.inertial.pid.seed(np.array([-0.5, 0.2]))  # it had learnt part of the westward hold
    m._feedforward(_nav(0.0, wind_std=2.0), np.zeros(2), 0.0)  # unsure: nothing changes
    assert np.allclose(m.inertial.pid.integral, [-0.5, 0.2])
    before = m.inertial.pid.integral[0] + 0.0
    u_f = m._feedforward(_nav(0.1), np.zeros(2), 0.0)
    after = m.inertial.pid.integral[0] + u_f[0]
    assert u_f[0] == pytest.approx(-wind_part)
    assert m.inertial.pid.integral[0] == pytest.approx(0.0)  # gave up its -0.5, not the whole -0.667
    assert after == pytest.approx(before - (wind_part - 0.5))
    assert m.inertial.pid.integral[1] == pytest.approx(0.2)


def test_the_wind_is_judged_by_its_std_given_the_heading_where_reported():
    """The ekf's wind: unsure in E (its heading bias unknown), sure given its heading, which the controllers rotate by:
    used. Without the given-heading covariance the same wind is not used."""
    m = _mission()
    unsure_in_E = _nav(1.0, wind_std=3.0)
    assert np.all(m.wind_E(unsure_in_E) == 0.0)
    sure_given_heading = dataclasses.replace(unsure_in_E, cov_wind_given_heading=np.eye(3) * 0.3**2)
    np.testing.assert_allclose(m.wind_E(sure_given_heading), [5.0, 0.0])
