"""Metrics of many runs: success rates, percentiles, per-phase RMS, NEES (pure functions).

Everything here takes plain numbers or arrays and returns numbers; nothing opens a
file or prints. The sweep (:mod:`shipnav.evaluation.sweep`) and the comparison tools
build their tables from these.

- Success rate: k landings out of n runs, with the Wilson score interval

  .. math:: \\frac{\\hat p + z^2/2n \\pm z\\sqrt{\\hat p(1-\\hat p)/n + z^2/4n^2}}{1 + z^2/n},
            \\quad \\hat p = k/n,\\ z = \\Phi^{-1}(1 - \\alpha/2),

  which, unlike the normal approximation, stays inside [0, 1] and is sensible at k = 0 or k = n.
- Percentiles of touchdown errors (linear interpolation, numpy's default), ignoring
  missing values (runs that never touched down).
- Per-phase RMS over runs: each run reports one RMS per phase (the runner's
  ``rms[phase][metric]``, the paper's Table I figures); over runs they pool as
  :math:`\\sqrt{\\frac1m\\sum_j r_j^2}` (every run weighted equally) with the median
  and the 95th percentile beside it.
- NEES, its bands and the effective sample size: :mod:`shipnav.metrics_core` (the closed loop
  reports them too).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from scipy import stats

from shipnav.metrics_core import effective_sample_size, nees, nees_band, rms, rms_by_phase

__all__ = [
    "PhaseRms",
    "aggregate_phase_rms",
    "average_nees",
    "effective_sample_size",
    "fraction_in_band",
    "mean_interval",
    "nees",
    "nees_band",
    "paired_difference_interval",
    "percentiles",
    "rms",
    "rms_by_phase",
    "wilson_interval",
]


def wilson_interval(successes: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion ``successes / n`` (see the module docstring).

    ``n == 0`` gives the uninformative interval (0, 1).
    """
    if n < 0 or successes < 0 or successes > n:
        raise ValueError(f"wilson_interval needs 0 <= successes <= n; got successes={successes}, n={n}")
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must be in (0, 1); got {confidence}")
    if n == 0:
        return 0.0, 1.0
    z = float(stats.norm.ppf(0.5 + confidence / 2.0))
    p = successes / n
    z2n = z * z / n
    centre = (p + z2n / 2.0) / (1.0 + z2n)
    half = z * math.sqrt(p * (1.0 - p) / n + z2n / (4.0 * n)) / (1.0 + z2n)
    # At k = 0 (k = n) the lower (upper) bound is 0 (1) exactly; rounding must not move it.
    lo = 0.0 if successes == 0 else max(0.0, centre - half)
    hi = 1.0 if successes == n else min(1.0, centre + half)
    return lo, hi


def paired_difference_interval(both: int, only_b: int, only_a: int, neither: int, confidence: float = 0.95) -> tuple[float, float, float]:
    """Difference ``p_b - p_a`` of two success rates measured on the same n units (seeds), with
    Newcombe's hybrid score interval for paired proportions (Newcombe 1998, method 10, no
    continuity correction): ``(difference, low, high)``.

    ``both``, ``only_b``, ``only_a``, ``neither`` count the units by which of the two succeeded.
    The interval combines the Wilson intervals of the two rates (:func:`wilson_interval`) with
    their correlation over the units; for n = 0 it is (0, -1, 1).
    """
    counts = (both, only_b, only_a, neither)
    if min(counts) < 0:
        raise ValueError(f"paired_difference_interval needs counts >= 0; got {counts}")
    n = sum(counts)
    if n == 0:
        return 0.0, -1.0, 1.0
    k_b, k_a = both + only_b, both + only_a
    p_b, p_a = k_b / n, k_a / n
    l_b, u_b = wilson_interval(k_b, n, confidence)
    l_a, u_a = wilson_interval(k_a, n, confidence)
    marginals = float(k_b) * (n - k_b) * k_a * (n - k_a)
    phi = (both * neither - only_b * only_a) / math.sqrt(marginals) if marginals > 0 else 0.0
    d = p_b - p_a
    low = d - math.sqrt(max(0.0, (p_b - l_b) ** 2 - 2.0 * phi * (p_b - l_b) * (u_a - p_a) + (u_a - p_a) ** 2))
    high = d + math.sqrt(max(0.0, (u_b - p_b) ** 2 - 2.0 * phi * (u_b - p_b) * (p_a - l_a) + (p_a - l_a) ** 2))
    return d, max(-1.0, low), min(1.0, high)


