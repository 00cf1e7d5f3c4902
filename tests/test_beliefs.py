"""The boundary between the world and the vehicle's beliefs (shipnav.beliefs)."""

from __future__ import annotations

import ast
import dataclasses
import re
from pathlib import Path

import pytest

from shipnav.beliefs import BELIEF_SECTIONS, WORLD_SECTIONS, BoundaryError, belief_assignments, belief_view, world_view
from shipnav.config import Scenario
from shipnav.control.mission import Mission
from shipnav.errors import ConfigError
from shipnav.estimation.base import create_estimator
from shipnav.estimation.graph.noise import deck_point_M_m
from shipnav.overrides import apply_override
from shipnav.sim.world import World

PACKAGE = Path(__file__).resolve().parents[1] / "shipnav"

# world-only settings: what the simulator draws and flies (the grid of docs/mismatch.md and more)
WORLD_CHANGES = [
    ("gps.noise_std_m", [1.0, 2.0]),
    ("gps.bias_std_m", [7.0, 2.0]),
    ("gps.bias_tau_s", 100.0),
    ("ship_gps.noise_std_m", [1.0, 2.0]),
    ("imu.rate_hz", 200.0),
    ("imu.accel_noise_std_mps2", 0.1),
    ("imu.gyro_noise_std_radps", 0.01),
    ("imu.attitude_noise_std_deg", 1.0),
    ("imu.yaw_noise_std_deg", 2.0),
    ("tag.position_noise_std_m", 0.06),
    ("tag.attitude_noise_std_deg", 2.0),
    ("tag.latency_s", 0.1),
    ("quadrotor.mass_kg", 1.8),
    ("quadrotor.drag_coeff_Q", [0.06, 0.06, 0.12]),
    ("quadrotor.inertia_kgm2", [0.012, 0.012, 0.024]),
    ("ship.deck.roll_period_s", 11.7),
    ("ship.deck.pitch_period_s", 6.5),
    ("ship.deck.pad_offset_M_m", [1.0, -15.0, 4.0]),
    ("ship.turn_rate_dps", 0.6),
    ("wind.mean_E_mps", [6.0, -8.0, 0.0]),
]
BELIEF_CHANGES = [
    ("vehicle.mass_kg", 1.8),
    ("estimator.sensors.gps_noise_std_m", [1.0, 2.0]),
    ("estimator.sensors.tag_position_noise_std_m", 0.06),
    ("estimator.fgo.pad_offset_M_m", [1.0, -15.0, 4.0]),
    ("estimator.ekf.tag_position_std_m", 0.06),
    ("mission.descent_rate_mps", 0.3),
]


def _inputs(sc: Scenario) -> dict[str, Scenario]:
    """What each controller and estimator is handed for ``sc``."""
    return {
        "ekf": create_estimator("ekf", sc).scenario,
        "fgo": create_estimator("fgo", sc).builder.scenario,
        "fgo-batch": create_estimator("fgo-batch", sc).builder.scenario,
        "mission": Mission(sc).scn,
    }


@pytest.mark.parametrize(("key", "value"), WORLD_CHANGES)
def test_a_world_setting_changes_no_estimator_or_controller_input(key: str, value: object) -> None:
    base = Scenario()
    changed = apply_override(base, key, value)
    assert changed != base
    assert _inputs(changed) == _inputs(base)
    assert World(changed, 0).scenario != World(base, 0).scenario  # the simulator does see it


@pytest.mark.parametrize(("key", "value"), BELIEF_CHANGES)
def test_a_belief_changes_no_world(key: str, value: object) -> None:
    base = Scenario()
    changed = apply_override(base, key, value)
    assert World(changed, 0).scenario == World(base, 0).scenario
    assert world_view(changed) == world_view(base)
    assert belief_view(changed) != belief_view(base)


