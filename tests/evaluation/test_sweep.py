"""Sweeps: parsing and refusing bad input, overrides through the config's range checks,
results.jsonl written as runs finish, resume after a kill, errors recorded, summary
numbers, process pool and Dask giving the same records as in-process runs.

Missions are shortened (``scenario.duration_s`` 5-20 s) so each ends by timeout in well
under a second; the mechanics, not the landing, are what is tested here.
"""

from __future__ import annotations

import json
import math
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from shipnav.cli import main
from shipnav.errors import ConfigError, LogError, UsageError
from shipnav.estimation import base
from shipnav.evaluation.sweep import (
    GridAxis,
    SweepSpec,
    parse_estimators,
    parse_grid_axis,
    parse_seeds,
    plan_sweep,
    read_results,
    run_sweep,
    summarize,
)
from shipnav.io.scenario import load_scenario
from shipnav.overrides import apply_override
from shipnav.sim.runner import run_mission

SHORT = (("scenario.duration_s", 20.0),)
RAISING = "sweep-test-raises"


def _lines(path: Path) -> list[str]:
    return path.read_text().splitlines()


# ---------------------------------------------------------------- parsing


def test_seed_ranges() -> None:
    assert parse_seeds("0:200") == tuple(range(200))
    assert parse_seeds("20:22, 0:2,42") == (0, 1, 20, 21, 42)


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("0:10,5:15", "overlap"),
        ("3,3", "overlap"),
        ("0:5,4", "overlap"),
        ("10:5", "empty"),
        ("5:5", "empty"),
        ("a:b", "not a seed"),
        ("-1:3", "not a seed"),
        ("0:10:2", "not a seed"),
        ("", "not a seed"),
        ("0:4,", "not a seed"),
    ],
)
def test_bad_seed_ranges_are_refused(text: str, match: str) -> None:
    with pytest.raises(UsageError, match=match):
        parse_seeds(text)


def test_estimator_names() -> None:
    assert parse_estimators("ekf, truth") == ("ekf", "truth")
    with pytest.raises(UsageError, match="unknown estimator 'bogus'"):
        parse_estimators("ekf,bogus")
    with pytest.raises(UsageError, match="'ekf' given twice"):
        parse_estimators("ekf,ekf")


def test_grid_axis_values() -> None:
    assert parse_grid_axis("imu.heading_bias_deg=0,20,30.5") == GridAxis("imu.heading_bias_deg", (0, 20, 30.5))
    assert parse_grid_axis("wind.mean_E_mps=[0,0,0],[5, 0, 0]").values == ([0, 0, 0], [5, 0, 0])
    assert parse_grid_axis("ship.track=arc,constant").values == ("arc", "constant")
    with pytest.raises(UsageError, match="repeated"):
        parse_grid_axis("imu.heading_bias_deg=20,20.0")
    with pytest.raises(UsageError, match="KEY=VALUE"):
        parse_grid_axis("imu.heading_bias_deg")
    with pytest.raises(UsageError, match="not a dotted scenario key"):
        parse_grid_axis("imu heading=1")


# ---------------------------------------------------------------- overrides


def test_override_sets_values_through_replace() -> None:
    s = load_scenario("paper")
    t = apply_override(s, "imu.heading_bias_deg", 7)
    assert t.imu.heading_bias_deg == 7.0 and isinstance(t.imu.heading_bias_deg, float)
    assert t.gps == s.gps and s.imu.heading_bias_deg != 7.0
    u = apply_override(s, "wind.mean_E_mps[1]", 2.5)
    assert u.wind.mean_E_mps == (s.wind.mean_E_mps[0], 2.5, s.wind.mean_E_mps[2])
    v = apply_override(s, "ship.deck.sea_state", 5)
    assert v.ship.deck.sea_state == 5


