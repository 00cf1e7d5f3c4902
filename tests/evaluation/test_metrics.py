"""Metrics: Wilson interval (published values, coverage), percentiles, per-phase RMS pooling, NEES and its chi-square band."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from shipnav.evaluation.metrics import (
    aggregate_phase_rms,
    average_nees,
    effective_sample_size,
    fraction_in_band,
    nees,
    nees_band,
    percentiles,
    wilson_interval,
)


@pytest.mark.parametrize(
    ("k", "n", "lo", "hi"),
    # Newcombe (1998), Statistics in Medicine 17:857, Table II, method 3 (score interval without continuity correction).
    [(81, 263, 0.2553, 0.3662), (15, 148, 0.0624, 0.1605), (0, 20, 0.0, 0.1611), (1, 29, 0.0061, 0.1718)],
)
def test_wilson_matches_published_values(k: int, n: int, lo: float, hi: float) -> None:
    got = wilson_interval(k, n)
    assert got[0] == pytest.approx(lo, abs=6e-5)
    assert got[1] == pytest.approx(hi, abs=6e-5)


def test_wilson_ends_are_exact_and_empty_sample_is_uninformative() -> None:
    assert wilson_interval(0, 7)[0] == 0.0
    assert wilson_interval(7, 7)[1] == 1.0
    assert wilson_interval(0, 0) == (0.0, 1.0)


def test_wilson_coverage_is_near_95_percent() -> None:
    rng = np.random.default_rng(7)
    p, n = 0.3, 50
    ks = rng.binomial(n, p, size=4000)
    covered = np.mean([lo <= p <= hi for lo, hi in (wilson_interval(int(k), n) for k in ks)])
    assert 0.93 <= covered <= 0.97


@given(st.integers(min_value=1, max_value=2000), st.data())
def test_wilson_contains_the_estimate_and_narrows_with_n(n: int, data: st.DataObject) -> None:
    k = data.draw(st.integers(min_value=0, max_value=n))
    lo, hi = wilson_interval(k, n)
    assert 0.0 <= lo <= k / n <= hi <= 1.0
    lo4, hi4 = wilson_interval(4 * k, 4 * n)
    assert hi4 - lo4 < hi - lo


def test_wilson_refuses_bad_counts() -> None:
    with pytest.raises(ValueError, match="successes"):
        wilson_interval(5, 4)
    with pytest.raises(ValueError, match="confidence"):
        wilson_interval(1, 4, confidence=1.0)


def test_percentiles_skip_missing_values() -> None:
    values = [4.0, None, 1.0, float("nan"), 3.0, 2.0]
    got = percentiles(values, qs=(0, 50, 90))
    assert got == {"p0": 1.0, "p50": 2.5, "p90": pytest.approx(3.7)}
    assert percentiles([None, None]) == {"p50": None, "p90": None, "p95": None}


def test_phase_rms_pools_runs_by_root_mean_square() -> None:
    runs = [
        {"track": {"relative_estimate_m": 0.3, "tracking_m": 1.0}, "acquire": {"relative_gps_m": 5.0}},
        {"track": {"relative_estimate_m": 0.4, "tracking_m": None}},
        {"track": {"relative_estimate_m": 1.2, "tracking_m": 3.0}},
    ]
    out = aggregate_phase_rms(runs)
    est = out["track"]["relative_estimate_m"]
    assert est.n == 3
    assert est.pooled == pytest.approx(math.sqrt((0.09 + 0.16 + 1.44) / 3))
    assert est.median == pytest.approx(0.4)
    trk = out["track"]["tracking_m"]
    assert trk.n == 2 and trk.pooled == pytest.approx(math.sqrt(5.0))
    assert out["acquire"]["relative_gps_m"].to_dict() == {"n": 1, "pooled": 5.0, "median": 5.0, "p95": 5.0}


def _random_covariances(rng: np.random.Generator, n: int, d: int) -> np.ndarray:
    A = rng.normal(size=(n, d, d))
    return A @ np.transpose(A, (0, 2, 1)) + 0.1 * np.eye(d)


def test_nees_equals_the_quadratic_form() -> None:
    rng = np.random.default_rng(1)
    P = _random_covariances(rng, 20, 3)
    e = rng.normal(size=(20, 3))
    expected = np.array([ei @ np.linalg.inv(Pi) @ ei for ei, Pi in zip(e, P, strict=True)])
    assert np.allclose(nees(e, P), expected, rtol=1e-10)
    assert nees(e[0], P[0])[0] == pytest.approx(expected[0])


def test_nees_band_matches_bar_shalom() -> None:
    # Bar-Shalom, Li, Kirubarajan (2001), sec. 5.4.2: 50 runs, 2 states -> [1.5, 2.6].
    lo, hi = nees_band(2, 50)
    assert round(lo, 1) == 1.5 and round(hi, 1) == 2.6
    assert nees_band(3, 1) == pytest.approx((0.2158, 9.3484), abs=1e-4)


def test_consistent_filter_has_average_nees_in_band_and_an_overconfident_one_does_not() -> None:
    rng = np.random.default_rng(3)
    runs, steps, d = 30, 200, 3
    P = _random_covariances(rng, steps, d)
    L = np.linalg.cholesky(P)
    errors = np.einsum("kij,rkj->rki", L, rng.normal(size=(runs, steps, d)))
    eps = np.stack([nees(errors[r], P) for r in range(runs)])
    band = nees_band(d, runs)
    consistent = fraction_in_band(average_nees(eps, axis=0), band)
    assert 0.90 <= consistent <= 0.99
    assert average_nees(eps, axis=None) == pytest.approx(d, rel=0.05)
    eps_over = np.stack([nees(errors[r], P / 4.0) for r in range(runs)])
    assert fraction_in_band(average_nees(eps_over, axis=0), band) < 0.01


def _ar1_errors(rng: np.random.Generator, n: int, d: int, phi: float) -> np.ndarray:
    """Unit-variance Gaussian errors, each axis an AR(1) series of coefficient ``phi``."""
    e = np.zeros((n, d))
    e[0] = rng.normal(size=d)
    w = rng.normal(size=(n, d)) * math.sqrt(1.0 - phi**2)
    for k in range(1, n):
        e[k] = phi * e[k - 1] + w[k]
    return e


def test_effective_sample_size_of_white_and_correlated_nees() -> None:
    rng = np.random.default_rng(11)
    n, d = 4000, 3
    white = nees(rng.normal(size=(n, d)), np.broadcast_to(np.eye(d), (n, d, d)))
    assert effective_sample_size(white) == pytest.approx(n, rel=0.2)
    # squares of an AR(1) Gaussian series have autocorrelation phi^(2k): tau = (1 + phi^2) / (1 - phi^2)
    phi = 0.95
    corr = nees(_ar1_errors(rng, n, d, phi), np.broadcast_to(np.eye(d), (n, d, d)))
    tau = (1 + phi**2) / (1 - phi**2)
    assert effective_sample_size(corr) == pytest.approx(n / tau, rel=0.3)
    assert effective_sample_size(np.full(10, 3.0)) == 10.0
    with pytest.raises(ValueError, match="non-empty finite"):
        effective_sample_size(np.array([1.0, np.nan]))


@pytest.mark.slow
def test_effective_band_covers_the_time_average_of_a_consistent_correlated_run() -> None:
    """The band of N correlated samples is far too narrow; the band of N_eff holds about 95% of consistent runs."""
    rng = np.random.default_rng(5)
    n, d, phi, runs = 1500, 3, 0.9, 200
    inside_eff = inside_naive = inside_over = 0
    eye = np.broadcast_to(np.eye(d), (n, d, d))
    for _ in range(runs):
        e = _ar1_errors(rng, n, d, phi)
        eps = nees(e, eye)
        lo, hi = nees_band(d, effective_sample_size(eps))
        inside_eff += lo <= eps.mean() <= hi
        lo_n, hi_n = nees_band(d, n)
        inside_naive += lo_n <= eps.mean() <= hi_n
        eps_over = nees(e, eye / 1.5)  # overconfident by 1.5x in variance
        lo_o, hi_o = nees_band(d, effective_sample_size(eps_over))
        inside_over += lo_o <= eps_over.mean() <= hi_o
    assert 0.88 <= inside_eff / runs <= 0.99
    assert inside_naive / runs < 0.6
    assert inside_over / runs < 0.05


def test_nees_refuses_bad_input() -> None:
    with pytest.raises(ValueError, match="positive definite"):
        nees(np.ones((1, 2)), np.array([[[1.0, 2.0], [2.0, 1.0]]]))
    with pytest.raises(ValueError, match=r"\(N, d\)"):
        nees(np.ones((2, 3)), np.ones((2, 2, 2)))
    with pytest.raises(ValueError, match="finite"):
        average_nees(np.array([1.0, np.nan]))
    with pytest.raises(ValueError, match="dof"):
        nees_band(0, 10)


def test_nees_summary_skips_missing_samples_and_pooling_weights_runs_by_their_samples() -> None:
    from shipnav.metrics_core import nees_summary, pool_nees

    rng = np.random.default_rng(4)
    P = np.diag([0.04, 0.09, 0.01])
    e = rng.multivariate_normal(np.zeros(3), P, size=2000)
    e[::10] = np.nan  # ticks without an estimate
    covs = np.broadcast_to(P, (2000, 3, 3)).copy()
    covs[5] = 0.0  # a degenerate covariance is left out, not an error
    one = nees_summary(e, covs)
    assert one["n"] == 2000 - 200 - 1
    assert one["in_effective_band"] and abs(one["mean"] - 3.0) < 0.25
    over = nees_summary(2.0 * e, covs)  # errors twice what the covariance says: NEES about 12
    assert not over["in_effective_band"] and over["mean"] > 10.0
    strip = ("values", "keep")
    pooled = pool_nees([{k: v for k, v in r.items() if k not in strip} for r in (one, over, {"n": 0})])
    assert pooled["runs"] == 2 and pooled["runs_in_effective_band"] == 1
    assert pooled["mean"] == pytest.approx((one["mean"] + over["mean"]) / 2.0)
    assert pool_nees([])["mean"] is None
