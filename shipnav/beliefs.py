"""The boundary between the world and the vehicle's beliefs in a :class:`~shipnav.config.Scenario`.

A scenario holds both (``docs/beliefs.md``):

- the **world**, what is true, read only by the simulator: :data:`WORLD_SECTIONS` and the
  synthetic detector's keys of ``[tag]`` (:data:`WORLD_TAG_KEYS`);
- the **beliefs**, what the vehicle assumes, read by the controllers and the estimators:
  :data:`BELIEF_SECTIONS` (``[vehicle]`` the nominal vehicle, ``[estimator.sensors]``,
  ``[estimator.ekf]`` and ``[estimator.fgo]`` the sensor and motion models, ``[control]`` and
  ``[mission]``);
- the **shared geometry**, the same for both (the vehicle is calibrated): :data:`SHARED_SECTIONS`,
  ``[datum]``, ``[camera]`` (calibration and mount), ``[tag]`` ``family`` and ``pad`` (the pad's tag
  layout), ``[inner_loop]`` (the autopilot's own settings, which the mission saturates its commands
  with), ``[touchdown]`` and ``[scenario]``.

:func:`belief_view` is what the estimators and the mission are handed: the scenario with every
world section withheld, so that reading one (``scenario.gps.noise_std_m``) raises
:class:`BoundaryError` at once instead of returning a value. :func:`world_view` is what the
simulator is handed: the beliefs withheld the same way. :func:`belief_assignments` checks a belief
file (``shipnav estimate --config``).
"""

from __future__ import annotations

import copy
import dataclasses
from typing import Any

from shipnav.config import (
    BaroConfig,
    ControlConfig,
    EstimatorConfig,
    GpsConfig,
    ImuConfig,
    InitialConfig,
    MissionConfig,
    QuadrotorConfig,
    Scenario,
    ShipConfig,
    SimConfig,
    TagConfig,
    VehicleConfig,
    WindConfig,
)
from shipnav.errors import ConfigError

__all__ = [
    "BELIEF_SECTIONS",
    "SHARED_SECTIONS",
    "WORLD_SECTIONS",
    "WORLD_TAG_KEYS",
    "BoundaryError",
    "belief_assignments",
    "belief_view",
    "world_view",
]

WORLD_SECTIONS: dict[str, type] = {
    "quadrotor": QuadrotorConfig,
    "ship": ShipConfig,
    "wind": WindConfig,
    "imu": ImuConfig,
    "gps": GpsConfig,
    "ship_gps": GpsConfig,
    "baro": BaroConfig,
    "initial": InitialConfig,
    "sim": SimConfig,
}
BELIEF_SECTIONS: dict[str, type] = {
    "vehicle": VehicleConfig,
    "estimator": EstimatorConfig,
    "control": ControlConfig,
    "mission": MissionConfig,
}
SHARED_SECTIONS = ("scenario", "datum", "camera", "inner_loop", "touchdown")
SHARED_TAG_KEYS = ("family", "pad")
WORLD_TAG_KEYS = tuple(f.name for f in dataclasses.fields(TagConfig) if f.name not in SHARED_TAG_KEYS)

_BELIEF_SECTION_HINT = {
    "quadrotor": "[vehicle]",
    "imu": "[estimator.sensors]",
    "gps": "[estimator.sensors] gps_*",
    "ship_gps": "[estimator.sensors] ship_gps_*",
    "baro": "[estimator.sensors] baro_*",
    "tag": "[estimator.sensors] tag_* (fgo) or [estimator.ekf] tag_* (ekf)",
    "ship": "[estimator.fgo] (pad_offset_M_m, deck_tilt_*, deck_heave_*)",
}


# where a withheld section's settings are read instead, on each side of the boundary
_WORLD_SECTION_HINT = {
    **_BELIEF_SECTION_HINT,
    "wind": "[estimator.wind] (the estimators estimate the wind from the drag of [vehicle])",
    "initial": "no belief (the estimators initialise from their first measurements)",
    "sim": "no belief (it is the simulator's own)",
}
_BELIEF_SECTION_WORLD = {
    "vehicle": "[quadrotor]",
    "estimator": "[imu], [gps], [ship_gps], [baro], [tag] and [ship.deck]",
    "control": "no world counterpart (the simulated autopilot flies [inner_loop])",
    "mission": "no world counterpart (the simulator does not fly the mission)",
}


class BoundaryError(RuntimeError):
    """A component read a section on the far side of the world/beliefs boundary: a bug in shipnav, not in its input.

    Not an :class:`AttributeError` (``getattr(section, key, default)`` would turn it back into a
    silent default) and not a :class:`~shipnav.errors.ShipnavError` (it is no user mistake).
    """


