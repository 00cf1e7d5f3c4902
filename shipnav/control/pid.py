"""PID with a seedable, clamped integrator (paper "Controller switching: integrator seeding").

The derivative term takes the error *rate* from the estimator (e.g. a velocity error)
rather than differencing the error, so a setpoint jump does not kick the output.
"""

from __future__ import annotations

import numpy as np

__all__ = ["Pid"]


class Pid:
    """``u = K_p e + K_i * integral(e) + K_d de`` on a vector error, integrator clamped per axis.

    ``integral`` is the accumulated *integral term* ``K_i * integral(e)`` in output units
    (m/s^2), so it can be carried across frames and gains when switching controllers:
    :meth:`seed` sets it, :attr:`integral` reads it.
    """

    def __init__(self, kp: float, ki: float, kd: float, *, size: int = 2, limit: float = np.inf) -> None:
        self.kp, self.ki, self.kd = float(kp), float(ki), float(kd)
        self.limit = float(limit)
        self._integral = np.zeros(size)

    @property
    def integral(self) -> np.ndarray:
        return self._integral.copy()

    def seed(self, integral: np.ndarray) -> None:
        """Start the integral term at ``integral`` (clamped)."""
        self._integral = np.clip(np.asarray(integral, dtype=float), -self.limit, self.limit)

    def reset(self) -> None:
        self._integral = np.zeros_like(self._integral)

    def update(self, error: np.ndarray, error_rate: np.ndarray, dt_s: float, *, integrate: np.ndarray | None = None) -> np.ndarray:
        """One step: integrate ``integrate`` (default: ``error``) over ``dt_s`` and return the output."""
        e = np.asarray(error, dtype=float)
        to_integrate = e if integrate is None else np.asarray(integrate, dtype=float)
        self._integral = np.clip(self._integral + self.ki * to_integrate * dt_s, -self.limit, self.limit)
        return self.kp * e + self.kd * np.asarray(error_rate, dtype=float) + self._integral
