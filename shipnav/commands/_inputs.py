"""The options of the commands that feed a log's measurements to estimators or convert them
(``estimate``, ``compare``, ``convert``): which topic holds which role, how the IMU is mounted
and, for the estimators, a belief file. Written once so the commands take them alike.
"""

from __future__ import annotations

import argparse
import tomllib
from pathlib import Path

import numpy as np

from shipnav.beliefs import belief_assignments
from shipnav.errors import ConfigError
from shipnav.io.topic_maps import preset_names, topic_map_from

__all__ = ["TOPIC_MAP_HELP", "add_belief_file", "add_log_inputs", "belief_file", "imu_rotation", "topic_map"]

TOPIC_MAP_HELP = f"a preset ({preset_names()}) or a TOML file of role = '/topic' lines"


def add_log_inputs(parser: argparse.ArgumentParser) -> None:
    """``--topic ROLE=TOPIC``, ``--topic-map NAME|FILE`` and ``--imu-rpy-deg R,P,Y``."""
    parser.add_argument("--topic", action="append", default=[], metavar="ROLE=TOPIC", help="map a role to a topic (repeatable)")
    parser.add_argument("--topic-map", metavar="NAME|FILE", help=TOPIC_MAP_HELP)
    parser.add_argument(
        "--imu-rpy-deg",
        metavar="R,P,Y",
        help="the IMU's mounting in base_link (roll, pitch, yaw in deg, as /tf_static's base_link -> imu) for a ROS log without /tf_static",
    )


def add_belief_file(parser: argparse.ArgumentParser) -> None:
    """``--config FILE``: the estimators' beliefs from a file of belief sections."""
    parser.add_argument(
        "--config",
        metavar="FILE",
        help="the estimator's beliefs from a TOML file of belief sections only ([vehicle], [estimator.*], [mission], "
        "[control], [camera], [datum]; docs/beliefs.md), on top of --scenario or the recorded one; a world section is an error",
    )


def topic_map(args: argparse.Namespace) -> dict[str, str]:
    """The role -> topic map of ``--topic-map`` with the ``--topic`` entries on top."""
    return topic_map_from(args.topic_map, args.topic)


def imu_rotation(args: argparse.Namespace) -> np.ndarray | None:
    """``R_base_imu`` of ``--imu-rpy-deg``, None without it."""
    from shipnav.io.real_sensors import imu_rotation_from_rpy_deg

    return None if args.imu_rpy_deg is None else imu_rotation_from_rpy_deg(args.imu_rpy_deg)


def belief_file(path: str | None) -> tuple[tuple[str, object], ...]:
    """The assignments of the ``--config`` belief file (none without one)."""
    if path is None:
        return ()
    try:
        data = tomllib.loads(Path(path).read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML: {exc}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{path}: cannot read: {exc}") from None
    return belief_assignments(data, path)
