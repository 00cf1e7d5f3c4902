"""``fgo-batch``: the graph of :mod:`shipnav.estimation.graph.builder` solved over the whole log.

Offline smoothing, the reference for comparisons. A causal pass (the ``fgo`` fixed-lag
smoother, updated every ``[estimator.fgo] batch_causal_solve_every`` keyframes) builds
every factor and provides the initial values; then the whole graph is
solved by Gauss-Newton iterations driven from Python (``linearize`` + sparse QR
elimination in chronological order + ``retract``): gtsam's own optimisers copy the whole Values at every Python
``CustomFactor`` call, which is O(n) per factor and ruinous over a long log. A tag
factor's motion compensation depends on the keyframe's states (:class:`~shipnav.estimation.graph.tag.TagRecord`):
the solve is repeated ``batch_tag_passes`` times, each with the tag factors rebuilt from
the previous solution (the first from the causal pass's smoothed states).

Its keyframes come at ``batch_keyframe_rate_hz`` (10 Hz), not ``fgo``'s camera rate: the rebuilt
tag factors compensate the motion between a keyframe and the exposure with smoothed states,
so the lower rate costs no accuracy and halves the time.

Through the :class:`~shipnav.estimation.base.Estimator` protocol it is a smoother, not
a filter: ``estimate(stamp)`` solves (lazily, once per new data) the graph of everything
processed so far, so feed the whole log first (:func:`shipnav.evaluation.offline.run_estimator_over_log`
does). Covariances are not computed for the batch solution (zeros).
"""

from __future__ import annotations

import bisect

import gtsam
import numpy as np
from gtsam.symbol_shorthand import X

from shipnav.config import Scenario
from shipnav.estimation.base import register_estimator
from shipnav.estimation.graph.baro import baro_keys
from shipnav.estimation.graph.builder import GraphBuilder
from shipnav.estimation.graph.output import GraphWind
from shipnav.estimation.graph.solver import first_line
from shipnav.estimation.graph.state import KeyframeState, insert_state, keys_of, state_from_values
from shipnav.records import EstimatorEvent, NavEstimate, Record

__all__ = ["FgoBatchEstimator", "create_fgo_batch", "gauss_newton"]


def gauss_newton(
    graph: gtsam.NonlinearFactorGraph,
    values: gtsam.Values,
    iterations: int,
    rtol: float = 1e-5,
    ordering: gtsam.Ordering | None = None,
) -> tuple[gtsam.Values, float]:
    """Gauss-Newton with step halving on ``graph`` from ``values``; returns (values, final error).

    Each step solves ``min ||A d - b||^2`` of the linearised graph by multifrontal QR
    (``ordering``, else COLAMD). QR, not Cholesky: gtsam 4.3's Cholesky finds the whole-log
    system nearly indeterminate (it failed at every iteration, after doing part of the work).
    """
    error = graph.error(values)
    for _ in range(iterations):
        linear = graph.linearize(values)
        order = ordering if ordering is not None else gtsam.Ordering.ColamdGaussianFactorGraph(linear)
        delta = linear.eliminateMultifrontal(order, gtsam.EliminateQR).optimize()
        step = 1.0
        while True:
            candidate = values.retract(delta if step == 1.0 else delta.scale(step))
            new_error = graph.error(candidate)
            if new_error <= error or step < 1e-3:
                break
            step *= 0.5
        if new_error > error:
            break
        converged = error - new_error <= rtol * max(error, 1e-12)
        values, error = candidate, new_error
        if converged:
            break
    return values, error


class FgoBatchEstimator:
    """The ``fgo-batch`` estimator (see the module docstring)."""

    name = "fgo-batch"
    offline = True  # needs the whole log before estimates mean anything

    def __init__(self, scenario: Scenario) -> None:
        cfg = scenario.estimator.fgo
        self.builder = GraphBuilder(
            scenario, self.name, record_all=True, solve_every=cfg.batch_causal_solve_every, keyframe_rate_hz=cfg.batch_keyframe_rate_hz
        )
        self.scenario = self.builder.scenario  # its beliefs (belief_view)
        self._solved: dict[int, KeyframeState] | None = None
        self._n_solved = -1
        self.final_error: float | None = None
        self.wind = GraphWind(self.scenario, self.name, keep_history=True)  # causal, on the causal pass

    def process(self, record: Record) -> None:
        self.builder.process(record)
        self.wind.process(self.builder, record)

    def solve(self) -> None:
        """Solve the whole graph of everything processed so far (no-op when nothing changed)."""
        b = self.builder
        if b.k_latest == self._n_solved:
            return
        values = b.recorded_values()
        graph = b.recorded_factors(tags=False)  # the tags are rebuilt from b.tag_records with the twist being solved for
        for st in b.history.values():
            if values.exists(X(st.k)):
                insert_state(values, st, b.lever, update=True)
        ordering = gtsam.Ordering()  # chronological, keyframe by keyframe: a chain, cheaper to eliminate than COLAMD's
        for k in range(b.k_latest + 1):
            for key in keys_of(k) + baro_keys(k):
                if values.exists(key):
                    ordering.push_back(key)
        solved = values
        try:
            for _ in range(self.scenario.estimator.fgo.batch_tag_passes):
                with_tags = gtsam.NonlinearFactorGraph(graph)
                for record in b.tag_records:
                    with_tags.add(record.factor(solved))
                solved, self.final_error = gauss_newton(with_tags, solved, self.scenario.estimator.fgo.batch_iterations, ordering=ordering)
        except RuntimeError as exc:
            b.event(b.kf_stamp(b.k_latest), "batch_failure", f"batch solve failed ({first_line(exc)}); using the causal estimates")
            solved = values
        self._solved = {}
        for k in range(b.k_latest + 1):
            if solved.exists(X(k)):
                self._solved[k] = state_from_values(solved, k, b.kf_stamp(k), b.lever)
        self._n_solved = b.k_latest

    def estimate(self, stamp_ns: int) -> NavEstimate | None:
        b = self.builder
        if b.t0_ns is None or not b.initialized:
            return None
        self.solve()
        assert self._solved is not None
        k = max(0, min(b.k_latest, round((stamp_ns - b.t0_ns) / b.dt_ns)))
        st = self._solved.get(k)
        if st is None:
            return None
        est = b.nav_estimate(stamp_ns, st)
        if est is None:
            return None
        timeout = b.relative_timeout_ns
        i = bisect.bisect_left(b.accepted_tag_ns, stamp_ns)
        near = [b.accepted_tag_ns[j] for j in (i - 1, i) if 0 <= j < len(b.accepted_tag_ns)]
        valid = any(abs(t - stamp_ns) <= timeout for t in near)
        fields = {f: getattr(est, f) for f in est.__slots__}  # type: ignore[attr-defined]
        fields.update(relative_valid=valid, cov_quad=np.zeros((6, 6)), cov_ship=np.zeros((6, 6)), cov_relative=np.zeros((6, 6)))
        fields["heading_bias_var_rad2"] = 0.0
        return self.wind.apply(NavEstimate(**fields))

    def drain_events(self) -> list[EstimatorEvent]:
        events, self.builder.events = self.builder.events + self.wind.drain_events(), []
        events.sort(key=lambda e: e.stamp_ns)
        return events


@register_estimator("fgo-batch")
def create_fgo_batch(scenario: Scenario) -> FgoBatchEstimator:
    return FgoBatchEstimator(scenario)
