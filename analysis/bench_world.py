"""Benchmark: a 90 s test-mode flight of the paper scenario, all sensors, with and without logging.

Prints wall time and the real-time ratio (target: >= 100x with logging, on one core).
Usage: python analysis/bench_world.py [--duration 90] [--repeat 3]
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import tempfile
import time
from pathlib import Path

from shipnav.io.mcap_log import LogWriter
from shipnav.io.scenario import dump_scenario, load_scenario
from shipnav.sim.setpoint import fly_setpoints


def _flight(duration: float, log_path: Path | None) -> float:
    scenario = load_scenario("paper")
    t0 = time.perf_counter()
    if log_path is None:
        fly_setpoints(scenario, 1, "hover", duration)
    else:
        with LogWriter(log_path, force=True, scenario_toml=dump_scenario(scenario)) as log:
            fly_setpoints(scenario, 1, "hover", duration, sink=log.write, static_tf=log.write_static_tf)
    return time.perf_counter() - t0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=90.0)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--profile", action="store_true", help="print the top of a cProfile of one logged flight")
    args = parser.parse_args()
    _flight(2.0, None)  # numba compile / cache load
    with tempfile.TemporaryDirectory() as tmp:
        log = Path(tmp) / "bench.mcap"
        for label, path in (("world only (no log)", None), ("world + MCAP log", log)):
            best = min(_flight(args.duration, path) for _ in range(args.repeat))
            print(f"{label:22s}: {args.duration:g} s simulated in {best:.3f} s wall -> {args.duration / best:.0f}x real time")
        if args.profile:
            prof = cProfile.Profile()
            prof.runcall(_flight, args.duration, log)
            pstats.Stats(prof).sort_stats("cumtime").print_stats(25)


if __name__ == "__main__":
    main()
