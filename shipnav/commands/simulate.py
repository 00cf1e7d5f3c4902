"""``shipnav simulate``: run the simulated world and write an MCAP log.

For now only the test mode ``--fly hover|waypoints``: the vehicle flies setpoints on *truth*
state (no estimator, no mission), logging truth, every sensor stream and ``/tf``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from shipnav.errors import UsageError
from shipnav.io.mcap_log import LogWriter
from shipnav.io.scenario import dump_scenario, load_scenario
from shipnav.models.ship import STANAG_LIMITS
from shipnav.sim.setpoint import FLY_MODES, SetpointResult, fly_setpoints


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("simulate", help="simulate a run and write an MCAP log", description=__doc__.splitlines()[0])
    p.add_argument("--scenario", default="paper", help="scenario name (datasets/scenarios) or path to a TOML file")
    p.add_argument("--seed", type=int, default=0, help="seed of every random stream (>= 0)")
    p.add_argument("--fly", choices=FLY_MODES, help="TEST MODE: fly setpoints on truth state instead of the mission")
    p.add_argument("--duration", type=float, default=None, help="simulated seconds (default: [scenario] duration_s)")
    p.add_argument("-o", "--output", required=True, type=Path, help="MCAP log to write")
    p.add_argument("--force", action="store_true", help="overwrite an existing log")
    p.set_defaults(func=run)


def format_result(result: SetpointResult, output: Path) -> str:
    d = result.deck
    ok = d.within_limits()
    lines = [
        f"test mode --fly {result.mode} (setpoints on truth), seed {result.seed}: {result.sim_time_s:g} s simulated "
        f"in {result.wall_time_s:.2f} s ({result.realtime_factor:.0f}x real time) -> {output}",
        f"  setpoints reached {result.setpoints_reached}, final error {result.final_error_m:.2f} m, "
        f"mean thrust {result.mean_thrust_N:.3f} N (weight {result.weight_N:.3f} N)",
        f"  deck motion (RMS): heave {d.heave_rms_m:.2f} m, roll {d.roll_rms_deg:.2f} deg "
        f"(limit {STANAG_LIMITS['roll_rms_deg']}: {'ok' if ok['roll_rms_deg'] else 'EXCEEDED'}), "
        f"pitch {d.pitch_rms_deg:.2f} deg (limit {STANAG_LIMITS['pitch_rms_deg']}: {'ok' if ok['pitch_rms_deg'] else 'EXCEEDED'}), "
        f"pad vertical speed {d.pad_vertical_speed_rms_mps:.2f} m/s "
        f"(limit {STANAG_LIMITS['deck_vertical_speed_mps']}: {'ok' if ok['deck_vertical_speed_mps'] else 'EXCEEDED'})",
        "  records: " + ", ".join(f"{k} {v}" for k, v in sorted(result.records.items())),
    ]
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    if args.fly is None:
        raise UsageError("--fly hover|waypoints is required: only the test mode is implemented so far")
    if args.seed < 0:
        raise UsageError(f"--seed must be >= 0; got {args.seed}")
    scenario = load_scenario(args.scenario)
    duration = scenario.scenario.duration_s if args.duration is None else args.duration
    if not duration > 0.0:
        raise UsageError(f"--duration must be > 0; got {duration}")
    meta = {"mode": f"fly-{args.fly}", "seed": str(args.seed), "scenario": str(args.scenario)}
    with LogWriter(args.output, force=args.force, scenario_toml=dump_scenario(scenario), metadata=meta) as log:
        result = fly_setpoints(scenario, args.seed, args.fly, duration, sink=log.write, static_tf=log.write_static_tf)
    print(format_result(result, args.output))
    return 0
