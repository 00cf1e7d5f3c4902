"""The GPS units of the graph: the quadrotor's receiver and the ship's, each with a Gauss-Markov bias.

A fix is ``y_g = P + b + eps`` (:func:`~shipnav.estimation.graph.factors.gps_bias_error`),
attached to the keyframe nearest its stamp with the small motion in between taken out (the
quadrotor's velocity, the ship's twist); the bias follows ``b_{k+1} = phi b_k + w`` with
``phi = exp(-dt / tau)`` (:func:`~shipnav.estimation.graph.factors.gauss_markov_factor`).
Quadrotor: position ``x(k)``, bias ``g(k)``. Ship: the deck point ``s(k)`` with the pad at the
lever ``r`` from it (the receiver is at the pad), bias ``h(k)``.
"""

from __future__ import annotations

import math

import gtsam
import numpy as np
from gtsam.symbol_shorthand import G, H, S, X

from shipnav.estimation.graph.factors import gauss_markov_factor, gps_bias_factor
from shipnav.estimation.graph.noise import GraphNoise, sigmas
from shipnav.estimation.graph.state import KeyframeState, PadLever

__all__ = ["QuadGps", "ShipGps"]


class _GaussMarkovBias:
    """The bias chain of one receiver: ``phi`` over a keyframe interval and the step factor."""

    key = G  # symbol of the bias variable

    def __init__(self, fix_sigmas: np.ndarray, bias_ss: np.ndarray, tau_s: float) -> None:
        self.fix_sigmas = fix_sigmas
        self.fix_noise = sigmas(fix_sigmas)  # shared by every fix factor
        self.bias_ss = bias_ss
        self.tau_s = tau_s
        self._step_noise: dict[float, tuple[float, gtsam.noiseModel.Base]] = {}  # dt -> (phi, noise)

    def phi(self, dt: float) -> float:
        """The bias's decay over ``dt`` seconds."""
        return math.exp(-dt / self.tau_s)

    def bias_step(self, k0: int, k1: int, dt: float) -> gtsam.NonlinearFactor:
        """The Gauss-Markov step of the bias from keyframe ``k0`` to ``k1``."""
        step = self._step_noise.get(dt)
        if step is None:  # one noise model per interval (the keyframe interval: built once)
            phi = self.phi(dt)
            step = self._step_noise[dt] = (phi, sigmas(self.bias_ss * math.sqrt(1.0 - phi**2)))
        return gauss_markov_factor(self.key(k0), self.key(k1), *step)


class QuadGps(_GaussMarkovBias):
    """The quadrotor's GPS: ``y = p_E_Q + g + eps``."""

    key = G

    def __init__(self, noise: GraphNoise) -> None:
        super().__init__(noise.gps_quad_sigmas, noise.gps_quad_bias_ss, noise.gps_quad_tau_s)

    def fix_factor(self, k: int, st: KeyframeState, z_E_m: np.ndarray, dt: float) -> gtsam.NonlinearFactor:
        """A fix ``dt`` s after keyframe ``k`` (state ``st``), carried back to it with the quadrotor's velocity."""
        return gps_bias_factor(X(k), G(k), z_E_m - st.v_E_Q * dt, self.fix_noise)


class ShipGps(_GaussMarkovBias):
    """The ship's GPS at the pad: ``y = p_E_M + h + eps``, ``p_E_M = p_E_P + R_E_P r``."""

    key = H

    def __init__(self, noise: GraphNoise, lever: PadLever) -> None:
        super().__init__(noise.gps_ship_sigmas, noise.gps_ship_bias_ss, noise.gps_ship_tau_s)
        self.lever = lever

    def fix_factor(self, k: int, st: KeyframeState, z_E_m: np.ndarray, dt: float) -> gtsam.NonlinearFactor:
        """A fix ``dt`` s after keyframe ``k`` (state ``st``), carried back to it with the pad's velocity."""
        v_E_M = st.T_E_M.rotation().matrix() @ st.twist_M[3:]
        return gps_bias_factor(S(k), H(k), z_E_m - v_E_M * dt, self.fix_noise, self.lever.r)
