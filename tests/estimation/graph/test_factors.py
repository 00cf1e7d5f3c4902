"""Jacobians of every custom factor against central finite differences (on the manifold)."""

from __future__ import annotations

import math

import gtsam
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from shipnav.estimation.graph.factors import (
    deck_tilt_error,
    deck_tilt_factor,
    gauss_markov_error,
    gauss_markov_factor,
    gps_bias_error,
    gps_bias_factor,
    heading_attitude_error,
    heading_attitude_factor,
    heave_oscillator_factor,
)
from shipnav.frames import R_from_euler_zyx

SEEDS = st.integers(min_value=0, max_value=2**31 - 1)
H_STEP = 1e-6


def _random_pose(rng: np.random.Generator, tilt: float = 0.5) -> gtsam.Pose3:
    roll, pitch = rng.uniform(-tilt, tilt, 2)
    yaw = rng.uniform(-np.pi, np.pi)
    return gtsam.Pose3(gtsam.Rot3(R_from_euler_zyx(roll, pitch, yaw)), rng.normal(0.0, 10.0, 3))


def _numerical_pose_jacobian(f, pose: gtsam.Pose3) -> np.ndarray:
    cols = []
    for i in range(6):
        d = np.zeros(6)
        d[i] = H_STEP
        cols.append((f(pose.retract(d)) - f(pose.retract(-d))) / (2 * H_STEP))
    return np.column_stack(cols)


def _numerical_vector_jacobian(f, x: np.ndarray) -> np.ndarray:
    cols = []
    for i in range(x.size):
        d = np.zeros(x.size)
        d[i] = H_STEP
        cols.append((np.atleast_1d(f(x + d)) - np.atleast_1d(f(x - d))) / (2 * H_STEP))
    return np.column_stack(cols)


@settings(max_examples=30, deadline=None)
@given(seed=SEEDS, with_lever=st.booleans())
def test_gps_bias_jacobians(seed: int, with_lever: bool) -> None:
    rng = np.random.default_rng(seed)
    pose, b, z = _random_pose(rng, 1.0), rng.normal(0, 3, 3), rng.normal(0, 10, 3)
    lever = rng.normal(0, 1, 3) if with_lever else None
    _, (H_pose, H_b) = gps_bias_error(pose, b, z, lever)
    np.testing.assert_allclose(H_pose, _numerical_pose_jacobian(lambda p: gps_bias_error(p, b, z, lever)[0], pose), atol=1e-6)
    np.testing.assert_allclose(H_b, _numerical_vector_jacobian(lambda x: gps_bias_error(pose, x, z, lever)[0], b), atol=1e-6)


@settings(max_examples=30, deadline=None)
@given(seed=SEEDS)
def test_gauss_markov_jacobians(seed: int) -> None:
    rng = np.random.default_rng(seed)
    b0, b1, phi = rng.normal(0, 3, 3), rng.normal(0, 3, 3), float(rng.uniform(0.5, 1.0))
    _, (H0, H1) = gauss_markov_error(b0, b1, phi)
    np.testing.assert_allclose(H0, _numerical_vector_jacobian(lambda x: gauss_markov_error(x, b1, phi)[0], b0), atol=1e-7)
    np.testing.assert_allclose(H1, _numerical_vector_jacobian(lambda x: gauss_markov_error(b0, x, phi)[0], b1), atol=1e-7)


@settings(max_examples=40, deadline=None)
@given(seed=SEEDS)
def test_heading_attitude_jacobians(seed: int) -> None:
    rng = np.random.default_rng(seed)
    pose = _random_pose(rng)
    b = float(rng.uniform(-0.6, 0.6))
    # reported attitude near Rz(b) R (a residual of a few degrees), as in use
    R_rep = R_from_euler_zyx(*rng.normal(0, 0.05, 3)) @ R_from_euler_zyx(0, 0, b) @ pose.rotation().matrix()
    e, (H_pose, H_b) = heading_attitude_error(pose, b, R_rep)
    assert np.linalg.norm(e) < 0.5
    np.testing.assert_allclose(H_pose, _numerical_pose_jacobian(lambda p: heading_attitude_error(p, b, R_rep)[0], pose), atol=1e-6)
    H_num = _numerical_vector_jacobian(lambda x: heading_attitude_error(pose, float(x[0]), R_rep)[0], np.array([b]))
    np.testing.assert_allclose(H_b, H_num, atol=1e-6)