@pytest.mark.parametrize(
    ("key", "value", "match"),
    [
        ("imu.rate_hz", -5, r"imu.rate_hz = -5: rate_hz must be > 0.0; got -5.0"),
        ("ship.deck.sea_state", 9, r"ship.deck.sea_state = 9: sea_state must be >= 0 and <= 6"),
        ("ship.speed_mps", 50.0, r"ship.speed_mps = 50: .*approach_speed_mps"),
        ("imu.nope", 1, r"imu.nope: unknown key 'nope' in \[imu\]"),
        ("imu", 1, r"imu: is a table"),
        ("imu.rate_hz.x", 1, r"imu.rate_hz is a value, not a table"),
        ("imu.rate_hz", True, r"imu.rate_hz must be a number"),
        ("ship.track", "zigzag", r"ship.track = zigzag: track must be one of"),
        ("wind.mean_E_mps[3]", 1.0, r"index 3 out of range"),
        ("wind.mean_E_mps", [1.0, 2.0], r"wind.mean_E_mps must have 3 elements"),
        ("imu.rate_hz[0]", 1.0, r"not a vector"),
    ],
)
def test_bad_overrides_name_the_key(key: str, value: object, match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        apply_override(load_scenario("paper"), key, value)


def test_plan_is_the_product_and_is_checked_before_any_run(tmp_path: Path) -> None:
    spec = SweepSpec(
        scenarios=("paper",),
        seeds=(0, 1, 2),
        estimators=("ekf", "truth"),
        grid=(GridAxis("imu.heading_bias_deg", (0, 30)), GridAxis("wind.mean_E_mps[0]", (0, 5, 10))),
    )
    plan = plan_sweep(spec)
    assert len(plan.conditions) == 6 and len(plan.tasks) == 36
    assert len({t.run_id for t in plan.tasks}) == 36
    by_id = {c.condition_id: c for c in plan.conditions}
    c = by_id["paper imu.heading_bias_deg=30 wind.mean_E_mps[0]=5"]
    assert c.scenario.imu.heading_bias_deg == 30.0 and c.scenario.wind.mean_E_mps[0] == 5.0
    bad = SweepSpec(("paper",), (0,), ("ekf",), grid=(GridAxis("imu.heading_bias_deg", (0,)), GridAxis("imu.rate_hz", (100, -1))))
    with pytest.raises(ConfigError, match=r"imu.rate_hz = -1"):
        run_sweep(bad, tmp_path / "out", workers=0)
    assert not (tmp_path / "out").exists()


# ---------------------------------------------------------------- running


@pytest.fixture
def raising_estimator():
    """An estimator that raises on its 50th record (registered in this process only)."""

    class Raises:
        name = RAISING

        def __init__(self, scenario) -> None:
            self.inner = base.create_estimator("ekf", scenario)
            self.count = 0

        def process(self, record) -> None:
            self.count += 1
            if self.count == 50:
                raise RuntimeError("boom at record 50")
            self.inner.process(record)

        def estimate(self, stamp_ns):
            return self.inner.estimate(stamp_ns)

        def drain_events(self):
            return self.inner.drain_events()

    base.register_estimator(RAISING)(Raises)
    yield RAISING
    base._REGISTRY.pop(RAISING, None)


@pytest.mark.slow
def test_sweep_records_each_run_and_a_raising_run_as_an_error(tmp_path: Path, raising_estimator: str) -> None:
    spec = SweepSpec(("paper",), (0, 1), ("ekf", raising_estimator), overrides=SHORT)
    seen: list[tuple[int, int]] = []
    result = run_sweep(spec, tmp_path, workers=0, progress=lambda done, total, rec: seen.append((done, total)))
    assert seen == [(1, 4), (2, 4), (3, 4), (4, 4)]
    assert (result.n_run, result.n_errors, result.n_skipped) == (4, 2, 0)
    records = {(r["estimator"], r["seed"]): r for r in read_results(tmp_path / "results.jsonl")}
    assert len(records) == 4
    for seed in (0, 1):
        err = records[(raising_estimator, seed)]
        assert err["status"] == "error" and err["outcome"] == "error"
        assert err["error"] == "RuntimeError: boom at record 50"
        ok = records[("ekf", seed)]
        assert ok["status"] == "ok" and ok["outcome"] == "timeout" and ok["sim_time_s"] == pytest.approx(20.0)
    # The sweep's run is the runner's run: same seed, same numbers.
    direct = run_mission(apply_override(load_scenario("paper"), *SHORT[0]), estimator="ekf", seed=1).summary()
    assert records[("ekf", 1)]["rms"] == direct["rms"]
    groups = {g["estimator"]: g for g in result.summary["groups"]}
    assert groups[raising_estimator]["n_errors"] == 2 and groups[raising_estimator]["n_runs"] == 0
    assert groups[raising_estimator]["errors"] == ["RuntimeError: boom at record 50"]
    gps = [records[("ekf", s)]["rms"]["rendezvous"]["relative_gps_m"] for s in (0, 1)]
    pooled = groups["ekf"]["rms"]["rendezvous"]["relative_gps_m"]["pooled"]
    assert pooled == pytest.approx(math.sqrt((gps[0] ** 2 + gps[1] ** 2) / 2))
    assert groups["ekf"]["outcomes"] == {"timeout": 2}
    md = (tmp_path / "summary.md").read_text()
    assert "RuntimeError: boom at record 50" in md and "| ekf | paper | 2 | 0 | 0 | 0 | 0.0% [0.0, 65.8]" in md
    assert json.loads((tmp_path / "summary.json").read_text())["n_planned"] == 4
    assert (tmp_path / "success_rate.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"

    # Resume skips everything, errors included; --retry-errors runs only the errors again.
    again = run_sweep(spec, tmp_path, workers=0, resume=True)
    assert (again.n_run, again.n_skipped) == (0, 4)
    retried = run_sweep(spec, tmp_path, workers=0, resume=True, retry_errors=True)
    assert (retried.n_run, retried.n_errors) == (2, 2)
    assert len(_lines(tmp_path / "results.jsonl")) == 6


def test_existing_results_need_resume_or_force(tmp_path: Path) -> None:
    spec = SweepSpec(("paper",), (0,), ("ekf",), overrides=(("scenario.duration_s", 5.0),))
    run_sweep(spec, tmp_path, workers=0)
    with pytest.raises(UsageError, match="--resume to continue"):
        run_sweep(spec, tmp_path, workers=0)
    assert run_sweep(spec, tmp_path, workers=0, force=True).n_run == 1
    assert len(_lines(tmp_path / "results.jsonl")) == 1
    # A resume under a changed scenario (same run ids) is refused, not mixed in.
    changed = SweepSpec(("paper",), (0, 1), ("ekf",), overrides=(("scenario.duration_s", 6.0),))
    with pytest.raises(UsageError, match="another version of its scenario"):
        run_sweep(changed, tmp_path, workers=0, resume=True)


def test_resume_runs_only_the_missing_runs_and_drops_a_cut_line(tmp_path: Path) -> None:
    short = (("scenario.duration_s", 5.0),)
    run_sweep(SweepSpec(("paper",), (0, 1), ("ekf",), overrides=short), tmp_path, workers=0)
    before = (tmp_path / "results.jsonl").read_bytes()
    with (tmp_path / "results.jsonl").open("ab") as fh:
        fh.write(b'{"run_id": "paper | ekf | seed 2", "status": "o')  # killed in the middle of a write
    result = run_sweep(SweepSpec(("paper",), (0, 1, 2), ("ekf",), overrides=short), tmp_path, workers=0, resume=True)
    assert (result.n_run, result.n_skipped) == (1, 2)
    after = (tmp_path / "results.jsonl").read_bytes()
    assert after.startswith(before)
    assert [r["seed"] for r in read_results(tmp_path / "results.jsonl")] == [0, 1, 2]


def test_malformed_line_inside_results_is_refused(tmp_path: Path) -> None:
    (tmp_path / "results.jsonl").write_text('{"run_id": "a", "status": "ok"}\nnot json\n{"run_id": "b", "status": "ok"}\n')
    with pytest.raises(LogError, match="line 2 is not a JSON record"):
        read_results(tmp_path / "results.jsonl")


@pytest.mark.slow
def test_killed_sweep_keeps_finished_runs_and_resumes(tmp_path: Path) -> None:
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "shipnav.cli", "sweep", "--scenario", "paper", "--seeds", "0:12", "--set", "scenario.duration_s=5"]
    cmd += ["--workers", "1", "--out", str(out), "--no-progress"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True)
    results = out / "results.jsonl"
    deadline = time.monotonic() + 60.0
    try:
        while time.monotonic() < deadline and proc.poll() is None:
            if results.exists() and results.read_bytes().count(b"\n") >= 3:
                break
            time.sleep(0.05)
        assert proc.poll() is None, f"sweep ended before it could be killed: {proc.stderr.read().decode()[-500:]}"
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the sweep and its worker: a hard kill, no clean-up
        proc.wait()
    kept = read_results(results)
    assert 3 <= len(kept) < 12
    kept_bytes = results.read_bytes()[: results.read_bytes().rfind(b"\n") + 1]
    result = run_sweep(
        SweepSpec(("paper",), tuple(range(12)), ("ekf",), overrides=(("scenario.duration_s", 5.0),)), out, workers=0, resume=True
    )
    assert (result.n_skipped, result.n_run) == (len(kept), 12 - len(kept))
    assert results.read_bytes().startswith(kept_bytes)
    assert sorted(r["seed"] for r in read_results(results)) == list(range(12))


def _rms_by_seed(path: Path) -> dict[int, dict]:
    return {r["seed"]: r["rms"] for r in read_results(path)}


@pytest.mark.slow
def test_process_pool_and_dask_give_the_in_process_records(tmp_path: Path) -> None:
    spec = SweepSpec(("paper",), (0, 1), ("ekf",), overrides=SHORT)
    run_sweep(spec, tmp_path / "serial", workers=0)
    pool = run_sweep(spec, tmp_path / "pool", workers=2)
    assert pool.n_run == 2 and pool.n_errors == 0
    expected = _rms_by_seed(tmp_path / "serial" / "results.jsonl")
    assert _rms_by_seed(tmp_path / "pool" / "results.jsonl") == expected

    distributed = pytest.importorskip("distributed")
    with (
        distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None) as cluster,
    ):
        dask = run_sweep(spec, tmp_path / "dask", scheduler=cluster.scheduler_address)
    assert dask.n_run == 2 and dask.n_errors == 0
    assert _rms_by_seed(tmp_path / "dask" / "results.jsonl") == expected


