"""A run's log as time series: truth, estimates, GPS, phases, aligned for metrics and plots.

:func:`load_series` reads a shipnav MCAP log once into numpy arrays; :func:`truth_at`
interpolates the truth at other stamps (estimates, GPS fixes) so errors can be formed.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from shipnav.frames import Datum, Transform, geodetic_to_enu, relative_position_bfi, yaw_from_R
from shipnav.io.log_source import read_status
from shipnav.io.logs import open_log
from shipnav.records import (
    GpsFix,
    GpsSource,
    MissionPhase,
    NavEstimate,
    Phase,
    QuadTruth,
    SensorBiasTruth,
    ShipTruth,
    TagDetections,
    WindTruth,
)

__all__ = ["RunSeries", "load_series", "phase_at"]

NS = 1_000_000_000


@dataclass(slots=True)
class Track:
    """Stamped positions (N, 3) with rotations (N, 3, 3); the rotations are NaN for a track of position only (a GPS reference)."""

    t_s: np.ndarray
    p: np.ndarray
    R: np.ndarray

    def covers(self, t_s: np.ndarray) -> np.ndarray:
        """Whether each stamp lies inside the track's span (outside it ``p_at`` only holds the end values)."""
        t = np.asarray(t_s, dtype=float)
        return (t >= self.t_s[0]) & (t <= self.t_s[-1])

    def p_at(self, t_s: np.ndarray) -> np.ndarray:
        return np.stack([np.interp(t_s, self.t_s, self.p[:, k]) for k in range(3)], axis=1)

    def R_at(self, t_s: np.ndarray) -> np.ndarray:
        """Rotations at ``t_s``, interpolated along the geodesic between the neighbouring samples (held at the ends).

        (The next sample instead was up to 10 mrad off at 1 rad/s between 50 Hz truth samples.)
        """
        t = np.atleast_1d(np.asarray(t_s, dtype=float))
        if len(self.t_s) < 2:
            return self.R[np.zeros(t.shape, dtype=int)]
        i = np.clip(np.searchsorted(self.t_s, t, side="right") - 1, 0, len(self.t_s) - 2)
        span = self.t_s[i + 1] - self.t_s[i]
        a = np.clip(np.divide(t - self.t_s[i], span, out=np.zeros_like(t), where=span > 0), 0.0, 1.0)
        R0 = Rotation.from_matrix(self.R[i])
        step = (R0.inv() * Rotation.from_matrix(self.R[i + 1])).as_rotvec()
        return (R0 * Rotation.from_rotvec(a[:, None] * step)).as_matrix()


