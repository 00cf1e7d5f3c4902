"""shipnav compare: metrics against truth with numbers that can fail, missing topics, no-truth logs, the CLI."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from shipnav.cli import main
from shipnav.errors import ConfigError, UsageError
from shipnav.evaluation.compare import compare_logs, missing_topics, run_metrics, touchdown_from_series
from shipnav.evaluation.metrics import nees_band
from shipnav.evaluation.series import load_series
from shipnav.io.mcap_log import LogReader, LogWriter
from shipnav.io.scenario import dump_scenario, load_scenario
from shipnav.records import ImuSample, MissionPhase, NavEstimate, Phase, QuadTruth, SensorBiasTruth, ShipTruth, WindTruth
from shipnav.sim.runner import run_mission


@pytest.fixture(scope="module")
def paper_log(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict]:
    """One paper-scenario mission flown with the ekf (seed 1 lands in ~96 s simulated, ~4 s wall)."""
    path = tmp_path_factory.mktemp("cmp") / "paper_s1.mcap"
    scn = load_scenario("paper")
    with LogWriter(path, scenario_toml=dump_scenario(scn)) as log:
        result = run_mission(scn, estimator="ekf", seed=1, log=log)
    return path, result.summary()


def _copy_without(src: Path, dst: Path, drop: tuple[type, ...]) -> Path:
    with LogReader(src) as r, LogWriter(dst, scenario_toml=r.scenario_toml) as w:
        for rec in r.records():
            if not isinstance(rec, drop):
                w.write(rec)
    return dst


@pytest.mark.slow
def test_touchdown_from_the_log_matches_the_runner(paper_log: tuple[Path, dict], tmp_path: Path) -> None:
    """The log holds the truth at the contact instant: the same figures as the runner's, from the same function."""
    path, summary = paper_log
    assert summary["landed"]
    td = touchdown_from_series(load_series(path))
    assert td["contact"] and td["t_s"] == summary["touchdown"]["t_s"]
    for key in ("horizontal_error_m", "vertical_speed_mps", "tilt_deg"):
        assert td[key] == pytest.approx(summary["touchdown"][key], abs=1e-9), key
    # a log without the contact instant: rebuilt from the last truth samples
    old = tmp_path / "no_contact.mcap"
    with LogReader(path) as r, LogWriter(old, scenario_toml=r.scenario_toml) as w:
        for rec in r.records():
            if not (isinstance(rec, MissionPhase) and rec.phase is Phase.TOUCHDOWN):
                w.write(rec)
    rebuilt = touchdown_from_series(load_series(old))
    assert rebuilt["contact"]
    assert rebuilt["horizontal_error_m"] == pytest.approx(summary["touchdown"]["horizontal_error_m"], abs=1e-6)
    # one truth period (20 ms) before contact: the approach speed, within 10%
    assert rebuilt["vertical_speed_mps"] == pytest.approx(summary["touchdown"]["vertical_speed_mps"], rel=0.1)
    assert rebuilt["tilt_deg"] == pytest.approx(summary["touchdown"]["tilt_deg"], abs=0.5)


