"""The attitude unit of the graph: the autopilot's reported attitude with the magnetometer heading bias.

The report is ``R_rep = Rz(b_psi) R_E_Q`` (:func:`~shipnav.estimation.graph.factors.heading_attitude_error`),
one factor on ``(x(k), y(k))`` per keyframe: the report at the keyframe, or with
``[estimator.fgo] attitude_reports = "all"`` the mean of every report of the interval, each
carried to the keyframe with the gyro, at ``std / sqrt(n)``. The heading bias ``y(k)`` walks
at ``heading_walk_std`` per sqrt(s).
"""

from __future__ import annotations

import math

import gtsam
import numpy as np
from gtsam.symbol_shorthand import X, Y

from shipnav.estimation.graph.factors import heading_attitude_factor
from shipnav.estimation.graph.noise import GraphNoise, sigmas

__all__ = ["AttitudeReports"]


class AttitudeReports:
    """The reported attitude's factors: :meth:`factor` at a keyframe, :meth:`heading_step` between two."""

    def __init__(self, noise: GraphNoise) -> None:
        self.sigmas = noise.attitude_sigmas
        self.heading_walk_std = noise.heading_walk_std
        self._report_noise: dict[int, gtsam.noiseModel.Base] = {}  # number of reports -> noise
        self._walk_noise: dict[float, gtsam.noiseModel.Base] = {}  # dt -> noise

    def factor(self, k: int, reports: list[np.ndarray]) -> gtsam.NonlinearFactor | None:
        """The attitude factor at keyframe ``k`` from ``reports`` (``R_E_Q`` at the keyframe), None without one."""
        if not reports:
            return None
        R_rep = ref = reports[-1]
        if len(reports) > 1:
            mean = np.mean([gtsam.Rot3.Logmap(gtsam.Rot3(ref.T @ R)) for R in reports], axis=0)
            R_rep = ref @ gtsam.Rot3.Expmap(mean).matrix()
        noise = self._report_noise.get(len(reports))
        if noise is None:
            noise = self._report_noise[len(reports)] = sigmas(self.sigmas / math.sqrt(len(reports)))
        return heading_attitude_factor(X(k), Y(k), R_rep, noise)

    def heading_step(self, k0: int, k1: int, dt: float) -> gtsam.NonlinearFactor:
        """The heading bias's random walk from keyframe ``k0`` to ``k1`` (``dt`` s apart)."""
        noise = self._walk_noise.get(dt)
        if noise is None:
            noise = self._walk_noise[dt] = gtsam.noiseModel.Isotropic.Sigma(1, self.heading_walk_std * math.sqrt(dt))
        return gtsam.BetweenFactorDouble(Y(k0), Y(k1), 0.0, noise)