def test_heading_attitude_error_is_zero_at_truth_and_sees_the_bias() -> None:
    R_true = R_from_euler_zyx(0.1, -0.05, 1.2)
    pose = gtsam.Pose3(gtsam.Rot3(R_true), np.zeros(3))
    R_rep = R_from_euler_zyx(0, 0, np.radians(20.0)) @ R_true
    e, _ = heading_attitude_error(pose, np.radians(20.0), R_rep)
    np.testing.assert_allclose(e, 0.0, atol=1e-12)
    e0, _ = heading_attitude_error(pose, 0.0, R_rep)
    assert np.linalg.norm(e0) == pytest.approx(np.radians(20.0), rel=1e-9)


@settings(max_examples=40, deadline=None)
@given(seed=SEEDS)
def test_deck_tilt_jacobians(seed: int) -> None:
    rng = np.random.default_rng(seed)
    pose, w0, w1 = _random_pose(rng, 0.3), rng.normal(0, 0.1, 6), rng.normal(0, 0.1, 6)
    omega0, zeta, dt = rng.uniform(0.3, 2.0, 2), rng.uniform(0.0, 0.5, 2), 0.05
    _, (H_pose, H0, H1) = deck_tilt_error(pose, w0, w1, omega0, zeta, dt)
    np.testing.assert_allclose(H_pose, _numerical_pose_jacobian(lambda p: deck_tilt_error(p, w0, w1, omega0, zeta, dt)[0], pose), atol=1e-6)
    np.testing.assert_allclose(H0, _numerical_vector_jacobian(lambda x: deck_tilt_error(pose, x, w1, omega0, zeta, dt)[0], w0), atol=1e-6)
    np.testing.assert_allclose(H1, _numerical_vector_jacobian(lambda x: deck_tilt_error(pose, w0, x, omega0, zeta, dt)[0], w1), atol=1e-6)


def test_deck_tilt_error_is_an_oscillator_step_about_level() -> None:
    """Heading-free tilt: a deck rotated 0.03 rad about its x axis (any heading) at rest is pushed back by w0^2 tau dt."""
    omega0, zeta, dt = np.array([1.2, 0.7]), np.array([0.3, 0.1]), 0.05
    w = np.zeros(6)
    for yaw in (0.0, 1.0, -2.5):
        pose = gtsam.Pose3(gtsam.Rot3(R_from_euler_zyx(0.0, 0.0, yaw) @ R_from_euler_zyx(0.03, 0.0, 0.0)), np.zeros(3))
        e, _ = deck_tilt_error(pose, w, w, omega0, zeta, dt)
        np.testing.assert_allclose(e, [1.2**2 * dt * math.sin(0.03), 0.0], atol=1e-12)
    level = gtsam.Pose3(gtsam.Rot3(R_from_euler_zyx(0.0, 0.0, 0.4)), np.zeros(3))
    w0 = np.array([0.02, -0.01, 0.3, 1.0, 2.0, 0.1])
    w1 = w0.copy()
    w1[:2] = w0[:2] * (1.0 - 2.0 * zeta * omega0 * dt)  # the damped rate of the next step: no residual
    np.testing.assert_allclose(deck_tilt_error(level, w0, w1, omega0, zeta, dt)[0], 0.0, atol=1e-15)