@dataclass(slots=True)
class RunSeries:
    """Everything the figures and metrics of one run need."""

    path: Path
    quad: Track | None
    ship: Track | None
    nav: list[NavEstimate]
    gps_quad: tuple[np.ndarray, np.ndarray]  # (t_s, p_E)
    gps_ship: tuple[np.ndarray, np.ndarray]
    phases: list[tuple[float, str]]
    heading_bias: tuple[np.ndarray, np.ndarray]  # truth (t_s, rad)
    tag_t_s: np.ndarray
    end_s: float
    datum: Datum | None = None
    extra: dict[str, object] = field(default_factory=dict)
    # the truth the simulator wrote at the contact instant (stamped with the touchdown phase), if any
    contact: tuple[QuadTruth, ShipTruth] | None = None
    reference: str | None = None  # the topic ``quad`` was read from when it is a reference track, not truth
    wind: tuple[np.ndarray, np.ndarray] = field(default_factory=lambda: (np.zeros(0), np.zeros((0, 3))))  # truth (t_s, W_E)

    def true_wind_at(self, t_s: np.ndarray) -> np.ndarray | None:
        """The true wind (N, 3) in E at ``t_s`` (interpolated; held at the ends), None without ``/truth/wind``."""
        tw, w = self.wind
        if len(tw) == 0:
            return None
        return np.stack([np.interp(t_s, tw, w[:, k]) for k in range(3)], axis=1)

    @property
    def has_truth(self) -> bool:
        return self.has_quad_truth and self.ship is not None and len(self.ship.t_s) > 1

    @property
    def has_quad_truth(self) -> bool:
        """A quadrotor track to measure against: the truth's, or the reference's (:attr:`reference`)."""
        return self.quad is not None and len(self.quad.t_s) > 1

    @property
    def truth_label(self) -> str:
        """What the errors are measured against: ``truth``, or ``reference: TOPIC``."""
        return "truth" if self.reference is None else f"reference: {self.reference}"

    def nav_arrays(self) -> dict[str, np.ndarray]:
        n = self.nav
        return {
            "t_s": np.array([e.stamp_ns / NS for e in n]),
            "p_Qp_M": np.array([e.p_Qp_M for e in n]).reshape(-1, 3),
            "v_Qp_M": np.array([e.v_Qp_M for e in n]).reshape(-1, 3),
            "valid": np.array([e.relative_valid for e in n], dtype=bool),
            "p_E_Q": np.array([e.p_E_Q for e in n]).reshape(-1, 3),
            "p_E_S": np.array([e.p_E_S for e in n]).reshape(-1, 3),
            "yaw_rad": np.array([e.yaw_rad for e in n]),
            "heading_bias_rad": np.array([e.heading_bias_rad for e in n]),
            "heading_bias_var": np.array([e.heading_bias_var_rad2 for e in n]),
            "cov_relative": np.array([e.cov_relative for e in n]).reshape(-1, 6, 6),
            "R_Qp_M": np.array([e.R_Qp_M for e in n]).reshape(-1, 3, 3),
        }

    def gps_relative_error_at(self, t_s: np.ndarray) -> np.ndarray:
        """Horizontal error of the GPS-only relative position (latest ship fix minus latest quad fix) vs truth; NaN before both."""
        (tq, pq), (ts, ps) = self.gps_quad, self.gps_ship
        if len(tq) == 0 or len(ts) == 0 or not self.has_truth:
            return np.full(len(t_s), np.nan)
        iq = np.clip(np.searchsorted(tq, t_s, side="right") - 1, 0, len(tq) - 1)
        i_s = np.clip(np.searchsorted(ts, t_s, side="right") - 1, 0, len(ts) - 1)
        d_gps = ps[i_s, :2] - pq[iq, :2]
        d_true = self.ship.p_at(t_s)[:, :2] - self.quad.p_at(t_s)[:, :2]  # type: ignore[union-attr]
        err = np.hypot(*(d_gps - d_true).T)
        err[(t_s < tq[0]) | (t_s < ts[0])] = np.nan
        return err

    def true_relative_at(self, t_s: np.ndarray) -> np.ndarray:
        """True ``p_Qp_M`` at the given stamps (the pad in the true BFI frame)."""
        assert self.quad is not None and self.ship is not None
        pq, Rq, ps = self.quad.p_at(t_s), self.quad.R_at(t_s), self.ship.p_at(t_s)
        return np.array([relative_position_bfi(Transform(R, p), s) for R, p, s in zip(Rq, pq, ps, strict=True)]).reshape(-1, 3)

    def true_R_Qp_M_at(self, t_s: np.ndarray) -> np.ndarray:
        """True pad attitude in BFI: ``Rz(yaw_Q)^T R_E_M``."""
        assert self.quad is not None and self.ship is not None
        out = []
        for Rq, Rm in zip(self.quad.R_at(t_s), self.ship.R_at(t_s), strict=True):
            c, s = np.cos(yaw_from_R(Rq)), np.sin(yaw_from_R(Rq))
            Rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
            out.append(Rz.T @ Rm)
        return np.array(out).reshape(-1, 3, 3)


def phase_at(phases: list[tuple[float, str]], t_s: np.ndarray) -> np.ndarray:
    """The phase name in force at each stamp ('' before the first)."""
    if not phases:
        return np.array([""] * len(t_s), dtype=object)
    starts = np.array([p[0] for p in phases])
    names = np.array([p[1] for p in phases] + [""], dtype=object)
    idx = np.searchsorted(starts, t_s, side="right") - 1
    return np.where(idx >= 0, names[np.clip(idx, 0, None)], "")


def _track(stamps: list[float], poses: list) -> Track | None:
    if not stamps:
        return None
    return Track(np.array(stamps), np.array([T.p for T in poses]), np.array([T.R for T in poses]))