@pytest.mark.slow
def test_run_metrics_on_the_logged_estimates_agree_with_the_runner(paper_log: tuple[Path, dict]) -> None:
    """The closed loop's own per-phase RMS (from truth at each tick) and compare's (interpolated truth) agree."""
    path, summary = paper_log
    series = load_series(path)
    from shipnav.evaluation.compare import _read_biases

    metrics, arrays = run_metrics(series, series.nav, _read_biases(path))
    for phase in ("track", "descend"):
        ours = metrics["phases"][phase]["relative_horizontal_m"]
        runner = summary["rms"][phase]["relative_estimate_m"]
        assert ours == pytest.approx(runner, rel=0.15, abs=0.01)
        assert metrics["phases"][phase]["gps_relative_horizontal_m"] == pytest.approx(summary["rms"][phase]["relative_gps_m"], rel=0.1)
    # the ekf does not estimate the heading bias: its error is the true bias (20 deg, Gauss-Markov about it)
    assert 14.0 < metrics["overall"]["heading_bias_deg"] < 26.0
    # its quadrotor position follows the biased GPS: metres, not centimetres
    assert 1.0 < metrics["overall"]["quad_horizontal_m"] < 8.0
    # the relative estimate is two orders of magnitude better than GPS-only in stage C
    assert metrics["overall"]["stage_c_relative_horizontal_m"] < 0.02 * metrics["phases"]["track"]["gps_relative_horizontal_m"] + 0.1
    n = metrics["nees"]["relative_position"]
    assert n["n"] == int(np.sum(arrays["valid"])) and n["dof"] == 3
    assert n["band"] == pytest.approx(list(nees_band(3, n["n"])))
    assert 0.0 < n["fraction_in_sample_band"] <= 1.0 and n["mean"] > 0.0
    # the samples (at the estimator's 20 Hz) are correlated: fewer effective ones, a wider band around 3
    assert 1.0 <= n["n_eff"] < 0.5 * n["n"]
    assert n["band_effective"] == pytest.approx(list(nees_band(3, n["n_eff"])))
    assert n["band_effective"][0] < n["band"][0] < 3.0 < n["band"][1] < n["band_effective"][1]
    assert n["in_effective_band"] == (n["band_effective"][0] <= n["mean"] <= n["band_effective"][1])


@pytest.mark.slow
def test_run_metrics_sees_a_known_error(paper_log: tuple[Path, dict]) -> None:
    """Shift every relative estimate by (0.3, 0.4, 0) m: the horizontal RMS becomes ~0.5 m, NEES explodes."""
    import dataclasses

    path, _ = paper_log
    series = load_series(path)
    shifted = [dataclasses.replace(e, p_Qp_M=e.p_Qp_M + np.array([0.3, 0.4, 0.0])) for e in series.nav]
    base, _ = run_metrics(series, series.nav)
    moved, _ = run_metrics(series, shifted)
    assert moved["overall"]["stage_c_relative_horizontal_m"] == pytest.approx(
        0.5, abs=base["overall"]["stage_c_relative_horizontal_m"] + 0.01
    )
    assert moved["nees"]["relative_position"]["mean"] > 10.0 * base["nees"]["relative_position"]["mean"]
    assert moved["unavailable"]["biases"].startswith("no /truth/biases")  # no bias truth passed


@pytest.mark.slow
def test_compare_missing_topic_names_topic_and_estimator_and_goes_on(paper_log: tuple[Path, dict], tmp_path: Path) -> None:
    path, _ = paper_log
    no_imu = _copy_without(path, tmp_path / "no_imu.mcap", (ImuSample,))
    result = compare_logs([no_imu, path], ["ekf"], tmp_path / "out", plots=True)
    assert len(result.errors) == 1
    assert "no_imu.mcap" in result.errors[0] and "ekf" in result.errors[0] and "/imu/data" in result.errors[0]
    logs = result.metrics["logs"]
    assert logs[0]["runs"]["ekf"]["status"] == "error" and logs[1]["runs"]["ekf"]["status"] == "ok"
    summary = result.metrics["summary"]["ekf"]
    assert summary["runs_ok"] == 1
    # the offline ekf over the same measurements gives the closed loop's relative accuracy
    assert summary["overall"]["stage_c_relative_horizontal_m"]["pooled"] < 0.2
    pooled, own = summary["nees"]["relative_position"], logs[1]["runs"]["ekf"]["nees"]["relative_position"]
    assert pooled["n_eff"] == pytest.approx(own["n_eff"]) and pooled["runs_in_effective_band"] == int(own["in_effective_band"])
    for name in (
        "metrics.json",
        "metrics.md",
        "compare_relative_error.png",
        "compare_heading_bias.png",
        "compare_nees.png",
        "compare_error_cdf.png",
    ):
        assert (tmp_path / "out" / name).stat().st_size > 0
    data = json.loads((tmp_path / "out" / "metrics.json").read_text())
    assert data["errors"] == result.errors
    table = (tmp_path / "out" / "metrics.md").read_text()
    assert "| ekf | 1 |" in table and f"({int(own['in_effective_band'])}/1)" in table