def test_custom_factors_agree_with_their_error_functions() -> None:
    """The gtsam wrappers return the same error and Jacobians as the pure functions."""
    rng = np.random.default_rng(3)
    pose, b, z = _random_pose(rng), rng.normal(0, 3, 3), rng.normal(0, 10, 3)
    values = gtsam.Values()
    values.insert(1, pose)
    values.insert(2, b)
    values.insert(3, 0.2)
    values.insert(4, b + 0.1)
    w0, w1 = rng.normal(0, 0.1, 6), rng.normal(0, 0.1, 6)
    values.insert(5, w0)
    values.insert(6, w1)
    omega0, zeta = np.array([1.2, 0.7]), np.array([0.3, 0.1])
    sigma = 0.5
    noise3 = gtsam.noiseModel.Isotropic.Sigma(3, sigma)
    R_rep = R_from_euler_zyx(0.0, 0.0, 0.25) @ pose.rotation().matrix()
    cases = [
        (gps_bias_factor(1, 2, z, noise3), gps_bias_error(pose, b, z)),
        (gauss_markov_factor(2, 4, 0.9, noise3), gauss_markov_error(b, b + 0.1, 0.9)),
        (heading_attitude_factor(1, 3, R_rep, noise3), heading_attitude_error(pose, 0.2, R_rep)),
        (
            deck_tilt_factor(1, 5, 6, omega0, zeta, 0.05, gtsam.noiseModel.Isotropic.Sigma(2, sigma)),
            deck_tilt_error(pose, w0, w1, omega0, zeta, 0.05),
        ),
    ]
    for factor, (e, J) in cases:
        np.testing.assert_allclose(factor.error(values), 0.5 * float(np.sum((e / sigma) ** 2)), rtol=1e-12)
        A, b = factor.linearize(values).jacobian()
        np.testing.assert_allclose(b, -e / sigma, atol=1e-9)  # the whitened error vector, sign included
        np.testing.assert_allclose(A, np.hstack(J) / sigma, atol=1e-9)


def test_ship_twist_prior_is_zero_for_a_ship_without_sideslip_at_its_centre() -> None:
    """Pad 20 m aft / 5 m up of the centre of motion, ship turning at 0.3 deg/s at 2 m/s, rolling: the pad slips, the centre does not."""
    from shipnav.estimation.graph.noise import ship_twist_information

    r = np.array([0.0, -20.0, 5.0])
    omega = np.array([0.01, 0.02, math.radians(0.3)])
    v_cm = np.array([0.0, 2.0, 0.0])
    v_pad = v_cm + np.cross(omega, r)  # rigid body: the pad's velocity, in the (shared) ship axes
    assert v_pad[0] == pytest.approx(0.1 + 0.105, abs=1e-3)  # 5 * 0.02 from roll, 20 * 0.00524 from the turn
    info_slip_only = ship_twist_information(r, 0.3, 1.0) - ship_twist_information(r, 1e9, 1.0)
    w = np.concatenate([omega, v_pad])
    assert float(w @ info_slip_only @ w) == pytest.approx(0.0, abs=1e-12)
    w_pad_no_slip = np.concatenate([omega, [0.0, 2.0, 0.0]])  # what a prior on the pad itself would favour
    assert float(w_pad_no_slip @ info_slip_only @ w_pad_no_slip) == pytest.approx((v_pad[0] / 0.3) ** 2, rel=1e-9)