def test_keep_logs_writes_one_mcap_per_run(tmp_path: Path) -> None:
    spec = SweepSpec(("paper",), (3,), ("ekf",), overrides=(("scenario.duration_s", 5.0),), keep_logs=True)
    run_sweep(spec, tmp_path, workers=0)
    logs = sorted((tmp_path / "logs").glob("*.mcap"))
    assert [p.name for p in logs] == ["paper_ekf_seed_3.mcap"]
    from shipnav.io.mcap_log import LogReader

    with LogReader(logs[0]) as reader:
        topics = reader.topics()
    # The whole 5 s run is in it (decoding is the io tests' business): 100 Hz IMU, 10 Hz GPS, the estimates.
    assert topics["/imu/data"].count == 500 and topics["/imu/data"].last_ns == 5_000_000_000
    assert topics["/gps/fix"].count == 50 and topics["/estimate/nav"].count >= 95


def test_summary_counts_success_with_wilson_and_touchdown_percentiles() -> None:
    plan = plan_sweep(SweepSpec(("paper",), tuple(range(6)), ("ekf",), grid=(GridAxis("imu.heading_bias_deg", (0, 30)),)))
    records = []
    for t in plan.tasks:
        if t.condition_id.endswith("=30") and t.seed == 5:
            continue  # not run yet
        landed = t.condition_id.endswith("=0") and t.seed < 4
        touch = {"t_s": 100.0, "horizontal_error_m": 0.1 * (t.seed + 1), "vertical_speed_mps": 0.5, "tilt_deg": 2.0}
        record = {"run_id": t.run_id, "status": "ok", "outcome": "landed" if landed else "missed", "touchdown": touch}
        record |= {"rms": {"track": {"tracking_m": 1.0 + t.seed}}, "wall_time_s": 2.0, "estimator": "ekf", "seed": t.seed}
        if t.seed == 0 and t.condition_id.endswith("=30"):
            record = {"run_id": t.run_id, "status": "error", "error": "ValueError: x", "wall_time_s": 0.0}
        records.append(record)
    records.append({"run_id": "from another sweep", "status": "ok", "outcome": "landed"})
    groups = {g["condition_id"]: g for g in summarize(plan, records)["groups"]}
    g0, g30 = groups["paper imu.heading_bias_deg=0"], groups["paper imu.heading_bias_deg=30"]
    assert g0["success"] == {
        "landed": 4,
        "n": 6,
        "rate": pytest.approx(4 / 6),
        "wilson95": [pytest.approx(0.3000, abs=1e-4), pytest.approx(0.9032, abs=1e-4)],
    }
    assert g0["touchdown"]["horizontal_error_m"]["p50"] == pytest.approx(0.35)
    assert g0["rms"]["track"]["tracking_m"]["pooled"] == pytest.approx(math.sqrt(sum((1.0 + s) ** 2 for s in range(6)) / 6))
    assert (g30["n_runs"], g30["n_errors"], g30["n_missing"], g30["success"]["landed"]) == (4, 1, 1, 0)
    assert g30["outcomes"] == {"missed": 4}


