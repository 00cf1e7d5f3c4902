"""What keeps ``fgo`` fast without changing what it estimates."""

from __future__ import annotations

import gtsam
import numpy as np
from gtsam.symbol_shorthand import X

from shipnav.estimation.graph.solver import FixedLagSolver


def test_custom_factors_see_the_smoothers_own_values_not_a_copy() -> None:
    """gtsam passes ISAM2's linearisation point to a CustomFactor's error function; the solver keeps a Python wrapper of
    it alive, so pybind11 hands over that object instead of copying the whole window at each call."""
    solver = FixedLagSolver(1.0, 1.0, 0.05, 10, 1.0)
    seen: list[bool] = []

    def error(this: gtsam.CustomFactor, values: gtsam.Values, H: list | None) -> np.ndarray:
        seen.append(values is solver.theta)
        T = values.atPose3(this.keys()[0])
        if H is not None:
            H[0] = np.eye(6)
        return gtsam.Pose3.Logmap(T)

    graph, values = gtsam.NonlinearFactorGraph(), gtsam.Values()
    for k in range(3):
        graph.add(gtsam.CustomFactor(gtsam.noiseModel.Isotropic.Sigma(6, 0.1), [X(k)], error))
        values.insert(X(k), gtsam.Pose3(gtsam.Rot3.Ypr(0.01 * k, 0.0, 0.0), np.array([0.1, 0.2, 0.3])))
    solver.update(graph, values, {X(k): 0.1 * k for k in range(3)})
    assert seen and all(seen)
    assert solver.theta.size() == 3
