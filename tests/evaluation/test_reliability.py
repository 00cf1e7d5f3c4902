"""Stopped, killed, resumed and repeated ``sweep`` and ``compare`` runs: no orphaned workers, no debris,
no mixed results, a partial failure is a non-zero exit, huge seed ranges stream.

The kill tests start the command line in a subprocess, find its worker processes through
``/proc`` and check they are gone after the signal (a zombie, dead but not yet reaped by
init, counts as gone).
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from shipnav.cli import main
from shipnav.errors import UsageError
from shipnav.evaluation.sweep import SweepSpec, parse_seeds, plan_sweep, read_results, run_sweep
from shipnav.io.mcap_log import LogWriter
from shipnav.io.scenario import dump_scenario, load_scenario
from shipnav.sim.runner import run_mission

pytestmark = pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs Linux /proc to find worker processes")

CLI = [sys.executable, "-m", "shipnav.cli"]


def _stat(pid: int) -> tuple[str, int] | None:
    """(state, parent pid) of ``pid``, None when it is gone."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except (FileNotFoundError, ProcessLookupError):
        return None
    fields = text[text.rindex(")") + 2 :].split()
    return fields[0], int(fields[1])


def _descendants(pid: int) -> set[int]:
    parents: dict[int, int] = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit() and (st := _stat(int(entry.name))) is not None:
            parents[int(entry.name)] = st[1]
    out, frontier = set(), {pid}
    while frontier:
        frontier = {p for p, pp in parents.items() if pp in frontier} - out
        out |= frontier
    return out


def _alive(pids: set[int]) -> set[int]:
    return {p for p in pids if (st := _stat(p)) is not None and st[0] not in ("Z", "X")}


def _wait_gone(pids: set[int], timeout_s: float) -> set[int]:
    deadline = time.monotonic() + timeout_s
    while (left := _alive(pids)) and time.monotonic() < deadline:
        time.sleep(0.1)
    return left


def _default_sigint() -> None:
    # A shell without job control starts background jobs with SIGINT ignored, and Python keeps an
    # ignored SIGINT ignored: the command line under test would then never see the Ctrl-C sent to it.
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _start(args: list[str]) -> subprocess.Popen:
    return subprocess.Popen([*CLI, *args], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, preexec_fn=_default_sigint)


def _wait_for_workers(proc: subprocess.Popen, n: int, until=lambda: True, timeout_s: float = 90.0) -> set[int]:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        assert proc.poll() is None, f"ended before it could be stopped: {proc.stderr.read().decode()[-800:]}"
        kids = _descendants(proc.pid)
        if len(kids) >= n and until():
            return kids
        time.sleep(0.1)
    raise AssertionError("the workers did not start")


def _cleanup(proc: subprocess.Popen, pids: set[int]) -> None:
    for p in _alive(pids | {proc.pid}):
        with contextlib.suppress(ProcessLookupError):
            os.kill(p, signal.SIGKILL)
    proc.wait()


def _sweep_args(out: Path, seeds: str = "0:40") -> list[str]:
    return ["sweep", "--scenario", "paper", "--seeds", seeds, "--workers", "2", "--out", str(out), "--no-progress"]


# ---------------------------------------------------------------- sweep


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_sweep_stopped_by_a_signal_stops_its_workers_and_resumes(tmp_path: Path, sig: signal.Signals) -> None:
    out = tmp_path / "out"
    results = out / "results.jsonl"
    proc = _start(_sweep_args(out, "0:6"))
    kids: set[int] = set()
    try:
        kids = _wait_for_workers(proc, 2, lambda: results.exists() and results.stat().st_size > 0, timeout_s=180.0)
        proc.send_signal(sig)
        proc.wait(timeout=20)
        assert proc.returncode != 0
        assert not _wait_gone(kids, 5.0), "workers outlived the sweep"
    finally:
        _cleanup(proc, kids)
    kept = read_results(results)
    assert 1 <= len(kept) < 6
    done = run_sweep(SweepSpec(("paper",), tuple(range(6)), ("ekf",)), out, workers=0, resume=True)
    assert (done.n_skipped, done.n_run) == (len(kept), 6 - len(kept))