@given(seed=SEEDS)
@settings(max_examples=20, deadline=None)
def test_pad_lever_maps_poses_twists_and_perturbations(seed: int) -> None:
    """The deck point P and the pad M at r from it: round trip, v_M = v_P + omega x r, d_M = A d_P (numerically)."""
    from shipnav.estimation.graph.state import PadLever

    rng = np.random.default_rng(seed)
    lever = PadLever(rng.normal(0.0, 5.0, 3))
    T_E_P, w_P = _random_pose(rng), rng.normal(0.0, 1.0, 6)
    T_E_M, w_M = lever.pad(T_E_P, w_P)
    np.testing.assert_allclose(T_E_M.translation(), T_E_P.transformFrom(lever.r), atol=1e-9)
    np.testing.assert_allclose(w_M, np.concatenate([w_P[:3], w_P[3:] + np.cross(w_P[:3], lever.r)]), atol=1e-9)
    T_back, w_back = lever.point(T_E_M, w_M)
    assert T_back.equals(T_E_P, 1e-9)
    np.testing.assert_allclose(w_back, w_P, atol=1e-9)
    # constant twist of P = constant twist w_M of M: extrapolating the pad with w_M is exact
    dt = 0.7
    assert lever.pad(T_E_P.compose(gtsam.Pose3.Expmap(w_P * dt)), w_P)[0].equals(T_E_M.compose(gtsam.Pose3.Expmap(w_M * dt)), 1e-9)
    # right perturbations of P map to the pad's by A: the covariance transform of cov_to_pad
    J = _numerical_pose_jacobian(lambda T: gtsam.Pose3.Logmap(T_E_M.between(lever.pad(T, w_P)[0])), T_E_P)
    np.testing.assert_allclose(J, lever.A, atol=1e-5)
    C = np.cov(rng.normal(size=(22, 40)))
    C_M = lever.cov_to_pad(C)
    np.testing.assert_allclose(C_M[9:15, 9:15], lever.A @ C[9:15, 9:15] @ lever.A.T, atol=1e-12)
    np.testing.assert_allclose(C_M[15:21, 9:15], lever.A @ C[15:21, 9:15] @ lever.A.T, atol=1e-12)
    np.testing.assert_allclose(C_M[:9, :9], C[:9, :9], atol=1e-12)


@given(seed=SEEDS)
@settings(max_examples=20, deadline=None)
def test_tag_factor_on_the_deck_point_is_the_pad_tag_factor(seed: int) -> None:
    """tag_factor on (x, P) has the same whitened error, and so the same cost, as the pad's BetweenFactorPose3 on (x, M)."""
    from gtsam.symbol_shorthand import S, X

    from shipnav.estimation.graph.state import PadLever
    from shipnav.estimation.graph.tag import tag_factor

    rng = np.random.default_rng(seed)
    lever = PadLever(rng.normal(0.0, 5.0, 3))
    sigmas = np.array([0.02, 0.02, 0.02, 0.03, 0.03, 0.03])
    noise_M = gtsam.noiseModel.Diagonal.Sigmas(sigmas)
    noise_P = gtsam.noiseModel.Gaussian.Covariance(lever.A_inv @ np.diag(sigmas**2) @ lever.A_inv.T)
    T_E_Q, T_E_P = _random_pose(rng), _random_pose(rng)
    T_E_M = lever.pad(T_E_P, np.zeros(6))[0]
    Z = T_E_Q.between(T_E_M).compose(gtsam.Pose3.Expmap(rng.normal(0.0, 0.05, 6)))
    values_P, values_M = gtsam.Values(), gtsam.Values()
    for values, ship in ((values_P, T_E_P), (values_M, T_E_M)):
        values.insert(X(0), T_E_Q)
        values.insert(S(0), ship)
    on_P = tag_factor(0, Z, noise_P, lever)
    on_M = gtsam.BetweenFactorPose3(X(0), S(0), Z, noise_M)
    assert on_P.error(values_P) == pytest.approx(on_M.error(values_M), rel=1e-6)


def test_twist_prior_is_as_firm_per_second_at_any_keyframe_rate() -> None:
    """Each keyframe's twist prior carries the information of its interval: at 20 Hz half of each 10 Hz one."""
    from shipnav.config import Scenario
    from shipnav.estimation.graph.builder import GraphBuilder
    from shipnav.overrides import apply_override

    info = {
        hz: GraphBuilder(apply_override(Scenario(), "estimator.fgo.keyframe_rate_hz", hz), "fgo").ship.twist_prior.information()
        for hz in (10.0, 20.0)
    }
    np.testing.assert_allclose(info[20.0], 0.5 * info[10.0], rtol=1e-12, atol=1e-12)
    assert info[10.0][3, 3] == pytest.approx(1.0 / 0.3**2, rel=1e-9)  # the sideslip std as given, at the reference rate