def mean_interval(values: Iterable[float | None], confidence: float = 0.95) -> dict[str, float | None]:
    """``{"mean", "low", "high"}``: the mean of the finite values with its Student-t interval
    (None where there are too few values: no value for the mean, fewer than two for the interval)."""
    arr = _finite(values)
    if arr.size == 0:
        return {"mean": None, "low": None, "high": None}
    mean = float(np.mean(arr))
    if arr.size < 2:
        return {"mean": mean, "low": None, "high": None}
    half = float(stats.t.ppf(0.5 + confidence / 2.0, arr.size - 1)) * float(np.std(arr, ddof=1)) / math.sqrt(arr.size)
    return {"mean": mean, "low": mean - half, "high": mean + half}


def _finite(values: Iterable[float | None]) -> np.ndarray:
    arr = np.array([np.nan if v is None else float(v) for v in values], dtype=float)
    return arr[np.isfinite(arr)]


def percentiles(values: Iterable[float | None], qs: Sequence[float] = (50.0, 90.0, 95.0)) -> dict[str, float | None]:
    """``{"p50": ..., "p90": ..., "p95": ...}`` of the finite values (None and NaN are skipped).

    Every entry is None when no value is finite.
    """
    arr = _finite(values)
    out: dict[str, float | None] = {}
    for q in qs:
        if not 0.0 <= q <= 100.0:
            raise ValueError(f"percentile must be in [0, 100]; got {q}")
        out[f"p{q:g}"] = float(np.percentile(arr, q)) if arr.size else None
    return out


@dataclass(frozen=True, slots=True)
class PhaseRms:
    """One per-phase RMS figure pooled over the runs that report it."""

    n: int
    pooled: float | None
    median: float | None
    p95: float | None

    def to_dict(self) -> dict[str, float | int | None]:
        return {"n": self.n, "pooled": self.pooled, "median": self.median, "p95": self.p95}


def aggregate_phase_rms(runs: Iterable[Mapping[str, Mapping[str, float | None]]]) -> dict[str, dict[str, PhaseRms]]:
    """Pool the per-run, per-phase RMS figures ``rms[phase][metric]`` over runs.

    ``pooled`` is :math:`\\sqrt{\\frac1m\\sum_j r_j^2}` over the m runs with a value for that
    phase and metric (a run that never entered the phase, or reported None, is not counted).
    """
    collected: dict[str, dict[str, list[float]]] = {}
    for run in runs:
        for phase, metrics in run.items():
            for metric, value in metrics.items():
                bucket = collected.setdefault(phase, {}).setdefault(metric, [])
                if value is not None and math.isfinite(float(value)):
                    bucket.append(float(value))
    out: dict[str, dict[str, PhaseRms]] = {}
    for phase, metrics in collected.items():
        out[phase] = {}
        for metric, values in metrics.items():
            arr = np.asarray(values, dtype=float)
            if arr.size == 0:
                out[phase][metric] = PhaseRms(0, None, None, None)
            else:
                out[phase][metric] = PhaseRms(
                    int(arr.size), float(np.sqrt(np.mean(arr * arr))), float(np.median(arr)), float(np.percentile(arr, 95.0))
                )
    return out


def average_nees(nees_values: np.ndarray, axis: int | None = 0) -> np.ndarray | float:
    """Average NEES :math:`\\bar\\epsilon`: the mean over runs (``axis=0`` of an (M, N) array
    gives one value per time step) or over everything (``axis=None``). NaNs are not allowed."""
    arr = np.asarray(nees_values, dtype=float)
    if not np.all(np.isfinite(arr)):
        raise ValueError("average_nees: NEES values must be finite")
    mean = np.mean(arr, axis=axis)
    return float(mean) if np.ndim(mean) == 0 else mean


def fraction_in_band(values: np.ndarray, band: tuple[float, float]) -> float:
    """Share of ``values`` inside ``[band[0], band[1]]`` (about ``probability`` for a consistent filter)."""
    arr = np.asarray(values, dtype=float).ravel()
    if arr.size == 0:
        raise ValueError("fraction_in_band: no values")
    return float(np.mean((arr >= band[0]) & (arr <= band[1])))
