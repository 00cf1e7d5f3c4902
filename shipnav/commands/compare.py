"""``shipnav compare LOG... --estimators ekf,fgo,fgo-batch --out DIR``: several estimators over the same logs.

Runs each estimator offline over each log's measurements (as ``shipnav estimate``), writes
its estimates to ``DIR/estimates/``, and compares them with the log's truth (or, with ``--reference TOPIC``, the quadrotor with that track):
``DIR/metrics.json`` (every figure, per log and pooled), ``DIR/metrics.md`` (the table) and
the plots ``compare_*.png``. A log without a topic an estimator needs is reported (topic
and estimator) and the others go on. Exit status: 0 when every run succeeded, 1 when some
failed (their errors on stderr and in ``metrics.json``), 2 when none did. An existing,
non-empty ``DIR`` is refused unless ``--force``; SIGTERM and Ctrl-C stop the workers and
leave ``DIR`` as it was.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from shipnav.commands._inputs import add_belief_file, add_log_inputs
from shipnav.commands.info import add_allow_damaged, print_status

__all__ = ["add_parser", "run"]


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("compare", help="run several estimators over the same logs; metrics, table and plots", description=__doc__)
    p.add_argument("logs", nargs="+", metavar="LOG", help="logs (any that info reads; with truth, or a --reference, for the error metrics)")
    p.add_argument("--estimators", "-e", default="ekf,fgo,fgo-batch", metavar="A,B,...", help="estimators (default ekf,fgo,fgo-batch)")
    p.add_argument("--out", "-o", type=Path, required=True, metavar="DIR", help="output directory")
    p.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1), help="worker processes, one log each (default 2)")
    p.add_argument("--rate", type=float, default=20.0, metavar="HZ", help="estimate output rate (default 20)")
    p.add_argument("--no-plots", action="store_true", help="metrics and table only")
    p.add_argument(
        "--reference",
        metavar="TOPIC",
        help="measure the quadrotor against this track of each log where there is no truth: ekf2 (PX4's EKF2, "
        "vehicle_local_position), vehicle_global_position, or a ROS log's nav_msgs/Odometry topic",
    )
    add_log_inputs(p)
    add_belief_file(p)
    add_allow_damaged(p)
    p.add_argument("--force", action="store_true", help="replace an existing, non-empty DIR (nothing of the old DIR is kept)")
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a key of each log's recorded scenario for every estimator, e.g. estimator.fgo.lag_s=3.0 (TOML value; repeatable)",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from shipnav.commands._inputs import belief_file, imu_rotation, topic_map
    from shipnav.commands._outputs import owned
    from shipnav.errors import UsageError
    from shipnav.evaluation.compare import compare_logs
    from shipnav.evaluation.sweep import parse_estimators
    from shipnav.evaluation.workers import Terminated, signals_stop
    from shipnav.overrides import parse_overrides

    if args.workers < 1:
        raise UsageError(f"--workers must be >= 1, got {args.workers}")
    estimators = parse_estimators(args.estimators)
    try:
        with signals_stop(), owned([args.out]):
            result = compare_logs(
                args.logs,
                estimators,
                args.out,
                workers=args.workers,
                rate_hz=args.rate,
                plots=not args.no_plots,
                overrides=(*belief_file(args.config), *parse_overrides(args.set)),
                replace=args.force,
                allow_damaged=args.allow_damaged,
                reference=args.reference,
                topic_map=topic_map(args),
                imu_rotation=imu_rotation(args),
            )
    except Terminated:
        print(f"shipnav compare: stopped by SIGTERM; {args.out} is as it was before this run", file=sys.stderr)
        return 143
    for log in result.metrics["logs"]:
        status = log.get("input_status") or {}
        if not status.get("complete", True):
            print_status("compare", [f"damaged log: {'; '.join(status['problems'])}; used {status['read_s']:.1f} s of log"])
    for err in result.errors:
        print(f"shipnav compare: error: {err}", file=sys.stderr)
    print(result.table_markdown, end="")
    print()
    for path in result.files:
        print(path)
    n_runs = len(args.logs) * len(estimators)
    n_ok = sum(1 for log in result.metrics["logs"] for r in log.get("runs", {}).values() if r.get("status") == "ok")
    print(f"{n_ok} of {n_runs} runs in {result.wall_s:.1f} s")
    if n_ok == 0:
        return 2
    return 1 if result.errors or n_ok < n_runs else 0
