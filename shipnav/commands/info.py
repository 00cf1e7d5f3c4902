"""``shipnav info LOG [--json]``: what a log holds, like ``ros2 bag info``.

LOG is an ``.mcap`` file (shipnav's or any ROS 2 writer's, also a ``.partial`` file left
by a killed run), a rosbag2 directory (sqlite3 or MCAP storage), a ROS 1 ``.bag`` or a PX4
ULog. A damaged log (truncated, a corrupt chunk, written by an interrupted run) is listed
as far as it can be read, then reported on stderr with exit code 2 (0 with
``--allow-damaged``). Topics whose message definition cannot be parsed are named with
the reason.
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import json
import sys

from shipnav.errors import UsageError
from shipnav.io.mcap_log import LogInfo, log_info
from shipnav.io.ulog import UlogInfo, is_ulog, ulog_info
from shipnav.records import NS_PER_S

__all__ = [
    "ALLOW_DAMAGED_HELP",
    "add_allow_damaged",
    "add_parser",
    "format_info",
    "format_ulog_extras",
    "print_status",
    "run",
]

_EPOCH_2000_NS = 946_684_800 * NS_PER_S  # stamps after 2000-01-01 are wall-clock times


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "info", help="summarise a log (ROS 1 bag, rosbag2, MCAP, PX4 ULog): topics, types, counts, rates", description=__doc__
    )
    parser.add_argument("log", metavar="LOG", help="a ROS 1 .bag, a rosbag2 directory, an .mcap file or a PX4 .ulg")
    parser.add_argument("--json", action="store_true", help="print the summary as JSON")
    add_allow_damaged(parser)
    parser.set_defaults(func=run)


ALLOW_DAMAGED_HELP = (
    "use a damaged log (truncated, a corrupt chunk, written by an interrupted run, a .partial) as far as it can be read, "
    "with a warning and the status in the outputs; without it such a log is an error (exit 2)"
)


def add_allow_damaged(parser: argparse.ArgumentParser) -> None:
    """The ``--allow-damaged`` flag every command that reads a log takes (docs/logs.md, "Damaged logs")."""
    parser.add_argument("--allow-damaged", action="store_true", help=ALLOW_DAMAGED_HELP)


def print_status(command: str, lines: list[str] | tuple[str, ...]) -> None:
    """The status lines of a log read (what could not be read, topics skipped) on stderr, as warnings."""
    for line in lines:
        print(f"shipnav {command}: warning: {line}", file=sys.stderr)


def _stamp(ns: int | None) -> str:
    if ns is None:
        return "-"
    seconds = f"{ns // NS_PER_S}.{ns % NS_PER_S:09d}"
    if ns < _EPOCH_2000_NS:
        return f"{seconds} s"
    utc = datetime.datetime.fromtimestamp(ns // NS_PER_S, tz=datetime.UTC)
    return f"{utc:%Y-%m-%d %H:%M:%S}.{ns % NS_PER_S:09d} UTC ({seconds})"


def _size(n: int) -> str:
    value = float(n)
    for unit in ("B", "KiB", "MiB", "GiB"):
        if value < 1024.0 or unit == "GiB":
            return f"{n} B" if unit == "B" else f"{value:.1f} {unit}"
        value /= 1024.0
    return f"{n} B"


def format_info(info: LogInfo | UlogInfo) -> str:
    """The text ``shipnav info`` prints."""
    lines = [
        f"Files:        {info.paths[0]}",
        *[f"              {p}" for p in info.paths[1:]],
        f"Size:         {_size(info.size_bytes)}",
        f"Duration:     {info.duration_ns / NS_PER_S:.9f} s",
        f"Start:        {_stamp(info.start_ns)}",
        f"End:          {_stamp(info.end_ns)}",
        f"Messages:     {info.message_count}",
        f"Format:       {info.format}",
        f"Truncated:    {'yes' if info.truncated else 'no'}",
        *[f"              {problem}" for problem in info.problems],
        *[f"Skipped:      {t}: {why}" for t, why in info.skipped_topics.items()],
        "Topics:",
    ]
    if info.topics:
        name_w = max(len(n) for n in info.topics)
        type_w = max(len(t.msgtype) for t in info.topics.values())
        count_w = max(len(str(t.count)) for t in info.topics.values())
        for name, t in info.topics.items():
            rate = "-" if t.rate_hz is None else f"{t.rate_hz:.3f} Hz"
            lines.append(f"  {name:<{name_w}}  {t.msgtype:<{type_w}}  {t.count:>{count_w}}  {rate}")
    else:
        lines.append("  (none)")
    return "\n".join(lines)


def format_ulog_extras(info: UlogInfo) -> str:
    """What ``shipnav info`` adds for a PX4 ULog: the origin of E, instances, dropouts, parameters and logged messages."""
    d = info.datum
    lines = [
        "Datum:        " + ("-" if d is None else f"lat {d.lat_deg:.7f} deg, lon {d.lon_deg:.7f} deg, alt {d.alt_m:.3f} m (EKF2 origin)"),
        f"Instances:    {', '.join(n for n, i in info.instances.items() if i > 0) or 'none beyond 0'}",
        f"Dropouts:     {len(info.dropouts)} ({sum(ms for _, ms in info.dropouts)} ms)",
        f"Parameters:   {len(info.parameters)} ({len(info.changed_parameters)} changed during the log)",
        f"Log messages: {len(info.logged_messages)}",
        *[f"  {_stamp(t)}  {level:<7}  {text.strip()}" for t, level, text in info.logged_messages],
    ]
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    if not args.log:
        raise UsageError("LOG must not be empty")
    info = dataclasses.replace(ulog_info(args.log), format="ulog") if is_ulog(args.log) else log_info(args.log)
    if args.json:
        print(json.dumps(info.to_dict(), indent=2))
    else:
        print(format_info(info))
        if isinstance(info, UlogInfo):
            print(format_ulog_extras(info))
    for topic, why in info.skipped_topics.items():
        print(f"shipnav info: warning: {args.log}: topic {topic} skipped: {why}", file=sys.stderr)
    if info.truncated:
        level = "warning" if args.allow_damaged else "error"
        print(f"shipnav info: {level}: truncated log: {'; '.join(info.problems)}", file=sys.stderr)
        return 0 if args.allow_damaged else 2
    return 0
