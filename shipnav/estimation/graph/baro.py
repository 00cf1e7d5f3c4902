"""The barometer unit of the graph: each reading a factor on the keyframe's altitude plus a baro offset.

A reading is the pressure altitude (:func:`shipnav.atmosphere.altitude_from_pressure`) minus the
datum's, ``y_b = p_z + a + eps_b``: ``p_z`` the height of the quadrotor pose ``x(k)`` of the keyframe
nearest the reading's stamp (the reading carried to it with the keyframe's vertical velocity) and
``a(k)`` (a double) the baro's offset, its unknown zero plus its drift. The offset is a variable per
keyframe from the first reading on, walking at the drift's Gauss-Markov rate
``2 s_d^2 / tau_d`` (``[estimator.sensors] baro_*``), with a loose prior where its chain starts (the
first reading after a (re)start of the graph): the GPS fixes fix ``p_z``, so ``a`` is learnt while they
come, and through an outage the readings hold the altitude.

The factor is GTSAM's built-in ``BarometricFactor`` (``e = p_z + a - h``, no Python call at each
linearisation): it takes a pressure in kPa and converts it with its own formula, so the altitude ``y_b``
goes in as ``baroOut(y_b)``, the pressure its formula turns back into ``y_b`` (to 1e-12 m). The one
pressure/altitude conversion of the readings stays :mod:`shipnav.atmosphere`'s.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import gtsam
from gtsam.symbol_shorthand import A, X

from shipnav.atmosphere import altitude_from_pressure
from shipnav.estimation.graph.state import NS, KeyframeState
from shipnav.records import BaroPressure

if TYPE_CHECKING:
    from shipnav.estimation.graph.builder import GraphBuilder

__all__ = ["BaroUnit", "baro_factor", "baro_keys"]

_CONVERT = gtsam.BarometricFactor()  # its baroOut(): the pressure (kPa) the factor's own formula reads as an altitude
OFFSET_PRIOR_STD_M = 10.0  # where a chain starts: the fixes, not the prior, pin the offset


def baro_factor(pose_key: int, offset_key: int, altitude_m: float, std_m: float) -> gtsam.BarometricFactor:
    """``e = p_z(pose) + a - altitude_m`` with std ``std_m`` (``altitude_m``: m above the datum, E's z)."""
    return gtsam.BarometricFactor(pose_key, offset_key, _CONVERT.baroOut(altitude_m), gtsam.noiseModel.Isotropic.Sigma(1, std_m))


def baro_keys(k: int) -> list[int]:
    """The baro unit's keys at keyframe ``k`` (present from the first reading on)."""
    return [A(k)]


class BaroUnit:
    """Readings -> baro factors and the offset chain, driven by :class:`~shipnav.estimation.graph.builder.GraphBuilder`
    through :meth:`add`, :meth:`start`, :meth:`on_keyframe` and :meth:`flush`."""

    def __init__(self, noise_std_m: float, drift_std_m: float, drift_tau_s: float, datum_alt_m: float) -> None:
        self.std_m = max(noise_std_m, 0.01)
        self.walk_psd = 2.0 * drift_std_m**2 / drift_tau_s
        self.datum_alt_m = datum_alt_m
        self.waiting: list[tuple[int, float]] = []  # (stamp, altitude above the datum)
        self.chain_k: int | None = None  # the first keyframe of the current offset chain
        self.bad = 0

    def add(self, builder: GraphBuilder, record: BaroPressure) -> None:
        """A reading: kept for :meth:`flush`; one without a positive finite pressure is counted and skipped."""
        altitude = altitude_from_pressure(record.pressure_pa)
        if not math.isfinite(altitude):
            self.bad += 1
            builder.event(
                record.stamp_ns, "input", f"baro: pressure {record.pressure_pa!r} Pa is not a positive number: skipped ({self.bad} so far)"
            )
            return
        if builder.initialized:
            self.waiting.append((record.stamp_ns, altitude - self.datum_alt_m))
        else:
            self.waiting = [(record.stamp_ns, altitude - self.datum_alt_m)]  # the latest, for the chain's start

    def start(self, builder: GraphBuilder, k: int, st: KeyframeState) -> None:
        """The graph (re)starts at keyframe ``k``: a new chain there if a reading is at hand (else at the first to come)."""
        self.chain_k = None
        if self.waiting:
            _, y = self.waiting[-1]
            self.waiting.clear()
            self._start_chain(builder, k, y - float(st.T_E_Q.translation()[2]))

    def _start_chain(self, builder: GraphBuilder, k: int, a0: float) -> None:
        p = builder.pending
        p.values.insert(A(k), c=a0)  # by keyword: the double overload is the last of ~46
        p.stamps_s[A(k)] = builder.t_s(builder.kf_stamp(k))
        p.graph.add(gtsam.PriorFactorDouble(A(k), a0, gtsam.noiseModel.Isotropic.Sigma(1, OFFSET_PRIOR_STD_M)))
        self.chain_k = k

    def on_keyframe(self, builder: GraphBuilder, k0: int, k1: int, dt: float) -> None:
        """A new keyframe ``k1``: its offset variable and the random-walk step from ``k0``."""
        if self.chain_k is None:
            return
        previous = builder.estimate_values if builder.estimate_values.exists(A(k0)) else builder.pending.values
        p = builder.pending
        p.values.insert(A(k1), c=previous.atDouble(A(k0)))
        p.stamps_s[A(k1)] = builder.t_s(builder.kf_stamp(k1))
        p.graph.add(
            gtsam.BetweenFactorDouble(A(k0), A(k1), 0.0, gtsam.noiseModel.Isotropic.Sigma(1, max(math.sqrt(self.walk_psd * dt), 1e-6)))
        )

    def flush(self, builder: GraphBuilder) -> None:
        """Attach every waiting reading whose keyframe exists (the nearest to its stamp)."""
        assert builder.t0_ns is not None
        keep = []
        for stamp_ns, y in self.waiting:
            k = round((stamp_ns - builder.t0_ns) / builder.dt_ns)
            if k > builder.k_latest:
                keep.append((stamp_ns, y))
                continue
            st = builder._state_at(k) if k >= 0 else None
            if st is None:
                builder.event(stamp_ns, "late_measurement", "baro reading older than the window: dropped")
                continue
            y_k = y - float(st.v_E_Q[2]) * (stamp_ns - st.stamp_ns) / NS
            if self.chain_k is None:
                self._start_chain(builder, builder.k_latest, y_k - float(st.T_E_Q.translation()[2]))
            if k < self.chain_k:  # type: ignore[operator]
                continue  # before the chain started (the first readings after a restart)
            builder.pending.graph.add(baro_factor(X(k), A(k), y_k, self.std_m))
        self.waiting = keep
