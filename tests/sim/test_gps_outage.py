"""Closed loop through a 30 s GPS outage: the barometer holds the height (slow: whole missions)."""

from __future__ import annotations

import pytest

from shipnav.io.scenario import load_scenario
from shipnav.sim.runner import run_mission


@pytest.mark.slow
@pytest.mark.parametrize("estimator", ["ekf", "fgo"])
def test_gps_outage_lands_on_the_barometer(estimator: str) -> None:
    # seed 1 met the sea at 40 s with ekf before the barometer; seed 2 at 45 s with fgo
    seed = 1 if estimator == "ekf" else 2
    s = run_mission(load_scenario("gps_outage"), estimator=estimator, seed=seed).summary()
    assert s["outcome"] == "landed", s["outcome"]
    assert s["rms"]["rendezvous"]["height_m"] < 2.5  # the GPS biases of both receivers; 5-10 m without the barometer