class _Withheld:
    """A section a view withholds: reading any of its settings raises :class:`BoundaryError`, its ``shared`` keys excepted."""

    __slots__ = ("_message", "_section", "_shared")

    def __init__(self, section: str, message: str, shared: tuple[tuple[str, Any], ...] = ()) -> None:
        object.__setattr__(self, "_section", section)
        object.__setattr__(self, "_message", message)
        object.__setattr__(self, "_shared", shared)

    def __getattr__(self, key: str) -> Any:
        if key.startswith("__"):  # protocol look-ups (copy, pickle, numpy) find nothing, as on any object
            raise AttributeError(key)
        for name, value in self._shared:
            if name == key:
                return value
        raise BoundaryError(f"{self._section}.{key}: {self._message}")

    def __setattr__(self, key: str, value: Any) -> None:
        raise dataclasses.FrozenInstanceError(f"cannot assign to field {key!r}")

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, _Withheld):
            return NotImplemented
        return (self._section, self._shared) == (other._section, other._shared)

    def __hash__(self) -> int:
        return hash((self._section, self._shared))

    def __repr__(self) -> str:
        return f"<[{self._section}] withheld{': ' + ', '.join(k for k, _ in self._shared) + ' shared' if self._shared else ''}>"

    def __reduce__(self) -> tuple[Any, ...]:
        return (_Withheld, (self._section, self._message, self._shared))

    def __copy__(self) -> _Withheld:
        return self

    def __deepcopy__(self, memo: dict[int, Any]) -> _Withheld:
        return self


def _with(scenario: Scenario, **sections: Any) -> Scenario:
    """``scenario`` with these sections swapped in, without the cross-section checks (they read both sides; ``scenario`` passed them)."""
    view = copy.copy(scenario)
    for name, value in sections.items():
        object.__setattr__(view, name, value)
    return view


def belief_view(scenario: Scenario) -> Scenario:
    """``scenario`` as the vehicle knows it: the beliefs and the shared geometry; each world section withheld (reading it raises)."""
    world: dict[str, Any] = {
        name: _Withheld(
            name,
            f"[{name}] is a world section (what the simulator draws), withheld below the simulator; "
            f"the vehicle's belief is {_WORLD_SECTION_HINT[name]} (docs/beliefs.md)",
        )
        for name in WORLD_SECTIONS
    }
    world["tag"] = _Withheld(
        "tag",
        f"the synthetic detector's keys of [tag] are world settings, withheld below the simulator (only {' and '.join(SHARED_TAG_KEYS)} "
        f"are shared); the vehicle's belief is {_WORLD_SECTION_HINT['tag']} (docs/beliefs.md)",
        tuple((k, getattr(scenario.tag, k)) for k in SHARED_TAG_KEYS),
    )
    return _with(scenario, **world)


def world_view(scenario: Scenario) -> Scenario:
    """``scenario`` as the simulator knows it: the world and the shared geometry; each belief section withheld (reading it raises)."""
    return _with(
        scenario,
        **{
            name: _Withheld(
                name,
                f"[{name}] is a belief section (what the vehicle assumes), withheld from the simulator; "
                f"the truth is {_BELIEF_SECTION_WORLD[name]} (docs/beliefs.md)",
            )
            for name in BELIEF_SECTIONS
        },
    )


def belief_assignments(data: dict[str, Any], source: str) -> tuple[tuple[str, Any], ...]:
    """The ``(dotted key, value)`` assignments of a parsed belief file (a TOML of belief sections only).

    A world key (``[gps] noise_std_m``, ``[tag] position_noise_std_m``, ...) is an error naming it
    and where the belief goes instead; so is a table of tables (``[[tag.pad]]``: give the pad
    layout with the scenario).
    """
    out: list[tuple[str, Any]] = []

    def walk(prefix: str, value: Any) -> None:
        if isinstance(value, dict):
            for k, v in value.items():
                walk(f"{prefix}.{k}", v)
        elif isinstance(value, list) and value and all(isinstance(v, dict) for v in value):
            raise ConfigError(f"{source}: [[{prefix}]]: a belief file holds values, not tables of tables; give it with --scenario")
        else:
            out.append((prefix, value))

    for section, value in data.items():
        if section in WORLD_SECTIONS or section == "tag":
            keys = sorted(value) if isinstance(value, dict) else []
            key = next((k for k in keys if section != "tag" or k in WORLD_TAG_KEYS), None)
            if section == "tag" and key is None:
                raise ConfigError(f"{source}: [tag] {', '.join(keys)}: the pad layout is shared geometry; give it with --scenario")
            where = f"[{section}] {key}" if key is not None else f"[{section}]"
            raise ConfigError(
                f"{source}: {where} is a world setting (what the simulator draws), not a belief; "
                f"the estimators' belief goes in {_BELIEF_SECTION_HINT.get(section, 'a belief section')}"
            )
        if section not in BELIEF_SECTIONS and section not in SHARED_SECTIONS:
            allowed = ", ".join(f"[{s}]" for s in (*BELIEF_SECTIONS, *SHARED_SECTIONS))
            raise ConfigError(f"{source}: unknown section [{section}]; a belief file may hold {allowed}")
        if not isinstance(value, dict):
            raise ConfigError(f"{source}: {section} must be a table; got {value!r}")
        walk(section, value)
    return tuple(out)