# ---------------------------------------------------------------- command line


@pytest.mark.parametrize(
    ("args", "match"),
    [
        (["--seeds", "0:10,5:8"], "overlap"),
        (["--seeds", "0:x"], "not a seed"),
        (["--seeds", "0:2", "--estimators", "ekf,nope"], "unknown estimator 'nope'"),
        (["--seeds", "0:2", "--grid", "imu.heading_bias_deg=0,bad value"], "is not a value"),
        (["--seeds", "0:2", "--grid", "gps.noise_std_m[0]=1,-1"], r"gps.noise_std_m\[0\] = -1"),
        (["--seeds", "0:2", "--set", "scenario.duration_s=0"], "duration_s must be > 0.0"),
        (["--seeds", "0:2", "--workers", "-1"], "--workers must be >= 0"),
        (["--seeds", "0:2", "--retry-errors"], "--retry-errors needs --resume"),
    ],
)
def test_cli_refuses_bad_input_in_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str], args: list[str], match: str) -> None:
    code = main(["sweep", "--scenario", "paper", "--out", str(tmp_path / "o"), *args])
    err = capsys.readouterr().err
    assert code == 2
    assert err.startswith("shipnav sweep: error: ") and err.count("\n") == 1
    assert re.search(match, err), err
    assert not (tmp_path / "o" / "results.jsonl").exists()


def test_cli_sweep_prints_the_table(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code = main(
        [
            "sweep",
            "--scenario",
            "paper",
            "--seeds",
            "0:2",
            "--set",
            "scenario.duration_s=5",
            "--workers",
            "0",
            "--out",
            str(tmp_path),
            "--no-progress",
        ]
    )
    out = capsys.readouterr().out
    assert code == 0
    assert out.startswith("2 runs in ") and "(0 already done, 0 errors) of 2 planned" in out
    assert "| ekf | paper | 2 | 0 | 0 | 0 | 0.0% [0.0, 65.8] | timeout 2 |" in out


def test_a_sweep_onto_a_folder_another_run_holds_is_refused_untouched(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """The sweep takes the commands' output lock on its --out folder (one lock for every writer)."""
    from shipnav.evaluation.atomic import owned

    out = tmp_path / "out"
    with owned([out]):
        code = main(["sweep", "--scenario", "paper", "--seeds", "0:1", "--workers", "0", "--out", str(out), "--no-progress"])
    err = capsys.readouterr().err
    assert code == 2 and f"another run (pid {os.getpid()}) is writing it" in err and err.count("\n") == 1
    assert not (out / "results.jsonl").exists()
