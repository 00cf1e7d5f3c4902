"""Closed loop in sea state 4 with 10 m/s of gusty wind: the ekf lands near the pad centre, gently and square."""

from __future__ import annotations

import pytest

from shipnav.io.scenario import load_scenario
from shipnav.sim.runner import run_mission


@pytest.mark.slow
def test_ekf_lands_in_rough_near_the_centre_within_the_limits():
    """`rough` seed 3 lands within 0.2 m of the pad centre at under 0.7 m/s and inside the tilt limit (at `031040b`,
    before the flare's drift was aimed, it touched down 0.15 m off at 0.75 m/s; other seeds drifted 0.3-1.2 m)."""
    scn = load_scenario("rough")
    result = run_mission(scn, estimator="ekf", seed=3)
    assert result.outcome == "landed"
    c = result.contact
    assert c is not None
    assert c.horizontal_error_m < 0.2
    assert c.vertical_speed_mps < 0.7
    assert c.tilt_deg < scn.touchdown.max_tilt_deg


@pytest.mark.slow
def test_ekf_squares_up_in_time_in_a_head_wind():
    """`wind_ahead` seed 4 (sea state 4, a steady 9 m/s from ahead) lands inside the tilt limit: with the flare from 0.25 m the
    vehicle had a third of a second to give up its 15-20 deg lean and touched down at 15.8 deg, a crash."""
    scn = load_scenario("wind_ahead")
    result = run_mission(scn, estimator="ekf", seed=4)
    assert result.outcome == "landed"
    c = result.contact
    assert c is not None
    assert c.tilt_deg < scn.touchdown.max_tilt_deg
    assert c.vertical_speed_mps < 0.7
