"""``shipnav convert LOG -o OUT.mcap``: any readable log as a ROS 2 MCAP (opens in Foxglove, evo and rosbag2).

LOG is anything ``shipnav info`` reads: a ROS 1 bag, a rosbag2 directory (sqlite3 or MCAP), an
MCAP file or a PX4 ULog. Every readable message is copied (standard types as ROS 2 definitions,
others with the log's own), and the roles a topic map names (``--topic-map mavros|px4-dds|FILE``,
``--topic ROLE=/topic``) are also written on shipnav's topics with standard types
(``/imu/data``, ``/gps/fix``...), the IMU rotated into ``base_link`` by ``/tf_static`` or
``--imu-rpy-deg``. A PX4 ULog is written as its records. LOG is never modified.
"""

from __future__ import annotations

import argparse
import sys

from shipnav.commands._inputs import add_log_inputs, imu_rotation, topic_map
from shipnav.commands.info import add_allow_damaged, print_status

__all__ = ["add_parser", "run"]


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("convert", help="write any readable log as a ROS 2 MCAP", description=__doc__)
    p.add_argument("log", metavar="LOG", help="a ROS 1 .bag, a rosbag2 directory, an .mcap file or a PX4 .ulg")
    p.add_argument("-o", "--output", required=True, metavar="OUT.mcap", help="the ROS 2 MCAP to write")
    add_log_inputs(p)
    p.add_argument("--force", action="store_true", help="overwrite OUT if it exists")
    add_allow_damaged(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from shipnav.commands._outputs import owned
    from shipnav.io.convert import convert_log

    roles, rotation = topic_map(args), imu_rotation(args)
    with owned([Path(args.output)]):  # a second run onto this name is refused until this one is done
        result = convert_log(
            args.log, args.output, topic_map=roles, imu_rotation=rotation, force=args.force, allow_damaged=args.allow_damaged
        )
    print_status("convert", result.status.lines())
    for topic, why in result.skipped.items():
        if topic not in result.status.skipped_topics:
            print(f"shipnav convert: warning: {args.log}: topic {topic} not copied: {why}", file=sys.stderr)
    for reason, n in result.dropped.items():
        print(f"shipnav convert: warning: {args.log}: {n} {reason}", file=sys.stderr)
    converted = ", ".join(f"{n} {k}" for k, n in sorted(result.converted.items())) or "none"
    print(f"{result.copied} messages copied, records converted: {converted} -> {result.output}")
    return 0
