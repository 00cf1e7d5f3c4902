"""``fgo`` over the heaving deck of conftest.py (0.3 m at 6 s, and 0.4 m at 5 s from the pitch 20 m from the centre of
motion): the pad's vertical velocity with tags in view, and the relative height's std and error through tag losses."""

from __future__ import annotations

import functools

import numpy as np
import pytest

from shipnav.estimation.base import create_estimator
from shipnav.overrides import apply_override
from shipnav.records import ImuSample

from .conftest import make_run

LOSSES_S = ((8.0, 9.5), (11.5, 13.0), (15.0, 16.5), (18.5, 20.0), (22.0, 23.5))  # 1.5 s without tags, as in a blind descent
BEFORE = (  # the deck model before the heave oscillator: constant twist with a stiff vertical PSD, the mean-0 heave-rate prior
    ("estimator.fgo.deck_heave_period_s", 0.0),
    ("estimator.fgo.ship_linear_accel_psd", [1e-5, 1e-5, 0.03]),
)


@functools.cache
def _run(scenario, before: bool) -> np.ndarray:
    """Every 50 ms from 6 s: ``(time into the loss or -1, height error, height variance, deck velocity error, its variance)``."""
    if before:
        for key, value in BEFORE:
            scenario = apply_override(scenario, key, value)
    run = make_run(scenario, seed=6, duration_s=24.0, tag_dropouts_s=LOSSES_S)
    est = create_estimator("fgo", scenario)
    rows = []
    for rec in run.records:
        est.process(rec)
        if not isinstance(rec, ImuSample) or rec.stamp_ns % 50_000_000 or rec.stamp_ns < 6_000_000_000:
            continue
        t = rec.stamp_ns / 1e9
        e = est.estimate(rec.stamp_ns)
        Tq, Tm = run.quad_pose(t), run.ship_pose(t)
        v_deck = (run.ship_pose(t + 1e-4).p[2] - run.ship_pose(t - 1e-4).p[2]) / 2e-4
        into = next((t - a for a, b in LOSSES_S if a <= t < b), -1.0)
        dz = float(e.p_Qp_M[2] - (Tm.p[2] - Tq.p[2]))
        rows.append((into, dz, float(e.cov_relative[2, 2]), e.v_deck_mps - v_deck, float(e.cov_deck[0, 0])))
    return np.array(rows)


def _figures(rows: np.ndarray) -> dict[str, float]:
    seen = rows[rows[:, 0] < 0.0]
    late = rows[rows[:, 0] >= 0.5]  # 0.5-1.5 s into a loss
    at_1s = rows[(rows[:, 0] >= 0.95) & (rows[:, 0] < 1.05)]
    return {
        "deck_v_rms": float(np.sqrt(np.mean(seen[:, 3] ** 2))),
        "deck_v_nees": float(np.mean(seen[:, 3] ** 2 / seen[:, 4])),
        "std_seen": float(np.median(np.sqrt(seen[:, 2]))),
        "std_1s": float(np.median(np.sqrt(at_1s[:, 2]))),
        "coast_rms": float(np.sqrt(np.mean(late[:, 1] ** 2))),
        "coast_nees": float(np.mean(late[:, 1] ** 2 / late[:, 2])),
        "coast_3sigma": float(np.mean(np.abs(late[:, 1]) <= 3.0 * np.sqrt(late[:, 2]))),
    }


@pytest.mark.slow
def test_the_pad_heave_rate_follows_the_deck_with_tags_in_view(scenario) -> None:
    now, before = _figures(_run(scenario, False)), _figures(_run(scenario, True))
    assert now["deck_v_rms"] < 0.1  # m/s (0.09 measured)
    assert before["deck_v_rms"] > 0.1  # the check can fail: the constant twist lagged the deck (0.12 m/s measured)
    assert now["deck_v_nees"] < 3.0


@pytest.mark.slow
def test_the_coasting_height_std_grows_as_its_error_does(scenario) -> None:
    now, before = _figures(_run(scenario, False)), _figures(_run(scenario, True))
    assert now["std_1s"] > 3.0 * now["std_seen"]  # a second without tags over the heaving deck: not the measured std
    assert now["coast_nees"] < 2.0  # 1 dof: not overconfident (correlated samples, hence the margin; 0.58 measured)
    assert now["coast_3sigma"] > 0.95
    assert before["coast_nees"] > 2.0  # the check can fail: the model before was overconfident (6.1 measured)
