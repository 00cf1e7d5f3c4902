"""The state of the shipnav graph: its variables (keys), one keyframe's estimate, the pad lever.

Variables at keyframe ``k`` (time ``t_k = t_0 + k dt``, a fixed rate):

=========  ==========================  ===========================================
symbol     type                        meaning
=========  ==========================  ===========================================
``x(k)``   Pose3 ``T_E_Q``             quadrotor pose
``v(k)``   Vector3 ``v_E_Q``           quadrotor velocity
``b(k)``   imuBias.ConstantBias        accelerometer and gyro bias
``s(k)``   Pose3 ``T_E_P``             pose of a point P fixed to the deck (pad axes; by default 5 m below the pad)
``w(k)``   Vector6                     its body twist ``[omega, v_P]`` (WNOA state)
``g(k)``   Vector3                     quadrotor GPS bias ``b_P`` (E)
``h(k)``   Vector3                     ship GPS bias (E)
``y(k)``   double                      magnetometer heading bias ``b_psi``
=========  ==========================  ===========================================

The ship variables are the pose and twist of a point P of the deck (:class:`PadLever`); the
:class:`KeyframeState`, the covariances and everything outside the graph stay in pad terms
(``T_E_M``, ``twist_M``), exact functions of P's.
"""

from __future__ import annotations

from dataclasses import dataclass

import gtsam
import numpy as np
from gtsam.symbol_shorthand import B, G, H, S, V, W, X, Y

__all__ = [
    "COV_S",
    "COV_V",
    "COV_W",
    "COV_Y",
    "NS",
    "KeyframeState",
    "PadLever",
    "insert_state",
    "keys_of",
    "pad_climb_rate",
    "state_from_values",
]

NS = 1_000_000_000

# The layout of KeyframeState.cov, the joint marginal of [x (6), v (3), s (6), w (6), y (1)] in tangent coordinates
COV_V, COV_S, COV_W, COV_Y = slice(6, 9), slice(9, 15), slice(15, 21), 21


def pad_climb_rate(T_E_M: gtsam.Pose3, twist_M: np.ndarray) -> float:
    """The pad's vertical velocity (up, E), m/s, from its pose and body twist ``[omega, v]``."""
    return float((T_E_M.rotation().matrix() @ twist_M[3:])[2])


@dataclass(slots=True)
class KeyframeState:
    """The estimate at one keyframe (what the estimate and the propagation start from)."""

    k: int
    stamp_ns: int
    T_E_Q: gtsam.Pose3
    v_E_Q: np.ndarray
    imu_bias: gtsam.imuBias.ConstantBias
    T_E_M: gtsam.Pose3
    twist_M: np.ndarray
    gps_bias_quad: np.ndarray
    gps_bias_ship: np.ndarray
    heading_bias: float
    cov: np.ndarray | None = None  # joint marginal of [x, v, s, w, y] (22x22), tangent coordinates
    a_deck_mps2: float = 0.0  # the pad's vertical acceleration (up) the heave oscillator carries into this keyframe, m/s^2

    @property
    def v_deck_mps(self) -> float:
        """The pad's vertical velocity (up, E), m/s."""
        return pad_climb_rate(self.T_E_M, self.twist_M)


class PadLever:
    """The pad M rigidly at ``r`` (pad axes) from the deck point P that the graph estimates.

    ``T_E_M = T_E_P T_P_M`` with ``T_P_M = (I, r)``. A body twist maps as ``w_M = Ad(T_M_P) w_P``
    (``omega`` unchanged, ``v_M = v_P + omega x r``), and so do right tangent perturbations
    (``T_E_M Exp(d_M) = T_E_P Exp(d_P) T_P_M`` with ``d_M = Ad(T_M_P) d_P``). A constant twist of P is
    a constant twist of M, so extrapolating the pad with ``twist_M`` is exact.
    """

    __slots__ = ("A", "A_inv", "T_M_P", "T_P_M", "_T_cov", "r")

    def __init__(self, r_M_m: np.ndarray) -> None:
        self.r = np.asarray(r_M_m, dtype=float).copy()
        self.T_P_M = gtsam.Pose3(gtsam.Rot3(), self.r)
        self.T_M_P = self.T_P_M.inverse()
        self.A = self.T_M_P.AdjointMap()  # P tangent / twist -> M
        self.A_inv = self.T_P_M.AdjointMap()
        self._T_cov = np.eye(22)  # [x, v, s, w, y]: s and w map by A
        self._T_cov[COV_S, COV_S] = self.A
        self._T_cov[COV_W, COV_W] = self.A

    def pad(self, T_E_P: gtsam.Pose3, twist_P: np.ndarray) -> tuple[gtsam.Pose3, np.ndarray]:
        return T_E_P.compose(self.T_P_M), self.A @ np.asarray(twist_P, dtype=float)

    def point(self, T_E_M: gtsam.Pose3, twist_M: np.ndarray) -> tuple[gtsam.Pose3, np.ndarray]:
        return T_E_M.compose(self.T_M_P), self.A_inv @ np.asarray(twist_M, dtype=float)

    def cov_to_pad(self, cov: np.ndarray) -> np.ndarray:
        """The joint marginal of ``[x, v, s, w, y]`` with s, w of P -> with s, w of M."""
        return self._T_cov @ cov @ self._T_cov.T


def state_from_values(values: gtsam.Values, k: int, stamp_ns: int, lever: PadLever) -> KeyframeState:
    """Keyframe ``k``'s variables in ``values``, in pad terms."""
    T_E_M, twist_M = lever.pad(values.atPose3(S(k)), values.atVector(W(k)))
    return KeyframeState(
        k=k,
        stamp_ns=stamp_ns,
        T_E_Q=values.atPose3(X(k)),
        v_E_Q=np.asarray(values.atVector(V(k)), dtype=float),
        imu_bias=values.atConstantBias(B(k)),
        T_E_M=T_E_M,
        twist_M=twist_M,
        gps_bias_quad=np.asarray(values.atVector(G(k)), dtype=float),
        gps_bias_ship=np.asarray(values.atVector(H(k)), dtype=float),
        heading_bias=float(values.atDouble(Y(k))),
    )


def insert_state(values: gtsam.Values, st: KeyframeState, lever: PadLever, *, update: bool = False) -> None:
    """Put a keyframe's variables into ``values`` (``update=True``: overwrite existing ones)."""
    # by keyword: gtsam's insert / update have ~46 overloads, tried in turn (a bias or a double is near the end: 40 us)
    put = values.update if update else values.insert
    k = st.k
    T_E_P, twist_P = lever.point(st.T_E_M, st.twist_M)
    put(X(k), pose3=st.T_E_Q)
    put(V(k), vector=np.asarray(st.v_E_Q, dtype=float))
    put(B(k), constant_bias=st.imu_bias)
    put(S(k), pose3=T_E_P)
    put(W(k), vector=twist_P)
    put(G(k), vector=np.asarray(st.gps_bias_quad, dtype=float))
    put(H(k), vector=np.asarray(st.gps_bias_ship, dtype=float))
    put(Y(k), c=float(st.heading_bias))


def keys_of(k: int) -> list[int]:
    """The keys of keyframe ``k``'s variables, in the order of the chronological elimination."""
    return [X(k), V(k), B(k), S(k), W(k), G(k), H(k), Y(k)]
