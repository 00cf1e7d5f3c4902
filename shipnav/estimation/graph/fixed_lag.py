"""``fgo``: the online, causal factor-graph estimator (incremental fixed-lag smoother).

The graph of :mod:`shipnav.estimation.graph.builder` over a sliding window of
``[estimator.fgo] lag_s`` seconds, solved by GTSAM's ISAM2-based
``IncrementalFixedLagSmoother`` at every keyframe. Between smoother updates the estimate
is the latest keyframe propagated with the IMU preintegrated since it (quadrotor) and
with the constant body twist (ship), so the controller is never starved. Tag
detections are inserted at their exposure time (``TagDetections.stamp_ns``), not their
arrival. A numerical failure of the smoother (indeterminate system, divergence)
restarts the graph from the latest measurements and logs an ``EstimatorEvent``.
"""

from __future__ import annotations

from shipnav.config import Scenario
from shipnav.estimation.base import register_estimator
from shipnav.estimation.graph.builder import GraphBuilder
from shipnav.estimation.graph.output import GraphWind
from shipnav.records import EstimatorEvent, NavEstimate, Record

__all__ = ["FgoEstimator", "create_fgo"]


class FgoEstimator:
    """The ``fgo`` estimator (see the module docstring); implements :class:`shipnav.estimation.base.Estimator`."""

    name = "fgo"

    def __init__(self, scenario: Scenario) -> None:
        self.builder = GraphBuilder(scenario, self.name)
        self.scenario = self.builder.scenario  # its beliefs (belief_view)
        self.wind = GraphWind(self.scenario, self.name)

    def process(self, record: Record) -> None:
        self.builder.process(record)
        self.wind.process(self.builder, record)

    def estimate(self, stamp_ns: int) -> NavEstimate | None:
        return self.wind.apply(self.builder.nav_estimate(stamp_ns))

    def drain_events(self) -> list[EstimatorEvent]:
        events, self.builder.events = self.builder.events + self.wind.drain_events(), []
        events.sort(key=lambda e: e.stamp_ns)
        return events

    @property
    def update_times_s(self) -> list[float]:
        """Wall-clock duration of every smoother update so far (for benchmarks)."""
        return self.builder.update_times_s


@register_estimator("fgo")
def create_fgo(scenario: Scenario) -> FgoEstimator:
    return FgoEstimator(scenario)
