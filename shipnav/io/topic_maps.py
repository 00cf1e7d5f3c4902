"""Topic maps: which topic of a log holds which role, from a shipped preset or a TOML file of ``role = "/topic"`` lines.

Presets (``--topic-map NAME``) are the TOML files in ``shipnav/io/topic_maps/``:
``mavros`` (MAVROS, ROS 1 and ROS 2) and ``px4-dds`` (PX4's uXRCE-DDS bridge, ``px4_msgs`` on
``/fmu/out/...``). ``--topic ROLE=/topic`` entries go on top of either. A preset names the
topics such a setup may have: a role whose topic is not in the log is left out. A role named in
a file or with ``--topic`` must be in the log (:attr:`TopicMap.required`).
"""

from __future__ import annotations

import os
import tomllib
from pathlib import Path

from shipnav.errors import ConfigError, UsageError
from shipnav.io.ros_convert import ROLE_TOPICS

__all__ = ["PRESETS", "TopicMap", "load_topic_map", "preset_names", "topic_map_from"]

_DIR = Path(__file__).with_name("topic_maps")
PRESETS: dict[str, Path] = {p.stem: p for p in sorted(_DIR.glob("*.toml"))}


class TopicMap(dict):
    """Role -> topic, with the roles that must be in the log (those the user named) in ``required``."""

    def __init__(self, mapping: dict[str, str] | None = None, required: set[str] | None = None) -> None:
        super().__init__(mapping or {})
        self.required: set[str] = set(self) if required is None else set(required)


def preset_names() -> str:
    """The presets, comma-separated, for help texts and errors."""
    return ", ".join(PRESETS)


def _parse(p: Path, text: str) -> dict[str, str]:
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{p}: not valid TOML: {exc}") from None
    for role, topic in data.items():
        if role not in ROLE_TOPICS:
            raise ConfigError(f"{p}: unknown role {role!r}; known roles: {', '.join(ROLE_TOPICS)}")
        if not isinstance(topic, str) or not topic.startswith("/"):
            raise ConfigError(f"{p}: {role} must be a topic name starting with '/', got {topic!r}")
    return dict(data)


def load_topic_map(name_or_path: str | os.PathLike[str]) -> dict[str, str]:
    """A preset by name, else a TOML file of ``role = "/topic"`` lines (e.g. ``imu = "/mavros/imu/data"``)."""
    key = str(name_or_path)
    if key in PRESETS:
        return _parse(PRESETS[key], PRESETS[key].read_text(encoding="utf-8"))
    p = Path(name_or_path)
    if not p.is_file():
        raise ConfigError(f"topic map {key!r}: no such file, and not a preset ({preset_names()})")
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{p}: cannot read topic map: {exc}") from None
    return _parse(p, text)


def topic_map_from(name_or_path: str | os.PathLike[str] | None, entries: list[str] | tuple[str, ...] = ()) -> TopicMap:
    """``--topic-map`` (a preset or a file, or None) with the ``--topic ROLE=/topic`` entries on top;
    a preset's roles are optional, a file's and the entries' required (:class:`TopicMap`)."""
    loaded = load_topic_map(name_or_path) if name_or_path else {}
    mapping = TopicMap(loaded, required=set() if str(name_or_path) in PRESETS else set(loaded))
    for item in entries:
        role, sep, topic = item.partition("=")
        if not sep or not role or not topic.startswith("/"):
            raise UsageError(f"--topic expects ROLE=/topic, got {item!r}")
        mapping[role] = topic
        mapping.required.add(role)
    return mapping