@pytest.mark.slow
def test_compare_set_overrides_the_recorded_scenario(paper_log: tuple[Path, dict], tmp_path: Path) -> None:
    """--set changes the estimator's settings on the recorded logs (and is recorded); a bad one stops before any work.

    A thirtieth of the relative filter's process noise (0.02 m/s^2, paper 0.6) makes it overconfident: its
    relative-position NEES rises (seed 1: 2.14 -> 6.52; at a twelfth, 0.05, only to 2.58).
    """
    path, _ = paper_log
    key = "estimator.ekf.relative_accel_noise_std_mps2"
    base = compare_logs([path], ["ekf"], tmp_path / "a", plots=False)
    tight = compare_logs([path], ["ekf"], tmp_path / "b", plots=False, overrides=((key, 0.02),))
    summaries = [r.metrics["summary"]["ekf"] for r in (base, tight)]
    nees = [s["nees"]["relative_position"]["mean"] for s in summaries]
    assert nees[1] > 2.0 * nees[0]
    assert tight.metrics["overrides"] == {key: 0.02} and base.metrics["overrides"] == {}
    with pytest.raises(ConfigError, match="must be > 0"):
        compare_logs([path], ["ekf"], tmp_path / "c", overrides=((key, -1.0),))
    assert not (tmp_path / "c").exists()


@pytest.mark.slow
def test_metrics_needing_truth_are_unavailable_not_zero(paper_log: tuple[Path, dict], tmp_path: Path) -> None:
    path, _ = paper_log
    bare = _copy_without(path, tmp_path / "bare.mcap", (QuadTruth, ShipTruth, WindTruth, SensorBiasTruth, NavEstimate))
    result = compare_logs([bare], ["ekf"], tmp_path / "out")
    run = result.metrics["logs"][0]["runs"]["ekf"]
    assert run["status"] == "ok" and run["n_estimates"] > 1000
    assert run["unavailable"].startswith("no truth topics")
    assert run["overall"] == {} and run["phases"] == {}
    assert result.metrics["logs"][0]["facts"]["touchdown"]["contact"] is None
    assert "n/a" in result.table_markdown and "0.000" not in result.table_markdown


def test_missing_topics_and_bad_arguments() -> None:
    assert missing_topics(["/imu/data"], "fgo") == []
    assert missing_topics(["/gps/fix"], "ekf") == ["/imu/data (imu)"]
    assert missing_topics(["/mavros/imu"], "ekf", {"imu": "/mavros/imu"}) == []
    with pytest.raises(UsageError, match="at least one log"):
        compare_logs([], ["ekf"], "/tmp/unused")
    with pytest.raises(UsageError, match="workers"):
        compare_logs(["x.mcap"], ["ekf"], "/tmp/unused", workers=0)


@pytest.mark.slow
def test_cli_compare_and_its_refusals(paper_log: tuple[Path, dict], tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path, _ = paper_log
    assert main(["compare", str(path), "--estimators", "nope", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "unknown estimator 'nope'" in err
    assert main(["compare", str(tmp_path / "missing.mcap"), "-e", "ekf", "--out", str(tmp_path / "o")]) == 2
    assert "missing.mcap: no such log" in capsys.readouterr().err
    assert main(["compare", str(path), "-e", "ekf", "--out", str(tmp_path / "o"), "--no-plots", "--workers", "1"]) == 0
    out = capsys.readouterr().out
    assert "| ekf | 1 |" in out and "1 of 1 runs" in out
    assert not math.isnan(json.loads((tmp_path / "o" / "metrics.json").read_text())["wall_s"])
