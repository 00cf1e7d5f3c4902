"""Every performance figure of shipnav in one run, printed as one markdown table.

- world only: a 90 s hover flight of the paper scenario, all sensors, no estimator, no log;
- closed loop: the whole paper mission (seed 0, no log) per estimator, simulated s / wall s, and simulated s per
  CPU second of the process (less sensitive to other jobs on the machine); the estimators' rows also as a multiple of
  the `truth` mission's wall time per simulated second in the same run (the estimator's cost over the world's and the
  controller's);
- estimator update latency: wall time of each ``process(record)`` call while re-running an
  estimator over a recorded paper mission (median and p95 over the IMU samples, and over the
  records that carry a tag detection);
- batch: ``fgo-batch`` over a recorded log of about 90 s (everything: reading, the smoother
  pass, the batch solve, writing the estimates);
- vision: render + detect + pose of one 376x240 frame of the pad from 2-8 m (the rendered camera);
- log write: IMU messages written per second to an MCAP log;
- sweep: paper missions per second with 1 and 2 worker processes (``run_sweep``).

The machine and its load average are printed with the table: figures from a shared machine
move by tens of percent. Usage: ``python analysis/bench.py [--quick] [--out FILE] [--page FILE]``
(``--quick``: fewer repetitions, for a smoke run; ``--page docs/performance.md`` writes the
project's performance page: the table stamped with commit, machine and date).
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import tempfile
import time
from pathlib import Path

import numpy as np
import provenance

from shipnav.estimation.base import create_estimator
from shipnav.evaluation.offline import run_estimator_over_log
from shipnav.evaluation.sweep import SweepSpec, run_sweep
from shipnav.frames import Transform
from shipnav.io.mcap_log import LogReader, LogWriter
from shipnav.io.scenario import dump_scenario, load_scenario
from shipnav.records import ImuSample, TagDetections
from shipnav.sim.runner import run_mission
from shipnav.sim.setpoint import fly_setpoints
from shipnav.vision.pipeline import VisionPipeline

Row = tuple[str, str, str]


def world_only(duration_s: float, repeat: int) -> Row:
    scn = load_scenario("paper")
    rates = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fly_setpoints(scn, 1, "hover", duration_s)
        rates.append(duration_s / (time.perf_counter() - t0))
    return ("world only, 90 s flight, all sensors, no log", f"{max(rates):.0f}x real time (best of {repeat})", "fly_setpoints hover")


def closed_loop(estimators: list[str]) -> list[Row]:
    scn = load_scenario("paper")
    rows = []
    wall_s: dict[str, float] = {}
    for name in estimators:
        create_estimator(name, scn)  # its imports are not the mission's time
        cpu0 = time.process_time()
        r = run_mission(scn, estimator=name, seed=0)
        cpu_s = time.process_time() - cpu0
        wall_s[name] = r.wall_time_s / r.sim_time_s
        value = f"{r.sim_time_s / r.wall_time_s:.1f}x real time, {r.sim_time_s / cpu_s:.1f}x per CPU second "
        value += f"({r.sim_time_s:.0f} s, {r.outcome})"
        if name != "truth" and "truth" in wall_s:
            value += f"; {r.wall_time_s / r.sim_time_s / wall_s['truth']:.1f}x the `truth` mission's wall time per simulated second"
        rows.append((f"closed-loop mission, `{name}`, no log", value, "run_mission seed 0"))
    return rows


def record_mission(path: Path, seed: int = 0) -> float:
    scn = load_scenario("paper")
    with LogWriter(path, force=True, scenario_toml=dump_scenario(scn)) as log:
        r = run_mission(scn, estimator="ekf", seed=seed, log=log)
    return r.sim_time_s


def update_latency(log: Path, names: list[str]) -> list[Row]:
    scn = load_scenario("paper")
    with LogReader(log) as reader:
        records = [r for r in reader.records() if r.__class__.__name__ in ("ImuSample", "GpsFix", "TagDetections", "CameraInfo")]
    rows = []
    for name in names:
        est = create_estimator(name, scn)
        imu_t, tag_t = [], []
        for rec in records:
            t0 = time.perf_counter()
            est.process(rec)
            dt = time.perf_counter() - t0
            if isinstance(rec, ImuSample):
                imu_t.append(dt)
                est.estimate(rec.stamp_ns)
            elif isinstance(rec, TagDetections) and rec.detections:
                tag_t.append(dt)
            est.drain_events()
        imu_ms, tag_ms = 1e3 * np.array(imu_t), 1e3 * np.array(tag_t)
        rows.append(
            (
                f"`{name}` update latency (process one record)",
                f"IMU median {np.median(imu_ms):.3f} ms / p95 {np.percentile(imu_ms, 95):.3f} ms; "
                f"tag median {np.median(tag_ms):.3f} ms / p95 {np.percentile(tag_ms, 95):.3f} ms",
                f"{len(imu_t)} IMU samples, {len(tag_t)} tag frames",
            )
        )
    return rows


def batch_time(log: Path, duration_s: float) -> Row:
    with tempfile.TemporaryDirectory() as tmp:
        r = run_estimator_over_log(log, "fgo-batch", Path(tmp) / "b.mcap")
    return ("`fgo-batch` over a recorded log", f"{r.wall_s:.1f} s for a {duration_s:.0f} s log", "run_estimator_over_log")


def vision(frames: int) -> Row:
    import cv2

    cv2.setNumThreads(1)
    scn = load_scenario("paper")
    pipe = VisionPipeline(scn, 0)
    rng = np.random.default_rng(0)
    R_E_C = np.diag([1.0, -1.0, -1.0])  # looking down
    times, hits = [], 0
    for k in range(frames):
        h = rng.uniform(2.0, 8.0)
        T_E_C = Transform(R_E_C, np.array([*rng.normal(0.0, 0.3, 2), h]))
        t0 = time.perf_counter()
        _, dets = pipe.process(k, T_E_C, Transform(np.eye(3), np.zeros(3)), np.zeros(3), g_C=R_E_C.T @ np.array([0.0, 0.0, -1.0]))
        times.append(time.perf_counter() - t0)
        hits += bool(dets.detections)
    ms = 1e3 * np.array(times)
    return (
        "vision: render + detect + pose, 376x240",
        f"{np.median(ms):.1f} ms/frame median, p95 {np.percentile(ms, 95):.1f} ms (tag found in {100 * hits / frames:.0f}%)",
        f"{frames} frames, 2-8 m, one core",
    )


def log_write(n: int, repeat: int) -> Row:
    rng = np.random.default_rng(0)
    recs = [ImuSample(k * 10_000_000, rng.normal(size=3), rng.normal(size=3), np.eye(3)) for k in range(n)]
    rates = []
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(repeat):
            t0 = time.perf_counter()
            with LogWriter(Path(tmp) / f"w{i}.mcap") as w:
                for r in recs:
                    w.write(r)
            rates.append(n / (time.perf_counter() - t0))
    return ("IMU messages written to MCAP, one core", f"{max(rates):,.0f} /s (best of {repeat})", f"{n} messages")


def sweep(missions: int) -> list[Row]:
    spec = SweepSpec(("paper",), tuple(range(missions)), ("ekf",))
    rates = {}
    for workers in (1, 2):
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            run_sweep(spec, Path(tmp), workers=workers)
            rates[workers] = missions / (time.perf_counter() - t0)
    return [
        (
            "sweep throughput, paper missions, `ekf`",
            f"1 worker {rates[1]:.3f} /s, 2 workers {rates[2]:.3f} /s (speed-up {rates[2] / rates[1]:.2f}x)",
            f"{missions} missions each",
        )
    ]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer repetitions (smoke run)")
    ap.add_argument("--out", type=Path, default=None, help="also write the table (markdown) here")
    ap.add_argument("--page", type=Path, default=None, help="also write the performance page (docs/performance.md) here")
    args = ap.parse_args()
    quick = args.quick
    load0 = os.getloadavg()
    t_start = time.perf_counter()
    rows: list[Row] = []
    rows.append(world_only(90.0, 1 if quick else 3))
    rows += closed_loop(["truth", "ekf"] if quick else ["truth", "ekf", "fgo"])
    with tempfile.TemporaryDirectory() as tmp:
        log = Path(tmp) / "paper.mcap"
        duration = record_mission(log)
        rows += update_latency(log, ["ekf"] if quick else ["ekf", "fgo"])
        rows.append(batch_time(log, duration))
    rows.append(vision(50 if quick else 300))
    rows.append(log_write(50_000 if quick else 200_000, 1 if quick else 3))
    rows += sweep(2 if quick else 6)
    load1 = os.getloadavg()
    machine = (
        f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}, "
        f"load average {load0[0]:.1f} at start, {load1[0]:.1f} at end (shared machine)"
    )
    lines = [
        "| figure | value | how |",
        "| --- | --- | --- |",
        *(f"| {a} | {b} | {c} |" for a, b, c in rows),
        "",
        f"Machine: {machine}. Measured by `python analysis/bench.py` in {time.perf_counter() - t_start:.0f} s.",
    ]
    table = "\n".join(lines) + "\n"
    print(table, end="")
    if args.out is not None:
        args.out.write_text(table)
    if args.page is not None:
        args.page.write_text(page(table, quick))


PAGE_HEAD = """# Performance

Generated by `python analysis/bench.py --page docs/performance.md`; do not edit by hand, run
it again. Each row names the function it times; the script's docstring says what each figure
covers. The machine is shared (2 cores, other jobs running): expect tens of percent between
runs, more under load. Targets and the studies behind the defaults: [design.md](design.md)
"Scaling out", [estimators.md](estimators.md), [decisions.md](decisions.md); longer campaigns
(landings, sweeps, comparisons) with the commands that measure them: [results.md](results.md).
"""


def page(table: str, quick: bool) -> str:
    """The performance page: the table, stamped with commit, machine and date."""
    date = datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC")
    stamp = f"Commit {provenance.commit()}, {date}, {platform.node() or 'unknown host'} ({platform.machine()}, {platform.system()})"
    return PAGE_HEAD + f"\n{stamp}{' (--quick)' if quick else ''}.\n\n" + table


if __name__ == "__main__":
    main()
