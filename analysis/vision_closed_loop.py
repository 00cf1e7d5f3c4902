"""docs/vision.md "Closed-loop figures": closed-loop landings with rendered vision vs the synthetic tag detector, same seeds.

    python analysis/vision_closed_loop.py --seeds 20 --workers 2
    python analysis/vision_closed_loop.py --seeds 20 --workers 2 --latency 0.05   # both modes with 50 ms tag latency

Each run is one closed-loop mission (shipnav.sim.runner.run_mission) on the scenario with
``[camera] vision`` set to ``synthetic`` (noisy truth poses) and to ``rendered`` (every 20 Hz
frame rendered, AprilTag 3 detection, IPPE pose); the estimator, seeds and every other
field are the same, so the two columns differ only by where the tag detections come from.
No log is written (``log_every_n_frames`` is irrelevant then). Printed: per-seed outcomes
side by side, landed counts with Wilson 95 % intervals, touchdown error, stage-C relative
estimate RMS, wall time per mission, and the render + detect + pose time per frame
(single OpenCV thread) against the scenario's ``tag.latency_s``.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import time

import numpy as np

import shipnav.sim.world as world_module
from shipnav.evaluation.metrics import aggregate_phase_rms, percentiles, wilson_interval
from shipnav.evaluation.workers import run_pool
from shipnav.io.scenario import load_scenario
from shipnav.sim.camera_stream import RenderedCamera
from shipnav.sim.runner import run_mission

MODES = ("synthetic", "rendered")
_CAMERAS: list[RenderedCamera] = []


class _TimedCamera(RenderedCamera):
    """The World's rendered camera, remembered so that its per-frame wall times can be read after the run."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        _CAMERAS.append(self)


def one(job: tuple[str, str, str, int, float | None]) -> dict:
    scenario_name, estimator, mode, seed, latency_s = job
    sc = load_scenario(scenario_name)
    sc = dataclasses.replace(sc, camera=dataclasses.replace(sc.camera, vision=mode))
    if latency_s is not None:
        sc = dataclasses.replace(sc, tag=dataclasses.replace(sc.tag, latency_s=latency_s))
    world_module.RenderedCamera = _TimedCamera  # the World builds its camera stream by this name
    _CAMERAS.clear()
    cpu0 = time.process_time()
    summary = run_mission(sc, estimator=estimator, seed=seed).summary()
    summary["cpu_time_s"] = time.process_time() - cpu0
    summary["mode"] = mode
    summary["frame_ms"] = [1e3 * t for cam in _CAMERAS for t in cam.frame_wall_s]
    summary["frame_cpu_ms"] = [1e3 * t for cam in _CAMERAS for t in cam.frame_cpu_s]
    return summary


def phase_rms(results: list[dict], key: str, phases: tuple[str, ...] = ("track", "descend")) -> float:
    """Stage-C RMS pooled over runs and phases, as the sweep pools it (aggregate_phase_rms)."""
    pooled = aggregate_phase_rms({"stage_c": r["rms"].get(p) or {}} for r in results for p in phases).get("stage_c", {}).get(key)
    return math.nan if pooled is None or pooled.pooled is None else pooled.pooled


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="paper")
    ap.add_argument("--estimator", default="ekf")
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--latency", type=float, default=None, help="override tag.latency_s (s) in both modes")
    args = ap.parse_args()
    jobs = [(args.scenario, args.estimator, mode, seed, args.latency) for mode in MODES for seed in range(args.seeds)]
    wall0 = time.perf_counter()
    results = sorted(run_pool(one, jobs, args.workers), key=lambda r: (r["mode"], r["seed"]))  # the sweep's pool
    wall = time.perf_counter() - wall0
    by_mode = {m: [r for r in results if r["mode"] == m] for m in MODES}
    latency = load_scenario(args.scenario).tag.latency_s if args.latency is None else args.latency

    print(f"scenario {args.scenario}, estimator {args.estimator}, seeds 0-{args.seeds - 1}, tag.latency_s {latency:g}")
    print("seed  " + "  ".join(f"{m:>26}" for m in MODES))
    for seed in range(args.seeds):
        cells = []
        for m in MODES:
            r = by_mode[m][seed]
            td = r["touchdown"]
            err = f" {td['horizontal_error_m']:.2f} m" if td["t_s"] is not None else ""
            cells.append(f"{r['outcome'] + err + ' @' + format(r['sim_time_s'], '.0f') + ' s':>26}")
        print(f"{seed:4d}  " + "  ".join(cells))
    for m in MODES:
        rs = by_mode[m]
        outcomes = [r["outcome"] for r in rs]
        landed = outcomes.count("landed")
        lo, hi = wilson_interval(landed, len(rs))
        err = percentiles(r["touchdown"]["horizontal_error_m"] for r in rs if r["landed"])
        print(f"{m}: landed {landed}/{len(rs)} = {landed / len(rs):.0%} (Wilson 95% {lo:.0%}-{hi:.0%}); "
              + ", ".join(f"{o} {outcomes.count(o)}" for o in sorted(set(outcomes))))  # fmt: skip
        if err["p50"] is not None:
            print(f"  touchdown horizontal error median {err['p50']:.3f} m, p95 {err['p95']:.3f} m")
        print(f"  stage-C RMS relative estimate {phase_rms(rs, 'relative_estimate_m'):.3f} m, tracking {phase_rms(rs, 'tracking_m'):.3f} m")
        first = [r["first_tag_s"] for r in rs if r["first_tag_s"] is not None]
        if first:
            print(f"  first tag detection median {np.median(first):.1f} s")
        wall_s, cpu_s = np.mean([r["wall_time_s"] for r in rs]), np.mean([r["cpu_time_s"] for r in rs])
        print(f"  per mission: wall {wall_s:.1f} s, CPU {cpu_s:.1f} s")
        frames = np.concatenate([np.asarray(r["frame_ms"]) for r in rs])
        cpu = np.concatenate([np.asarray(r["frame_cpu_ms"]) for r in rs])
        if frames.size:
            print(f"  render + detect + pose per frame over {frames.size} frames: wall median {np.median(frames):.1f} ms, "
                  f"p95 {np.percentile(frames, 95):.1f} ms, max {frames.max():.1f} ms; CPU median {np.median(cpu):.1f} ms, "
                  f"p95 {np.percentile(cpu, 95):.1f} ms (tag.latency_s assumed {1e3 * latency:.0f} ms)")  # fmt: skip
    print(f"total wall {wall:.0f} s with {args.workers} workers")


if __name__ == "__main__":
    main()
