import tomllib

import pytest

from shipnav.config import CameraConfig, GpsConfig, QuadrotorConfig, Scenario
from shipnav.errors import ConfigError
from shipnav.io.scenario import dump_scenario, known_scenarios, load_scenario, parse_scenario


def test_paper_scenario_holds_the_papers_numbers():
    s = load_scenario("paper")
    assert s.wind.mean_E_mps == (3.0, -4.0, 0.2)
    assert s.tag.position_noise_std_m == 0.03
    assert s.imu.heading_bias_deg == 20.0
    assert s.mission.acquisition_altitude_m == 10.0
    assert s.gps.rate_hz == 10.0 and s.ship_gps.rate_hz == 10.0


def test_dump_and_parse_round_trip():
    s = load_scenario("paper")
    assert parse_scenario(tomllib.loads(dump_scenario(s))) == s


def test_every_shipped_scenario_loads():
    names = known_scenarios()
    assert "paper" in names
    for name in names:
        assert isinstance(load_scenario(name), Scenario)


def _write(tmp_path, text):
    path = tmp_path / "s.toml"
    path.write_text(text)
    return path


def test_unknown_key_is_refused_with_file_and_table(tmp_path):
    path = _write(tmp_path, "[wind]\nmean_E_mp = [1, 2, 3]\n")
    with pytest.raises(ConfigError, match=r"s\.toml: \[wind\] unknown key 'mean_E_mp'; allowed: mean_E_mps"):
        load_scenario(path)


def test_unknown_table_is_refused(tmp_path):
    with pytest.raises(ConfigError, match=r"s\.toml: unknown key 'wnd'"):
        load_scenario(_write(tmp_path, "[wnd]\n"))


@pytest.mark.parametrize(
    ("text", "pattern"),
    [
        ("[quadrotor]\nmass_kg = 0\n", r"\[quadrotor\] mass_kg must be > 0.0; got 0.0"),
        ("[imu]\nrate_hz = -5\n", r"\[imu\] rate_hz must be > 0.0; got -5.0"),
        ("[gps]\nnoise_std_m = [-1, 1]\n", r"\[gps\] noise_std_m must be >= 0.0; got \[-1.0, 1.0\]"),
        ("[ship.deck]\nsea_state = 9\n", r"\[ship.deck\] sea_state must be >= 0 and <= 6; got 9"),
        ("[camera]\nhfov_deg = 180\n", r"\[camera\] hfov_deg must be > 0.0 and < 180.0; got 180.0"),
        ("[wind]\nmean_E_mps = [1, 2]\n", r"\[wind\] mean_E_mps must have 3 elements; got \[1, 2\]"),
        ("[wind]\ngusts = 1\n", r"\[wind\] gusts must be true or false; got 1"),
        ("[gps]\ninitial_bias_E_m = [1, 2]\n", r"\[gps\] initial_bias_E_m must have 3 elements; got \[1, 2\]"),
        (
            "[estimator.fgo]\nship_prior_point_M_m = [0, -5]\n",
            r"\[estimator.fgo\] ship_prior_point_M_m must have 3 elements; got \[0, -5\]",
        ),
        ("[ship]\ntrack = 'zigzag'\n", r"\[ship\] track must be one of constant, arc, waypoints, random_walk; got 'zigzag'"),
        ("[gps]\noutages_s = [[30, 10]]\n", r"\[gps\] outages_s intervals must be \[start, end\] with start < end"),
        ("[ship]\nspeed_mps = 6.0\n", r"ship.speed_mps \(6.0\) must be below control.approach_speed_mps \(5.0\)"),
        ("[[tag.pad]]\ntag_id = 0\nsize_m = -1\n", r"\[tag.pad\[0\]\] size_m must be > 0.0; got -1.0"),
        ("[quadrotor]\nmass_kg = 'heavy'\n", r"\[quadrotor\] mass_kg must be a number; got 'heavy'"),
    ],
)
def test_bad_values_name_file_key_value_and_range(tmp_path, text, pattern):
    with pytest.raises(ConfigError, match=r"s\.toml: " + pattern if not pattern.startswith("ship.speed") else pattern):
        load_scenario(_write(tmp_path, text))


def test_invalid_toml_and_missing_file(tmp_path):
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_scenario(_write(tmp_path, "[wind\n"))
    with pytest.raises(ConfigError, match="scenario file not found"):
        load_scenario(tmp_path / "nope.toml")
    with pytest.raises(ConfigError, match=r"unknown scenario 'nope'; known: .*paper"):
        load_scenario("nope")


def test_ranges_are_checked_in_code_too():
    with pytest.raises(ConfigError, match=r"mass_kg must be > 0\.0"):
        QuadrotorConfig(mass_kg=-1.0)
    with pytest.raises(ConfigError, match="hfov_deg"):
        CameraConfig(hfov_deg=0.0)
    with pytest.raises(ConfigError, match="rate_hz"):
        GpsConfig(rate_hz=0.0)
