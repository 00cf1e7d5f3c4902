"""``shipnav export LOG --tum DIR``: truth and estimate trajectories as TUM files (for evo and friends).

Writes ``truth_quad.tum``, ``truth_ship.tum``, ``estimate_quad.tum``, ``estimate_ship.tum``,
``estimate_relative.tum`` and ``truth_relative.tum`` (the topics the log has) and prints the
translation APE of each estimate against its truth, as ``evo_ape tum`` would. With ``--reference TOPIC``
it also writes that track as ``reference_quad.tum`` and the APE of ``estimate_quad`` is against it (for
the estimates of ``shipnav estimate``/``compare``, the track is read from the input log they record). evo also reads
the log itself: ``evo_ape bag2 LOG /truth/quad /estimate/quad``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from shipnav.commands.info import add_allow_damaged, print_status

__all__ = ["add_parser", "run"]


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("export", help="export truth and estimate trajectories (TUM) from a log", description=__doc__)
    p.add_argument("log", type=Path, metavar="LOG", help="a shipnav MCAP log")
    p.add_argument("--tum", type=Path, required=True, metavar="DIR", help="directory for the .tum files")
    p.add_argument("--max-diff", type=float, default=0.01, metavar="S", help="APE stamp association tolerance (default 0.01, evo's)")
    p.add_argument("--force", action="store_true", help="overwrite existing .tum files")
    p.add_argument(
        "--reference",
        metavar="TOPIC",
        help="also write this track of the log as reference_quad.tum and give the APE of estimate_quad against it: "
        "ekf2 (PX4's EKF2), vehicle_global_position, or a ROS log's nav_msgs/Odometry topic",
    )
    add_allow_damaged(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import math

    from shipnav.commands._outputs import check_folder, owned
    from shipnav.errors import UsageError
    from shipnav.evaluation.export import DEFAULT_TOPICS, REFERENCE_STEM, export_tum
    from shipnav.io.reference import locate_reference

    if not (math.isfinite(args.max_diff) and args.max_diff >= 0.0):
        raise UsageError(f"--max-diff must be a finite number of seconds >= 0; got {args.max_diff}")
    if args.reference is not None:
        locate_reference(args.log, args.reference)  # before any file is written
    stems = [*DEFAULT_TOPICS.values(), "truth_relative", REFERENCE_STEM]
    check_folder(args.tum, names=[f"{stem}.tum" for stem in stems], option="--tum")  # existing files: export_tum (--force)
    if args.log.resolve().parent == args.tum.resolve() and args.log.stem in stems and args.log.suffix == ".tum":
        raise UsageError(f"{args.log}: is the input and one of the outputs in {args.tum}; the input is never modified")
    with owned([args.tum]):
        result = export_tum(
            args.log, args.tum, force=args.force, max_diff_s=args.max_diff, allow_damaged=args.allow_damaged, reference=args.reference
        )
    if result.status is not None:
        print_status("export", result.status.lines())
    for topic in result.missing:
        print(f"shipnav export: warning: {args.log}: no topic {topic}", file=sys.stderr)
    for path in result.files:
        print(path)
    if args.reference is not None and "estimate_quad" not in result.ape:
        why = "the log has no /estimate/quad" if "/estimate/quad" in result.missing else f"no stamps within --max-diff {args.max_diff} s"
        print(f"shipnav export: warning: {args.log}: no APE against the reference {args.reference}: {why}", file=sys.stderr)
    for name, ape in result.ape.items():
        print(f"APE {name}: rmse {ape.rmse:.4f} m, mean {ape.mean:.4f}, median {ape.median:.4f}, max {ape.max:.4f} ({ape.n} pairs)")
    return 0