def test_heave_oscillator_factor_is_an_oscillator_step_on_the_heave_rate() -> None:
    """A free damped oscillation of the heave rate leaves an O(dt^3) residual; one of half the period does not."""
    period, zeta, dt = 6.0, 0.3, 0.05
    w0 = 2 * math.pi / period
    wd = w0 * math.sqrt(1 - zeta**2)

    def twist(t: float) -> np.ndarray:
        w = np.array([0.01, -0.02, 0.003, 0.1, 2.0, 0.0])  # only w[5], the heave rate, enters
        w[5] = 0.4 * math.exp(-zeta * w0 * t) * math.cos(wd * t)
        return w

    values = gtsam.Values()
    for i, key in enumerate((1, 2, 3)):
        values.insert(key, twist(1.0 + i * dt))
    sigma = 1e-3
    noise = gtsam.noiseModel.Isotropic.Sigma(1, sigma)
    fits = heave_oscillator_factor(1, 2, 3, w0, zeta, dt, noise)
    wrong = heave_oscillator_factor(1, 2, 3, 2 * math.pi / 3.0, zeta, dt, noise)
    e_fit = math.sqrt(2 * fits.error(values)) * sigma
    e_wrong = math.sqrt(2 * wrong.error(values)) * sigma
    assert e_fit < 1e-5  # the Euler step's truncation: 1.0e-6 m/s
    assert e_wrong > 100 * e_fit  # 7.2e-4 m/s
    # linear in the twists: the Jacobian is the same at any linearisation point
    A, _ = fits.linearize(values).jacobian()
    np.testing.assert_allclose(A[0, [5, 11, 17]] * sigma, [1 - 2 * zeta * w0 * dt, -2 + (w0 * dt) ** 2 + 2 * zeta * w0 * dt, 1.0])
    assert np.count_nonzero(A) == 3


@given(seed=SEEDS)
@settings(max_examples=20, deadline=None)
def test_factor_callbacks_reproduce_their_error_functions_exactly(seed: int) -> None:
    """The factors' callbacks precompute their constant blocks; their error and Jacobians must equal the reference
    error functions' bit for bit (the fgo estimates do not change with the speed-up)."""
    rng = np.random.default_rng(seed)
    pose, b, z = _random_pose(rng), rng.normal(0, 3, 3), rng.normal(0, 10, 3)
    w0, w1 = rng.normal(0, 0.1, 6), rng.normal(0, 0.1, 6)
    values = gtsam.Values()
    values.insert(1, pose)
    values.insert(2, b)
    values.insert(3, float(rng.normal(0, 0.3)))
    values.insert(5, w0)
    values.insert(6, w1)
    omega0, zeta, dt = np.array([1.2, 0.7]), np.array([0.3, 0.1]), 0.05
    R_rep = R_from_euler_zyx(*rng.normal(0, 0.2, 3)) @ pose.rotation().matrix()
    unit = gtsam.noiseModel.Unit
    cases = [
        (gps_bias_factor(1, 2, z, unit.Create(3)), gps_bias_error(pose, b, z)),
        (heading_attitude_factor(1, 3, R_rep, unit.Create(3)), heading_attitude_error(pose, values.atDouble(3), R_rep)),
        (deck_tilt_factor(1, 5, 6, omega0, zeta, dt, unit.Create(2)), deck_tilt_error(pose, w0, w1, omega0, zeta, dt)),
    ]
    for factor, (e, J) in cases:
        assert np.array_equal(factor.unwhitenedError(values), e)
        A, _ = factor.linearize(values).jacobian()
        assert np.array_equal(A, np.hstack(J))