def test_reading_across_the_boundary_raises() -> None:
    """Below the simulator a world setting is an error at once, not its default; the simulator cannot read a belief."""
    sc = apply_override(Scenario(), "gps.noise_std_m", [1.0, 2.0])
    inputs = _inputs(sc)
    for name, view in [*inputs.items(), ("belief_view", belief_view(sc))]:
        with pytest.raises(BoundaryError, match=r"^gps\.noise_std_m: \[gps\] is a world section.*\[estimator\.sensors\] gps_"):
            view.gps.noise_std_m  # noqa: B018
        with pytest.raises(BoundaryError, match=r"^tag\.latency_s: .*world settings"):
            view.tag.latency_s  # noqa: B018
        with pytest.raises(BoundaryError, match=r"^quadrotor\.mass_kg: .*\[vehicle\]"):
            getattr(view.quadrotor, "mass_kg", 1.5)  # a default cannot swallow it
        assert (view.tag.family, view.tag.pad) == (sc.tag.family, sc.tag.pad), name  # the shared geometry stays readable
        assert view.estimator == sc.estimator and view.camera == sc.camera, name
    assert belief_view(belief_view(sc)) == belief_view(sc)
    world = World(apply_override(Scenario(), "vehicle.mass_kg", 1.8), 0).scenario
    with pytest.raises(BoundaryError, match=r"^vehicle\.mass_kg: \[vehicle\] is a belief section.*\[quadrotor\]"):
        world.vehicle.mass_kg  # noqa: B018
    with pytest.raises(BoundaryError, match=r"^estimator\.sensors: "):
        world.estimator.sensors  # noqa: B018
    assert world.quadrotor == Scenario().quadrotor


def test_a_belief_reaches_its_estimator() -> None:
    """The beliefs are read: the deck point of the fgo's motion prior follows its own pad offset, not the world's."""
    sc = apply_override(Scenario(), "ship.deck.pad_offset_M_m", [2.0, -20.0, 7.0])
    assert deck_point_M_m(create_estimator("fgo", sc).builder.scenario) == pytest.approx([0.0, 0.0, -5.0])
    sc = apply_override(sc, "estimator.fgo.pad_offset_M_m", [2.0, -20.0, 7.0])
    assert deck_point_M_m(create_estimator("fgo", sc).builder.scenario) == pytest.approx([-2.0, 0.0, -7.0])
    heavy = apply_override(Scenario(), "vehicle.mass_kg", 1.8)
    assert Mission(heavy).mass == 1.8 and Mission(apply_override(Scenario(), "quadrotor.mass_kg", 1.8)).mass == 1.5


def test_the_views_partition_the_scenario() -> None:
    """Every section is world, belief or shared, and the beliefs default to the paper's values, not the world's."""
    names = {f.name for f in dataclasses.fields(Scenario)}
    from shipnav.beliefs import SHARED_SECTIONS

    assert names == set(WORLD_SECTIONS) | set(BELIEF_SECTIONS) | set(SHARED_SECTIONS) | {"tag"}
    sc = Scenario()
    s, q = sc.estimator.sensors, sc.quadrotor
    assert (sc.vehicle.mass_kg, sc.vehicle.drag_coeff_Q) == (q.mass_kg, q.drag_coeff_Q)
    assert (s.gps_noise_std_m, s.gps_bias_std_m, s.gps_bias_tau_s) == (sc.gps.noise_std_m, sc.gps.bias_std_m, sc.gps.bias_tau_s)
    assert (s.accel_noise_std_mps2, s.gyro_noise_std_radps, s.imu_rate_hz) == (
        sc.imu.accel_noise_std_mps2,
        sc.imu.gyro_noise_std_radps,
        sc.imu.rate_hz,
    )
    assert (s.tag_position_noise_std_m, s.tag_attitude_noise_std_deg) == (sc.tag.position_noise_std_m, sc.tag.attitude_noise_std_deg)
    assert sc.estimator.fgo.pad_offset_M_m == sc.ship.deck.pad_offset_M_m
    assert sc.estimator.fgo.deck_tilt_periods_s == (sc.ship.deck.pitch_period_s, sc.ship.deck.roll_period_s)


def test_belief_file_rejects_a_world_key_by_name() -> None:
    assert belief_assignments({"estimator": {"sensors": {"gps_noise_std_m": [1.0, 2.0]}}, "vehicle": {"mass_kg": 1.6}}, "b.toml") == (
        ("estimator.sensors.gps_noise_std_m", [1.0, 2.0]),
        ("vehicle.mass_kg", 1.6),
    )
    with pytest.raises(ConfigError, match=r"b\.toml: \[gps\] noise_std_m is a world setting.*\[estimator\.sensors\] gps_"):
        belief_assignments({"gps": {"noise_std_m": [1.0, 2.0]}}, "b.toml")
    with pytest.raises(ConfigError, match=r"\[tag\] latency_s is a world setting"):
        belief_assignments({"tag": {"latency_s": 0.1}}, "b.toml")
    with pytest.raises(ConfigError, match=r"\[quadrotor\] mass_kg is a world setting.*\[vehicle\]"):
        belief_assignments({"quadrotor": {"mass_kg": 1.6}}, "b.toml")
    with pytest.raises(ConfigError, match=r"unknown section \[bogus\]"):
        belief_assignments({"bogus": {"x": 1}}, "b.toml")


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module:
            out.add(node.module)
        elif isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
    return out


