"""The ship's motion model in the graph: the deck point's white-noise-on-acceleration prior and the deck oscillators.

Between keyframes: the WNOA motion factor on ``(s, w)`` (constant body twist, so the deck point
follows an arc), a per-keyframe prior on the twist with no sideslip at the ship's centre of
motion (:func:`~shipnav.estimation.graph.noise.ship_twist_information`, its information scaled
with the keyframe interval), the deck's roll and pitch as damped oscillators about level
(:func:`~shipnav.estimation.graph.factors.deck_tilt_factor`, ``[estimator.fgo] deck_tilt_*``),
and the deck point's heave rate as one too
(:func:`~shipnav.estimation.graph.factors.heave_oscillator_factor`, ``deck_heave_*``).
"""

from __future__ import annotations

import math

import gtsam
import numpy as np
from gtsam.symbol_shorthand import S, W

from shipnav.config import FgoConfig
from shipnav.estimation.graph.factors import deck_tilt_factor, heave_oscillator_factor
from shipnav.estimation.graph.noise import TWIST_PRIOR_REFERENCE_S, GraphNoise, deck_oscillator_on, heave_oscillator_on, sigmas
from shipnav.estimation.graph.state import PadLever

__all__ = ["ShipMotion"]

_ZERO_TWIST = np.zeros(6)


class ShipMotion:
    """The ship's motion factors for keyframes ``dt`` s apart."""

    def __init__(self, cfg: FgoConfig, noise: GraphNoise, lever: PadLever, dt: float) -> None:
        self.psd = noise.ship_psd
        A = lever.A
        # the twist prior is a density in time: its stds are those of one keyframe at 10 Hz, and each keyframe gets the
        # information of its own interval, so the prior holds the twist as firmly per second at any keyframe rate
        per_keyframe = dt / TWIST_PRIOR_REFERENCE_S
        self.twist_prior = gtsam.noiseModel.Gaussian.Information(per_keyframe * (A.T @ noise.ship_twist_information @ A))
        self.deck_tilt = None  # deck_tilt_factor's (omega0, zeta, dt, noise)
        if deck_oscillator_on(cfg):
            tilt_noise = sigmas(np.sqrt(np.array(cfg.deck_tilt_accel_psd) * dt))
            omega0 = 2.0 * math.pi / np.array(cfg.deck_tilt_periods_s, dtype=float)
            self.deck_tilt = (omega0, np.array(cfg.deck_tilt_damping, dtype=float), dt, tilt_noise)
        self.heave = None  # heave_oscillator_factor's (omega0, zeta, dt, noise)
        if heave_oscillator_on(cfg):
            sigma = math.sqrt(cfg.deck_heave_rate_psd * dt) * dt
            self.heave = (2.0 * math.pi / cfg.deck_heave_period_s, cfg.deck_heave_damping, dt, sigmas([sigma]))

    def add_between(self, graph: gtsam.NonlinearFactorGraph, k0: int, k1: int, t0_s: float, t1_s: float, segment_k: int) -> None:
        """The motion factors from keyframe ``k0`` (at ``t0_s``) to ``k1`` (``t1_s``); the heave oscillator spans
        three keyframes, so it starts one after ``segment_k``, the first keyframe of the graph."""
        graph.add(gtsam.WnoaMotionFactorPose3(gtsam.StateData(S(k0), W(k0), t0_s), gtsam.StateData(S(k1), W(k1), t1_s), self.psd))
        graph.add(gtsam.PriorFactorVector(W(k1), _ZERO_TWIST, self.twist_prior))
        if self.deck_tilt is not None:
            graph.add(deck_tilt_factor(S(k0), W(k0), W(k1), *self.deck_tilt))
        if self.heave is not None and k0 > segment_k:
            graph.add(heave_oscillator_factor(W(k0 - 1), W(k0), W(k1), *self.heave))

    def tilt_oscillators(self) -> tuple[np.ndarray, np.ndarray] | None:
        """``(omega0, zeta)`` of the deck's tilt oscillators about the pad's x and y axes, or None when they are off."""
        return None if self.deck_tilt is None else (self.deck_tilt[0], self.deck_tilt[1])

    @staticmethod
    def predict(T_E_M: gtsam.Pose3, twist_M: np.ndarray, dt: float) -> gtsam.Pose3:
        """The pad ``dt`` s later at constant body twist."""
        return T_E_M.compose(gtsam.Pose3.Expmap(twist_M * dt))
