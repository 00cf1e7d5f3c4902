"""Out-of-range or inconsistent world parameters fail at load, naming file, key, value and range."""

from __future__ import annotations

import pytest

from shipnav.errors import ConfigError
from shipnav.io.scenario import parse_scenario


@pytest.mark.parametrize(
    ("table", "key", "value", "pattern"),
    [
        ("quadrotor", "mass_kg", 0.0, r"bad\.toml: \[quadrotor\] mass_kg must be > 0.0; got 0.0"),
        ("imu", "rate_hz", -10.0, r"bad\.toml: \[imu\] rate_hz must be > 0.0; got -10.0"),
        ("gps", "noise_std_m", [-0.5, 1.0], r"bad\.toml: \[gps\] noise_std_m must be >= 0.0; got \[-0.5, 1.0\]"),
        ("tag", "position_noise_std_m", -0.01, r"\[tag\] position_noise_std_m must be >= 0.0; got -0.01"),
        ("camera", "hfov_deg", 180.0, r"\[camera\] hfov_deg must be > 0.0 and < 180.0; got 180.0"),
        ("camera", "hfov_deg", 0.0, r"\[camera\] hfov_deg must be > 0.0 and < 180.0; got 0.0"),
        ("sim", "truth_rate_hz", 0.0, r"\[sim\] truth_rate_hz must be > 0.0; got 0.0"),
        ("quadrotor", "foot_radius_m", -0.1, r"\[quadrotor\] foot_radius_m must be >= 0.0"),
    ],
)
def test_bad_values_name_file_key_value_and_range(table: str, key: str, value: object, pattern: str) -> None:
    with pytest.raises(ConfigError, match=pattern):
        parse_scenario({table: {key: value}}, source="bad.toml")


def test_sea_state_outside_the_table() -> None:
    with pytest.raises(ConfigError, match=r"bad\.toml: \[ship\.deck\] sea_state must be >= 0 and <= 6; got 7"):
        parse_scenario({"ship": {"deck": {"sea_state": 7}}}, source="bad.toml")


def test_inner_loop_faster_than_physics_is_refused() -> None:
    with pytest.raises(ConfigError, match=r"bad\.toml: inner_loop\.rate_hz \(400\.0\) must be <= 1 / quadrotor\.physics_dt_s \(100\)"):
        parse_scenario({"quadrotor": {"physics_dt_s": 0.01}}, source="bad.toml")