@pytest.mark.parametrize("package", ["control", "estimation"])
def test_controllers_and_estimators_do_not_import_the_truth_models(package: str) -> None:
    offenders = {
        str(p.relative_to(PACKAGE)): sorted(m for m in _imports(p) if m == "shipnav.models" or m.startswith("shipnav.models."))
        for p in (PACKAGE / package).rglob("*.py")
    }
    assert {p: m for p, m in offenders.items() if m} == {}


def test_io_does_not_import_vision() -> None:
    offenders = {
        str(p.relative_to(PACKAGE)): m for p in (PACKAGE / "io").rglob("*.py") for m in _imports(p) if m.startswith("shipnav.vision")
    }
    assert offenders == {}


def test_gravity_is_written_once() -> None:
    """The standard gravity's value appears once in the package, the tests and the analysis scripts: its definition."""
    root = PACKAGE.parent
    hits = [
        f"{p.relative_to(root)}:{n}"
        for folder in ("shipnav", "tests", "analysis")
        for p in (root / folder).rglob("*.py")
        for n, line in enumerate(p.read_text(encoding="utf-8").splitlines(), 1)
        if re.search(r"9\.81(?!\d)|9\.80665", line)
    ]
    assert hits == ["shipnav/frames.py:" + str(_gravity_line(root / "shipnav" / "frames.py"))]


def _gravity_line(frames: Path) -> int:
    return next(n for n, line in enumerate(frames.read_text(encoding="utf-8").splitlines(), 1) if line.startswith("GRAVITY_MPS2 ="))


def _small_log(path: Path) -> None:
    import importlib.util
    import sys

    from shipnav.io.mcap_log import LogWriter

    spec = importlib.util.spec_from_file_location("graph_synth", Path(__file__).parent / "estimation" / "graph" / "conftest.py")
    synth = importlib.util.module_from_spec(spec)
    sys.modules["graph_synth"] = synth  # dataclasses need their module registered
    spec.loader.exec_module(synth)
    run = synth.make_run(Scenario(), seed=7, duration_s=4.0)
    with LogWriter(path) as w:
        for r in run.records:
            w.write(r)


def test_estimate_config_with_a_world_section_is_a_one_line_error(tmp_path, capsys) -> None:
    from shipnav.cli import main

    log, beliefs = tmp_path / "in.mcap", tmp_path / "beliefs.toml"
    _small_log(log)
    beliefs.write_text("[vehicle]\nmass_kg = 1.6\n\n[gps]\nnoise_std_m = [1.0, 2.0]\n")
    assert main(["estimate", str(log), "-e", "ekf", "--config", str(beliefs), "-o", str(tmp_path / "o.mcap"), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "beliefs.toml: [gps] noise_std_m is a world setting" in err and "Traceback" not in err
    assert not (tmp_path / "o.mcap").exists()


@pytest.mark.slow
def test_estimate_config_sets_the_beliefs(tmp_path) -> None:
    """The belief file reaches the estimator: a GPS believed 10x noisier gives other estimates, the same file twice the same."""
    import numpy as np

    from shipnav.cli import main
    from shipnav.io.mcap_log import read_records
    from shipnav.records import NavEstimate

    log = tmp_path / "in.mcap"
    _small_log(log)
    beliefs = tmp_path / "beliefs.toml"
    beliefs.write_text("[estimator.sensors]\ngps_noise_std_m = [5.0, 10.0]\nship_gps_noise_std_m = [5.0, 10.0]\n")
    out = {}
    for name, extra in (("plain", []), ("noisy", ["--config", str(beliefs)]), ("again", ["--config", str(beliefs)])):
        path = tmp_path / f"{name}.mcap"
        assert main(["estimate", str(log), "-e", "ekf", *extra, "-o", str(path), "--no-progress"]) == 0
        out[name] = np.array([e.p_E_Q for e in read_records(path) if isinstance(e, NavEstimate)])
    assert out["noisy"].shape == out["plain"].shape
    assert np.max(np.abs(out["noisy"] - out["plain"])) > 1e-3
    np.testing.assert_array_equal(out["noisy"], out["again"])
