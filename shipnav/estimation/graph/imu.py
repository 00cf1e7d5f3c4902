"""The IMU unit of the graph: preintegration between keyframes (Forster et al.) and the IMU bias random walk.

Factors: ``ImuFactor(x(k0), v(k0), x(k1), v(k1), b(k0))`` and the bias walk
``BetweenFactorConstantBias(b(k0), b(k1))``. The samples are held over each interval as
:func:`held_sample` says; :func:`preintegrate` integrates the buffered samples from a keyframe
to a later instant (a tag's exposure), :func:`delta_from_pim` turns that into ``T_Qk_Qe``.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import gtsam
import numpy as np
from gtsam.symbol_shorthand import B, V, X

from shipnav.estimation.graph.noise import GraphNoise, sigmas
from shipnav.estimation.graph.state import NS, KeyframeState
from shipnav.records import ImuSample

__all__ = ["add_imu_between", "bias_walk_noise", "delta_from_pim", "held_sample", "preintegrate"]


def held_sample(prev: ImuSample, cur: ImuSample, integration: str) -> tuple[np.ndarray, np.ndarray]:
    """The specific force and body rate to hold over ``(prev, cur]`` (``[estimator.fgo] imu_integration``).

    The simulator's samples (like most autopilots' IMU topics) are values at their stamp, so the
    increment over the interval is the trapezoid's, the mean of its two ends, to second order.
    Holding ``cur`` instead (``"hold"``: right for a sensor whose sample is the mean of the interval it
    closes) makes every increment half a sample early. On paper log 2 the graph's quadrotor tilt then
    led the truth by 5.0 ms times the body rate (correlation 0.93): a tilt error of 2.1 mrad RMS
    against its own 0.75 mrad sigma (NEES 8.0 and 6.8 per axis), which leaks gravity into the
    dead reckoning. With the trapezoid: 0.75 and 0.67 mrad, NEES 1.0 and 0.8 (0.72 and 0.62 mrad with today's lower IMU
    bias walks, ``accel_bias_walk_std_mps2`` and ``gyro_bias_walk_std_radps``).
    """
    if integration == "hold":
        return cur.specific_force_Q_mps2, cur.gyro_Q_radps
    return 0.5 * (prev.specific_force_Q_mps2 + cur.specific_force_Q_mps2), 0.5 * (prev.gyro_Q_radps + cur.gyro_Q_radps)


def delta_from_pim(
    pim: gtsam.PreintegratedImuMeasurements, T_E_Q: gtsam.Pose3, v_E_Q: np.ndarray, imu_bias: gtsam.imuBias.ConstantBias
) -> gtsam.Pose3:
    """``T_Qk_Qe`` predicted by ``pim`` from the keyframe state (it depends on the velocity and the gravity direction)."""
    return T_E_Q.between(pim.predict(gtsam.NavState(T_E_Q, np.asarray(v_E_Q, dtype=float)), imu_bias).pose())


def bias_walk_noise(noise: GraphNoise, dt: float) -> gtsam.noiseModel.Base:
    """The noise of the IMU bias random walk over ``dt`` seconds."""
    return sigmas(noise.bias_walk_sigmas * math.sqrt(dt))


def add_imu_between(
    graph: gtsam.NonlinearFactorGraph, k0: int, k1: int, pim: gtsam.PreintegratedImuMeasurements, bias_walk: gtsam.noiseModel.Base
) -> None:
    """The preintegrated IMU factor and the bias random walk (noise ``bias_walk``, :func:`bias_walk_noise`) from keyframe
    ``k0`` to ``k1``."""
    graph.add(gtsam.ImuFactor(X(k0), V(k0), X(k1), V(k1), B(k0), pim))
    graph.add(gtsam.BetweenFactorConstantBias(B(k0), B(k1), _ZERO_BIAS, bias_walk))


_ZERO_BIAS = gtsam.imuBias.ConstantBias()


def preintegrate(
    params: gtsam.PreintegrationParams,
    st: KeyframeState,
    stamp_ns: int,
    samples: Iterable[ImuSample],
    last_imu: ImuSample | None,
    integration: str,
) -> gtsam.PreintegratedImuMeasurements | None:
    """The buffered IMU ``samples`` from keyframe ``st`` to ``stamp_ns``, preintegrated (None: no motion); the time after
    the last sample is integrated with ``last_imu`` held. :class:`~shipnav.estimation.graph.tag.TagRecord` turns them
    into ``T_Qk_Qe``."""
    if stamp_ns <= st.stamp_ns:
        return None
    pim = gtsam.PreintegratedImuMeasurements(params, st.imu_bias)
    t = st.stamp_ns
    prev: ImuSample | None = None
    for imu in samples:
        if imu.stamp_ns <= t:
            prev = imu
            continue
        t_end = min(imu.stamp_ns, stamp_ns)
        pim.integrateMeasurement(*held_sample(imu if prev is None else prev, imu, integration), (t_end - t) / NS)
        prev, t = imu, t_end
        if t >= stamp_ns:
            break
    if t < stamp_ns and last_imu is not None:
        pim.integrateMeasurement(last_imu.specific_force_Q_mps2, last_imu.gyro_Q_radps, (stamp_ns - t) / NS)
    return pim
