"""Ship track and deck motion: pose/velocity consistency, RMS against the wave spectrum."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from shipnav.config import DeckMotionConfig, ShipConfig
from shipnav.frames import rot_x, rot_y, rot_z, so3_log
from shipnav.models.ship import SEA_STATES, ShipMotion, wave_spectrum


def test_spectrum_integrates_to_significant_wave_height() -> None:
    for spectrum in ("bretschneider", "jonswap"):
        cfg = DeckMotionConfig(sea_state=4, spectrum=spectrum)
        w = np.linspace(0.05, 8.0, 40000)
        m0 = np.trapezoid(wave_spectrum(w, cfg), w)
        assert 4.0 * math.sqrt(m0) == pytest.approx(SEA_STATES[4][0], rel=0.01), spectrum


@pytest.mark.parametrize(
    "deck",
    [
        DeckMotionConfig(),
        DeckMotionConfig(sea_state=5, spectrum="jonswap", wave_heading_deg=120.0),
        DeckMotionConfig(sea_state=2, wave_heading_deg=-60.0, n_components=128),
    ],
)
def test_deck_rms_matches_spectrum_prediction(deck: DeckMotionConfig) -> None:
    ship = ShipMotion(ShipConfig(deck=deck), np.random.default_rng(4))
    t = np.arange(0.0, 4000.0, 0.25)
    series = ship.deck_series(t)
    measured = np.sqrt(np.mean(series**2, axis=0))
    predicted = ship.predicted_rms()
    np.testing.assert_allclose(measured, predicted, rtol=0.10)
    summary = ship.summary()
    assert summary.heave_rms_m == pytest.approx(measured[0], rel=0.02)
    assert summary.roll_rms_deg == pytest.approx(math.degrees(measured[1]), rel=0.02)


def test_pad_pose_rotates_about_the_centre_of_motion_and_velocity_is_its_rate() -> None:
    ship = ShipMotion(ShipConfig(), np.random.default_rng(1))
    for t in (0.0, 17.3, 101.9):
        st = ship.pad_state(t)
        e, n, heading, *_ = ship.track(t)
        (heave, roll, pitch), _ = ship.deck_motion(t)
        R = rot_z(heading - math.pi / 2) @ rot_x(pitch) @ rot_y(roll)
        np.testing.assert_allclose(st.T_E_M.R, R, atol=1e-12)
        np.testing.assert_allclose(st.T_E_M.p, np.array([e, n, heave]) + R @ np.array([0.0, -20.0, 5.0]), atol=1e-12)
        h = 1e-5
        a, b = ship.pad_state(t - h), ship.pad_state(t + h)
        np.testing.assert_allclose(st.v_E_M, (b.T_E_M.p - a.T_E_M.p) / (2 * h), atol=1e-6)
        omega_E = so3_log(b.T_E_M.R @ a.T_E_M.R.T) / (2 * h)
        np.testing.assert_allclose(st.omega_M_radps, st.T_E_M.R.T @ omega_E, atol=1e-7)
    # M's y axis is the course
    st = ship.pad_state(0.0)
    assert math.atan2(st.T_E_M.R[1, 1], st.T_E_M.R[0, 1]) == pytest.approx(math.radians(90.0), abs=0.1)


def test_tracks() -> None:
    arc = ShipMotion(ShipConfig(track="arc", speed_mps=2.0, turn_rate_dps=1.0, deck_motion=False), np.random.default_rng(0))
    assert math.hypot(*arc.track(90.0)[3:5]) == pytest.approx(2.0, rel=1e-12)
    # the pad, 20 m aft of the centre of motion, also swings with the turn: v = v_S + omega x r
    st = arc.pad_state(90.0)
    assert np.linalg.norm(st.v_E_M[:2]) == pytest.approx(math.hypot(2.0, 20.0 * math.radians(1.0)), rel=1e-9)
    r = 2.0 / math.radians(1.0)
    e, n, heading, *_ = arc.track(180.0)  # half a circle: heading reversed, displaced 2 r west of start
    assert heading == pytest.approx(math.radians(270.0))
    assert (e, n) == pytest.approx((-2.0 * r, 0.0), abs=1e-6)
    wp = ShipMotion(
        ShipConfig(track="waypoints", speed_mps=2.0, waypoints_E_m=((100.0, 0.0), (100.0, 50.0)), deck_motion=False),
        np.random.default_rng(0),
    )
    assert wp.track(50.0)[:2] == pytest.approx((100.0, 0.0))
    assert wp.track(75.0)[:3] == pytest.approx((100.0, 50.0, math.pi / 2))
    flat = ShipMotion(dataclasses.replace(ShipConfig(), deck_motion=False), np.random.default_rng(0))
    assert flat.pad_state(33.0).T_E_M.p[2] == pytest.approx(5.0)


def test_random_walk_is_deterministic_its_velocity_is_the_path_slope_and_other_tracks_draw_as_before() -> None:
    import math

    walk = ShipConfig(track="random_walk", speed_mps=0.0, deck_motion=False, walk_std_m=0.5, walk_period_s=4.0)
    a, b = ShipMotion(walk, np.random.default_rng(7)), ShipMotion(walk, np.random.default_rng(7))
    t = np.arange(0.0, 130.0, 0.013)  # crosses a 60 s block boundary twice, off the 10 ms grid
    ta = np.array([a.track(float(x)) for x in t])
    tb = np.array([b.track(float(x)) for x in reversed(t)])[::-1]  # asked in another order: same path
    np.testing.assert_array_equal(ta, tb)
    h = 1e-4  # inside a grid interval the path is linear: its slope is the reported velocity
    for x in (3.2345, 61.0071, 119.9952):
        (e0, n0, *_), (e1, n1, *_), v = a.track(x), a.track(x + h), a.track(x)[3:]
        assert (e1 - e0) / h == pytest.approx(v[0], abs=1e-6) and (n1 - n0) / h == pytest.approx(v[1], abs=1e-6)
    assert math.hypot(*ta[-1, :2]) < 5 * 0.5  # bounded about the start
    # the walk draws its own stream after the waves: the wave phases are those of any other track
    arc = ShipMotion(ShipConfig(), np.random.default_rng(7))
    walk_waves = ShipMotion(dataclasses.replace(ShipConfig(), track="random_walk"), np.random.default_rng(7))
    np.testing.assert_array_equal(arc._phase, walk_waves._phase)
