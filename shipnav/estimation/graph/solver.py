"""The solver of the online graph: GTSAM's incremental fixed-lag smoother (:class:`FixedLagSolver`)."""

from __future__ import annotations

import math

import gtsam
import numpy as np

__all__ = ["WILDFIRE_THRESHOLD", "FixedLagSolver", "SmootherError", "SmootherEstimate", "first_line"]


WILDFIRE_THRESHOLD = 0.01
"""ISAM2's back-substitution stops below a clique whose separator's update changed by less than this (rad, m, m/s; gtsam's
default 0.001): the older keyframes' estimates may then lag their solution by about that much, the latest keyframe's
never (it is re-eliminated at every update)."""


class SmootherError(RuntimeError):
    """The smoother could not solve (indeterminate system, divergence)."""


def first_line(exc: BaseException) -> str:
    """The first non-empty line of an exception's message (gtsam's start with a newline), else its type."""
    return next((line.strip() for line in str(exc).splitlines() if line.strip()), type(exc).__name__)


def _threshold_map(angle: float, metres: float) -> gtsam.ISAM2ThresholdMap:
    """ISAM2 relinearisation thresholds by symbol (see :class:`FixedLagSolver`)."""
    pose = np.array([angle] * 3 + [metres] * 3)
    never = np.full(3, 1e9)
    thresholds = gtsam.ISAM2ThresholdMap()
    for symbol, value in (
        ("x", pose),
        ("s", pose),
        ("w", pose),
        ("v", np.full(3, metres)),
        ("b", np.full(6, angle)),
        ("g", never),
        ("h", never),
        ("y", np.array([angle])),
        ("a", np.full(1, 1e9)),  # the baro offset (graph/baro.py): linear, never
    ):
        thresholds.insert((symbol, value))
    return thresholds


class SmootherEstimate:
    """The smoother's current estimate, read one variable at a time (the subset of ``gtsam.Values`` the builder reads).

    ``calculateEstimate()`` retracts and copies every variable of the window (about 500) at each update, though
    the builder reads a keyframe or two; each accessor here retracts one variable, with the same arithmetic. A view,
    not a copy: valid until the smoother's next update (the builder replaces it at every update).
    """

    __slots__ = ("_isam", "_smoother")

    def __init__(self, smoother: gtsam.IncrementalFixedLagSmoother) -> None:
        self._smoother = smoother
        self._isam = smoother.getISAM2()

    def exists(self, key: int) -> bool:
        return self._isam.valueExists(key)

    def atPose3(self, key: int) -> gtsam.Pose3:
        return self._smoother.calculateEstimatePose3(key)

    def atVector(self, key: int) -> np.ndarray:
        return self._smoother.calculateEstimateVector(key)

    def atConstantBias(self, key: int) -> gtsam.imuBias.ConstantBias:
        return self._smoother.calculateEstimateConstantBias(key)

    def atDouble(self, key: int) -> float:
        return self._smoother.calculateEstimateDouble(key)


class FixedLagSolver:
    """GTSAM's incremental fixed-lag smoother (ISAM2 + marginalisation), QR factorisation.

    QR because gtsam 4.3's Cholesky rejects the nearly indeterminate systems a high-rate
    IMU/motion chain produces; timestamps are quantised (``quantum_s``) so marginalisation
    happens in batches instead of re-eliminating half the window at every update.

    Relinearisation thresholds are per variable type: ``relinearize_threshold`` (rad) for
    rotations, the twist's rates, the heading bias and the IMU bias; ``relinearize_threshold_m``
    (m, m/s) for positions and velocities, which enter the factors (nearly) linearly, so a
    decimetre-level correction need not re-eliminate the window. The GPS biases enter only
    linear factors and are never relinearised. (One scalar threshold of 0.1 relinearised
    nearly the whole window every ``relinearize_skip`` updates: the window's absolute
    position floats by decimetres with the GPS biases.)
    """

    def __init__(
        self, lag_s: float, quantum_s: float, relinearize_threshold: float, relinearize_skip: int, relinearize_threshold_m: float
    ) -> None:
        params = gtsam.ISAM2Params()
        params.setFactorization("QR")
        gauss_newton = gtsam.ISAM2GaussNewtonParams()
        gauss_newton.setWildfireThreshold(WILDFIRE_THRESHOLD)
        params.setOptimizationParams(gauss_newton)
        params.setRelinearizeThreshold(_threshold_map(relinearize_threshold, relinearize_threshold_m))
        params.relinearizeSkip = relinearize_skip
        params.findUnusedFactorSlots = True
        self.quantum_s = quantum_s
        self.smoother = gtsam.IncrementalFixedLagSmoother(lag_s + quantum_s, params)
        self.lag_s = lag_s
        # A Python reference to ISAM2's own linearisation point, held for the solver's life: gtsam hands that Values to
        # each CustomFactor's Python error function, and pybind11 copies an object it has no Python wrapper for (all
        # ~500 variables of the window, at every call). With this wrapper alive it passes the object itself.
        self.theta = self.smoother.getISAM2().getLinearizationPoint()

    def update(self, graph: gtsam.NonlinearFactorGraph, values: gtsam.Values, stamps_s: dict[int, float]) -> SmootherEstimate:
        """Add the factors and values (each key with its stamp, s) and update; the estimate after it."""
        q = self.quantum_s
        quantised = {key: math.floor(t / q) * q for key, t in stamps_s.items()}
        try:
            self.smoother.update(graph, values, quantised)
            return SmootherEstimate(self.smoother)
        except RuntimeError as exc:  # gtsam's IndeterminantLinearSystemException and friends
            raise SmootherError(first_line(exc)) from None

    def covariance(self, keys: list[int]) -> np.ndarray:
        try:
            return np.asarray(self.smoother.getISAM2().jointMarginalCovariance(keys).fullMatrix())
        except RuntimeError as exc:
            raise SmootherError(first_line(exc)) from None
