"""``shipnav estimate LOG --estimator NAME -o OUT.mcap``: re-run an estimator over a recorded log.

Reads the measurements of LOG (anything ``shipnav info`` reads: a ROS 1 bag, a rosbag2
directory, an MCAP file or a PX4 ULog; map topic names with ``--topic imu=/mavros/imu/data``
or ``--topic-map NAME|FILE``, a preset or a TOML file of ``role = "/topic"`` lines) and writes the estimator's estimates (Odometry
for quadrotor and ship, PoseWithCovarianceStamped for the relative pose, the biases in
``/estimate/nav``) and its events to OUT. LOG is never modified. With ``--redetect`` the tags
are detected again on LOG's camera images (the new detections are fed to the estimator and
written to OUT).
"""

from __future__ import annotations

import argparse
import contextlib
import sys
from pathlib import Path

from shipnav.commands._inputs import add_belief_file, add_log_inputs, belief_file, imu_rotation, topic_map
from shipnav.commands._outputs import check_file, owned
from shipnav.commands.info import add_allow_damaged
from shipnav.errors import ShipnavError, UsageError
from shipnav.evaluation.offline import OfflineResult, run_estimator_over_log
from shipnav.overrides import parse_overrides

__all__ = ["add_parser", "format_result", "run"]


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("estimate", help="run an estimator over a recorded log, write its estimates", description=__doc__)
    parser.add_argument("log", metavar="LOG", help="a ROS 1 .bag, a rosbag2 directory, an .mcap file or a PX4 .ulg")
    parser.add_argument("--estimator", "-e", required=True, metavar="NAME", help="estimator name (ekf, fgo, fgo-batch, ...)")
    parser.add_argument("-o", "--output", required=True, metavar="OUT.mcap", help="the new log to write")
    parser.add_argument("--scenario", metavar="NAME|FILE", help="sensor models to assume (default: the one recorded in LOG)")
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a scenario key on top of --scenario or the recorded one, e.g. estimator.fgo.lag_s=3.0 (TOML value; repeatable)",
    )
    add_belief_file(parser)
    add_log_inputs(parser)
    parser.add_argument("--rate", type=float, default=20.0, metavar="HZ", help="estimate output rate (default 20)")
    parser.add_argument("--force", action="store_true", help="overwrite OUT if it exists")
    parser.add_argument(
        "--redetect", action="store_true", help="detect the tags again on the log's camera images instead of reading its detections"
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_allow_damaged(parser)
    parser.set_defaults(func=run)


def format_result(r: OfflineResult) -> str:
    speed = r.log_duration_s / r.wall_s if r.wall_s > 0 else float("inf")
    events = ", ".join(f"{k} {v}" for k, v in sorted(r.event_counts.items())) or "none"
    redetected = f"\nredetected: {r.n_redetected_tags} tags in {r.n_redetected_frames} images" if r.n_redetected_frames else ""
    return (
        f"{r.estimator}: {r.n_estimates} estimates from {r.n_measurements} measurements "
        f"({r.log_duration_s:.1f} s of log in {r.wall_s:.1f} s, {speed:.1f}x real time) -> {r.output}\nevents: {events}{redetected}"
    )


def _check_estimator(name: str) -> None:
    """An estimator that reads the truth (``truth``) has nothing to read here: estimate feeds measurements only."""
    from shipnav.config import Scenario
    from shipnav.estimation.base import create_estimator

    if getattr(create_estimator(name, Scenario()), "uses_truth", False):
        raise UsageError(f"--estimator {name}: reads the truth records, which estimate does not feed it (it would give no estimates)")


def _inode(path: Path) -> tuple[int, int] | None:
    try:
        st = path.stat()
    except OSError:
        return None
    return st.st_dev, st.st_ino


def run(args: argparse.Namespace) -> int:
    if not args.rate > 0.0 or args.rate == float("inf"):
        raise UsageError(f"--rate must be a finite number of Hz > 0; got {args.rate}")
    if Path(args.output).exists() and Path(args.output).resolve() == Path(args.log).resolve():
        raise UsageError(f"{args.output}: is the input log; the input is never modified, choose another -o")
    output = check_file(args.output, force=args.force, option="-o")
    if args.scenario and Path(args.scenario).is_file() and output.exists() and output.resolve() == Path(args.scenario).resolve():
        raise UsageError(f"{output}: is the --scenario file; the input is never modified")
    if args.config and Path(args.config).is_file() and output.exists() and output.resolve() == Path(args.config).resolve():
        raise UsageError(f"{output}: is the --config file; the input is never modified")
    _check_estimator(args.estimator)
    overrides = (*belief_file(args.config), *parse_overrides(args.set))
    before = _inode(output)
    with owned([output]):
        try:
            return _run(args, topic_map(args), overrides)
        except ShipnavError:  # a user mistake found during the run: leave nothing that blocks the rerun
            if _inode(output) != before:
                with contextlib.suppress(OSError):
                    output.unlink()
            raise


def _run(args: argparse.Namespace, roles: dict[str, str], overrides: tuple) -> int:
    bar = None
    progress = None
    if not args.no_progress and sys.stderr.isatty():
        from tqdm import tqdm

        bar = tqdm(total=0, unit="msg", desc=args.estimator, file=sys.stderr)

        def progress(done: int, total: int) -> None:
            bar.total = total
            bar.n = done
            bar.refresh()

    try:
        result = run_estimator_over_log(
            args.log,
            args.estimator,
            args.output,
            scenario=args.scenario,
            topic_map=roles,
            imu_rotation=imu_rotation(args),
            rate_hz=args.rate,
            force=args.force,
            progress=progress,
            redetect=args.redetect,
            overrides=overrides,
            allow_damaged=args.allow_damaged,
        )
    finally:
        if bar is not None:
            bar.close()
    for w in result.warnings:
        print(f"shipnav estimate: warning: {w}", file=sys.stderr)
    print(format_result(result))
    return 0