@pytest.mark.slow
def test_sweep_workers_exit_soon_after_their_parent_is_killed(tmp_path: Path) -> None:
    proc = _start(_sweep_args(tmp_path / "out"))
    kids: set[int] = set()
    try:
        kids = _wait_for_workers(proc, 2)
        time.sleep(1.0)  # the workers are flying their first missions
        kids = _descendants(proc.pid)
        proc.kill()
        proc.wait()
        assert not _wait_gone(kids, 5.0), "workers outlived their killed parent by more than 5 s"
    finally:
        _cleanup(proc, kids)


@pytest.mark.slow
def test_sweep_resume_with_another_scenario_is_refused_naming_it(tmp_path: Path) -> None:
    short = (("scenario.duration_s", 5.0),)
    run_sweep(SweepSpec(("paper",), (0,), ("ekf",), overrides=short), tmp_path, workers=0)
    before = (tmp_path / "results.jsonl").read_bytes()
    spec_before = (tmp_path / "sweep.json").read_bytes()
    with pytest.raises(UsageError, match=r"--scenario.*calm.*paper"):
        run_sweep(SweepSpec(("calm",), (0,), ("ekf",), overrides=short), tmp_path, workers=0, resume=True)
    with pytest.raises(UsageError, match=r"--estimators"):
        run_sweep(SweepSpec(("paper",), (0,), ("ekf", "fgo"), overrides=short), tmp_path, workers=0, resume=True)
    with pytest.raises(UsageError, match=r"--set.*scenario.duration_s"):
        run_sweep(SweepSpec(("paper",), (0,), ("ekf",), overrides=(("scenario.duration_s", 6.0),)), tmp_path, workers=0, resume=True)
    assert (tmp_path / "results.jsonl").read_bytes() == before
    assert (tmp_path / "sweep.json").read_bytes() == spec_before
    # more seeds of the same plan is a resume, not a mix
    assert run_sweep(SweepSpec(("paper",), (0, 1), ("ekf",), overrides=short), tmp_path, workers=0, resume=True).n_run == 1


def test_huge_seed_ranges_stream() -> None:
    t0 = time.perf_counter()
    seeds = parse_seeds("0:100000000")
    plan = plan_sweep(SweepSpec(("paper",), seeds, ("ekf", "fgo")))
    first = next(iter(plan.tasks))
    assert len(seeds) == 100_000_000 and len(plan.tasks) == 200_000_000
    assert (first.seed, first.estimator) == (0, "ekf")
    assert 99_999_999 in seeds and 100_000_000 not in seeds
    assert time.perf_counter() - t0 < 5.0


@pytest.mark.slow
def test_sweep_of_a_huge_seed_range_starts_in_bounded_memory(tmp_path: Path) -> None:
    out = tmp_path / "out"
    results = out / "results.jsonl"
    args = ["sweep", "--scenario", "paper", "--seeds", "0:100000000", "--set", "scenario.duration_s=5"]
    proc = _start([*args, "--workers", "1", "--out", str(out), "--no-progress"])
    kids: set[int] = set()
    try:
        kids = _wait_for_workers(proc, 1, lambda: results.exists() and results.read_bytes().count(b"\n") >= 2, timeout_s=120.0)
        rss_kb = int(next(ln for ln in Path(f"/proc/{proc.pid}/status").read_text().splitlines() if ln.startswith("VmRSS")).split()[1])
        assert rss_kb < 1_000_000, f"the sweep's parent holds {rss_kb / 1e6:.1f} GB"
        proc.terminate()
        proc.wait(timeout=20)
    finally:
        _cleanup(proc, kids)


