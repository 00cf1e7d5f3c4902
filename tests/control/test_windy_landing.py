"""Closed loop in sea state 4 with 9-10 m/s of wind: the ekf lands near the pad centre, gently and square."""

from __future__ import annotations

import pytest

from shipnav.io.scenario import load_scenario
from shipnav.sim.runner import run_mission
from shipnav.sim.world import Contact


def _landing(name: str, seed: int) -> Contact:
    """The `ekf`'s landing in scenario ``name`` on ``seed``: landed, below 0.7 m/s and inside the scenario's tilt limit."""
    scn = load_scenario(name)
    result = run_mission(scn, estimator="ekf", seed=seed)
    assert result.outcome == "landed"
    c = result.contact
    assert c is not None
    assert c.vertical_speed_mps < 0.7
    assert c.tilt_deg < scn.touchdown.max_tilt_deg
    return c


@pytest.mark.slow
def test_ekf_lands_in_rough_near_the_centre_within_the_limits():
    """`rough` seed 3 lands within 0.2 m of the pad centre at under 0.7 m/s and inside the tilt limit (at `031040b`,
    before the flare's drift was aimed, it touched down 0.15 m off at 0.75 m/s; other seeds drifted 0.3-1.2 m)."""
    assert _landing("rough", 3).horizontal_error_m < 0.2


@pytest.mark.slow
def test_ekf_squares_up_in_time_in_a_head_wind():
    """`wind_ahead` seed 4 (sea state 4, a steady 9 m/s from ahead) lands inside the tilt limit: with the flare from 0.25 m the
    vehicle had a third of a second to give up its 15-20 deg lean and touched down at 15.8 deg, a crash."""
    _landing("wind_ahead", 4)
