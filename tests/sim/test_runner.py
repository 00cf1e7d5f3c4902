"""Closed-loop mission: a few seeds as tests (the campaigns are in analysis/landing_campaign.py)."""

import dataclasses
import json

import pytest

from shipnav.cli import main
from shipnav.io.mcap_log import LogReader
from shipnav.io.scenario import load_scenario
from shipnav.records import MissionPhase, NavEstimate
from shipnav.sim.runner import run_mission

SUMMARY_KEYS = {"scenario", "seed", "estimator", "outcome", "landed", "touchdown", "phases", "rms", "sim_time_s", "wall_time_s"}


@pytest.mark.slow
def test_truth_oracle_lands_on_the_moving_deck():
    result = run_mission(load_scenario("paper"), estimator="truth", seed=0)
    s = result.summary()
    assert s["outcome"] == "landed", s["phases"]
    assert s["touchdown"]["horizontal_error_m"] < 1.0 and s["touchdown"]["vertical_speed_mps"] < 1.0
    assert [p["name"] for p in s["phases"]][:3] == ["rendezvous", "acquire", "track"]
    assert s["phases"][-1]["name"] == "touchdown"


@pytest.mark.slow
def test_ekf_mission_summary_and_bfi_beats_gps():
    s = run_mission(load_scenario("paper"), estimator="ekf", seed=1).summary()
    assert set(s) >= SUMMARY_KEYS
    # ekf lands every seed of the paper scenario in the campaigns (docs/results.md); seed 1: 0.04 m from the centre
    assert s["outcome"] == "landed", s["phases"]
    assert s["touchdown"]["horizontal_error_m"] < 0.3 and s["touchdown"]["surface"] == "deck"
    track = s["rms"]["track"]
    # the paper's point: the tag-based BFI estimate is centimetres-to-decimetres, GPS-only is metres
    assert track["relative_estimate_m"] < 0.5 < 2.0 < track["relative_gps_m"]
    # the closed loop's own consistency figure: the relative NEES inside [0.5, 2] x its 3 dof
    rel = s["nees"]["relative_position"]
    assert rel["n"] > 100 and 1.5 <= rel["mean"] <= 6.0, rel


@pytest.mark.slow
def test_runs_are_a_function_of_scenario_seed_and_estimator():
    scn = load_scenario("paper")
    scn = dataclasses.replace(scn, scenario=dataclasses.replace(scn.scenario, duration_s=30.0))
    a, b = (run_mission(scn, estimator="ekf", seed=3).summary() for _ in range(2))
    c = run_mission(scn, estimator="ekf", seed=4).summary()
    assert a["rms"] == b["rms"] and a["phases"] == b["phases"]
    assert a["rms"] != c["rms"]


@pytest.mark.slow
def test_simulate_cli_writes_log_and_summary(tmp_path, capsys):
    log, summary = tmp_path / "run.mcap", tmp_path / "run.json"
    assert main(["simulate", "--duration", "20", "-o", str(log), "--summary", str(summary)]) == 0
    data = json.loads(summary.read_text())
    assert set(data) >= SUMMARY_KEYS and data["estimator"] == "ekf" and data["seed"] == 0 and data["outcome"] == "timeout"
    with LogReader(log) as reader:
        kinds = {type(r) for r in reader.records()}
    assert NavEstimate in kinds and MissionPhase in kinds
    assert "TIMEOUT" in capsys.readouterr().out
    # an existing output is refused without --force
    assert main(["simulate", "--duration", "5", "-o", str(log), "--summary", str(summary)]) == 2


@pytest.mark.parametrize(("args", "message"), [
    (["--estimator", "kalman"], "unknown estimator 'kalman'; known: .*ekf.*truth"),
    (["--scenario", "atlantis"], "unknown scenario 'atlantis'; known: .*paper"),
])  # fmt: skip
def test_simulate_refuses_unknown_names(tmp_path, capsys, args, message):
    assert main(["simulate", *args, "-o", str(tmp_path / "x.mcap")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    import re

    assert re.search(message, err)
    assert not (tmp_path / "x.mcap").exists()