def load_series(path: str | Path, *, nav_topic: str | None = None, allow_damaged: bool = False, reference: str | None = None) -> RunSeries:
    """Read a log's truth, estimates, GPS fixes, tag stamps and phases.

    With ``reference`` (a topic or alias of :func:`shipnav.io.reference.reference_track`), the
    quadrotor track is that topic's, the log's truth topics are left out, and there is no ship truth.
    A damaged log is refused unless ``allow_damaged``; then ``extra`` holds its read status (``input_*`` keys).
    """
    path = Path(path)
    ref_track = None
    if reference is not None:
        from shipnav.io.reference import POSITION_ONLY_TYPES, check_reference, reference_fixes, reference_track

        reference = check_reference(path, reference)
        with open_log(path) as reader:
            position_only = reader.topics()[reference].msgtype in POSITION_ONLY_TYPES
            if position_only:
                from shipnav.evaluation.offline import estimator_scenario

                d = estimator_scenario(reader).datum  # the estimates' E
        if position_only:
            ref_track = [
                (f.stamp_ns / NS, geodetic_to_enu(f.lat_deg, f.lon_deg, f.alt_m, Datum(d.lat_deg, d.lon_deg, d.alt_m)))
                for f in reference_fixes(path, reference)
            ]
        else:
            ref_track = [(r.stamp_ns / NS, r.T_E_Q) for r in reference_track(path, reference)]
    quad_t, quad_T, ship_t, ship_T = [], [], [], []
    nav: list[NavEstimate] = []
    gps = {GpsSource.QUAD: ([], []), GpsSource.SHIP: ([], [])}
    phases: list[tuple[float, str]] = []
    hb_t, hb = [], []
    wind_t, wind = [], []
    tag_t = []
    end_ns = 0
    touchdown_ns: int | None = None
    last_quad: dict[int, QuadTruth] = {}
    last_ship: dict[int, ShipTruth] = {}
    with open_log(path, allow_damaged=allow_damaged) as reader:
        datum = None
        if reader.scenario_toml:
            from shipnav.evaluation.offline import scenario_of  # one reading of a recorded scenario (a damaged one is a LogError)

            scn = scenario_of(reader)
            datum = Datum(scn.datum.lat_deg, scn.datum.lon_deg, scn.datum.alt_m)
        run_meta = dict(reader.metadata.get("shipnav/run", {}))
        run_meta.update(read_status(reader).to_run_metadata())
        fixes: list[GpsFix] = []
        for rec in reader.records():
            end_ns = max(end_ns, rec.stamp_ns)
            if ref_track is not None and isinstance(rec, (QuadTruth, ShipTruth)):
                continue
            if isinstance(rec, QuadTruth):
                quad_t.append(rec.stamp_ns / NS)
                quad_T.append(rec.T_E_Q)
                last_quad[rec.stamp_ns] = rec
            elif isinstance(rec, ShipTruth):
                ship_t.append(rec.stamp_ns / NS)
                ship_T.append(rec.T_E_M)
                last_ship[rec.stamp_ns] = rec
            elif isinstance(rec, NavEstimate):
                nav.append(rec)
            elif isinstance(rec, GpsFix):
                fixes.append(rec)
            elif isinstance(rec, MissionPhase):
                phases.append((rec.stamp_ns / NS, rec.phase.value))
                if rec.phase is Phase.TOUCHDOWN:
                    touchdown_ns = rec.stamp_ns
            elif isinstance(rec, SensorBiasTruth):
                hb_t.append(rec.stamp_ns / NS)
                hb.append(rec.heading_bias_rad)
            elif isinstance(rec, WindTruth) and ref_track is None:
                wind_t.append(rec.stamp_ns / NS)
                wind.append(rec.wind_E_mps)
            elif isinstance(rec, TagDetections) and rec.detections:
                tag_t.append(rec.stamp_ns / NS)
    if datum is None and fixes:
        datum = Datum(fixes[0].lat_deg, fixes[0].lon_deg, 0.0)
    for fix in fixes:
        ts, ps = gps[fix.source]
        ts.append(fix.stamp_ns / NS)
        ps.append(geodetic_to_enu(fix.lat_deg, fix.lon_deg, fix.alt_m, datum))  # type: ignore[arg-type]

    quad = _track(quad_t, quad_T)
    if ref_track is not None and position_only:
        t_ref = np.array([t for t, _ in ref_track])
        quad = Track(t_ref, np.array([p for _, p in ref_track]).reshape(-1, 3), np.full((len(t_ref), 3, 3), np.nan))
    elif ref_track is not None:
        quad = _track([t for t, _ in ref_track], [T for _, T in ref_track])

    def arr(pair: tuple[list, list]) -> tuple[np.ndarray, np.ndarray]:
        return np.array(pair[0]), np.array(pair[1]).reshape(-1, 3)

    return RunSeries(
        path=path,
        quad=quad,
        ship=_track(ship_t, ship_T),
        nav=nav,
        gps_quad=arr(gps[GpsSource.QUAD]),
        gps_ship=arr(gps[GpsSource.SHIP]),
        phases=phases,
        heading_bias=(np.array(hb_t), np.array(hb)),
        tag_t_s=np.array(tag_t),
        end_s=end_ns / NS,
        datum=datum,
        extra=dict(run_meta),
        contact=(last_quad[touchdown_ns], last_ship[touchdown_ns])
        if touchdown_ns is not None and touchdown_ns in last_quad and touchdown_ns in last_ship
        else None,
        reference=reference,
        wind=(np.array(wind_t), np.array(wind).reshape(-1, 3)),
    )