def test_sweep_outputs_are_written_whole(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A failure while the figure is drawn leaves the previous summary files whole and no temporary files."""
    from shipnav.evaluation.sweep import report

    spec = SweepSpec(("paper",), (0,), ("ekf",), overrides=(("scenario.duration_s", 5.0),))
    run_sweep(spec, tmp_path, workers=0)
    names = ("summary.json", "summary.md", "success_rate.png", "sweep.json")
    before = {n: (tmp_path / n).read_bytes() for n in names}

    def broken_savefig(self, fname, *a, **k):
        Path(fname).write_bytes(b"half a PNG")
        raise OSError("disk full")

    import matplotlib.figure

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", broken_savefig)
    with pytest.raises(OSError, match="disk full"):
        report.write_summary(report.summarize(plan_sweep(spec), read_results(tmp_path / "results.jsonl")), tmp_path)
    assert {n: (tmp_path / n).read_bytes() for n in names} == before
    assert sorted(p.name for p in tmp_path.iterdir() if p.name not in names) == ["results.jsonl"]


# ---------------------------------------------------------------- compare


@pytest.fixture(scope="module")
def two_logs(tmp_path_factory: pytest.TempPathFactory) -> list[Path]:
    """Two paper missions flown with the ekf (about 100 s simulated each)."""
    folder = tmp_path_factory.mktemp("rel")
    scn = load_scenario("paper")
    paths = []
    for seed in (1, 2):
        path = folder / f"paper_s{seed}.mcap"
        with LogWriter(path, scenario_toml=dump_scenario(scn)) as log:
            run_mission(scn, estimator="ekf", seed=seed, log=log)
        paths.append(path)
    return paths


def _compare_args(logs: list[Path], out: Path, estimators: str = "fgo") -> list[str]:
    return ["compare", *map(str, logs), "-e", estimators, "--workers", "2", "--out", str(out)]


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGKILL])
def test_compare_stopped_or_killed_leaves_no_workers_and_no_debris(two_logs: list[Path], tmp_path: Path, sig: signal.Signals) -> None:
    out = tmp_path / "out"
    proc = _start(_compare_args(two_logs, out))
    kids: set[int] = set()
    try:
        kids = _wait_for_workers(proc, 2)
        time.sleep(2.0)  # the workers are running fgo over their logs
        kids = _descendants(proc.pid)
        proc.send_signal(sig)
        proc.wait(timeout=20)
        assert proc.returncode != 0
        assert not _wait_gone(kids, 5.0), "compare's workers outlived it by more than 5 s"
    finally:
        _cleanup(proc, kids)
    # the rerun onto the same folder is never refused because of what the stopped run left
    done = subprocess.run([*CLI, *_compare_args(two_logs, out, "ekf"), "--no-plots"], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert json.loads((out / "metrics.json").read_text())["estimators"] == ["ekf"]


@pytest.mark.slow
def test_compare_onto_an_existing_folder_needs_force_and_leaves_no_stale_plots(two_logs: list[Path], tmp_path: Path) -> None:
    out = tmp_path / "out"
    assert main(["compare", str(two_logs[0]), "-e", "ekf", "--workers", "1", "--out", str(out)]) == 0
    assert (out / "compare_nees.png").exists()
    stamp = (out / "metrics.json").read_bytes()
    assert main(["compare", str(two_logs[0]), "-e", "ekf", "--workers", "1", "--out", str(out), "--no-plots"]) == 2
    assert (out / "metrics.json").read_bytes() == stamp  # refused before any work: nothing touched
    assert main(["compare", str(two_logs[0]), "-e", "ekf", "--workers", "1", "--out", str(out), "--no-plots", "--force"]) == 0
    assert not list(out.glob("*.png")), "plots of the replaced run remain"
    assert (out / "metrics.json").read_bytes() != stamp


@pytest.mark.slow
def test_compare_with_a_damaged_log_exits_non_zero(two_logs: list[Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    damaged = tmp_path / "damaged.mcap"
    damaged.write_bytes(b"\x89MCAP0\r\n" + os.urandom(4096))
    code = main(["compare", str(two_logs[0]), str(damaged), "-e", "ekf", "--workers", "1", "--out", str(tmp_path / "o"), "--no-plots"])
    err = capsys.readouterr().err
    assert "damaged.mcap" in err and "error" in err
    assert code != 0, "a partial failure must not exit 0"
    assert json.loads((tmp_path / "o" / "metrics.json").read_text())["summary"]["ekf"]["runs_ok"] == 1
