"""The paper's figures and Table I from one run's log (``shipnav plot``).

- Fig. 4: trajectories of the quadrotor and the ship with orientation;
- Fig. 5: relative position error, estimate vs GPS-only, against time;
- Fig. 6: the tag (pad) attitude in BFI, estimate vs truth;
- Fig. 7: tracking: the true horizontal position of the pad relative to the vehicle;
- wind: the estimated wind per horizontal axis of E with its 2-sigma band, against ``/truth/wind``
  (``wind.png``, when the estimates carry a wind);
- Table I: per-stage RMS (relative estimate, GPS-only relative, tracking), markdown.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import itertools

import matplotlib.pyplot as plt
import numpy as np

from shipnav.errors import LogError
from shipnav.evaluation.atomic import replacing, write_text_atomic
from shipnav.evaluation.metrics import rms_by_phase
from shipnav.evaluation.series import RunSeries, phase_at
from shipnav.frames import euler_zyx_from_R
from shipnav.metrics_core import wind_rms
from shipnav.records import UNKNOWN_WIND_VAR

__all__ = ["PlotResult", "phase_bands", "save_figure", "stage_rms_table", "write_paper_figures"]

PHASE_COLOURS = {"rendezvous": "#dbe9f6", "acquire": "#fde9c9", "track": "#d9f0d3", "descend": "#c2e4bc", "abort": "#f6d2d2"}


@dataclass(frozen=True, slots=True)
class PlotResult:
    files: list[Path]
    table_markdown: str


def phase_bands(ax, phases: list[tuple[float, str]], end_s: float, *, labels: bool = True) -> list:
    """Shade each mission phase ``(start_s, name)`` up to ``end_s``; label it in the plot, or not.

    Returns one legend handle per phase name, for a phase legend in place of the in-plot labels.
    """
    from matplotlib.patches import Patch

    bounds = [*[(float(t), str(n)) for t, n in phases], (end_s, "")]
    for (t0, name), (t1, _) in itertools.pairwise(bounds):
        ax.axvspan(t0, t1, color=PHASE_COLOURS.get(name, "#eeeeee"), alpha=0.6, lw=0)
    if labels:
        for t0, name in bounds[:-1]:
            ax.text(t0, 1.0, f" {name}", transform=ax.get_xaxis_transform(), fontsize=7, va="top", rotation=90, color="#555555")
    names = dict.fromkeys(n for (t0, n), (t1, _) in itertools.pairwise(bounds) if t1 > t0)
    return [Patch(color=PHASE_COLOURS.get(n, "#eeeeee"), alpha=0.6, lw=0, label=n) for n in names]


def _phase_legend(ax, handles: list) -> None:
    """The phases as a row of patches under the axes (the data legend stays where it is)."""
    if not handles:
        return
    if ax.get_legend() is not None:
        ax.add_artist(ax.get_legend())
    ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=len(handles), fontsize=8, frameon=False)


def stage_rms_table(series: RunSeries) -> tuple[dict[str, dict[str, float | None]], str]:
    """Table I: per-stage RMS of the relative estimate error, the GPS-only relative error, and tracking."""
    if not series.has_truth or not series.nav:
        raise LogError(f"{series.path}: Table I needs truth (/truth/quad, /truth/ship) and estimates (/estimate/nav)")
    nav = series.nav_arrays()
    t = nav["t_s"]
    phase = phase_at(series.phases, t)
    true_rel = series.true_relative_at(t)
    est_err = np.hypot(*(nav["p_Qp_M"][:, :2] - true_rel[:, :2]).T)
    est_err[~nav["valid"]] = np.nan  # no relative estimate: no error sample
    tracking = np.hypot(*true_rel[:, :2].T)
    tracking[~np.isin(phase, ("track", "descend"))] = np.nan  # tracking is a stage-C figure
    columns = {"relative_estimate_m": est_err, "relative_gps_m": series.gps_relative_error_at(t), "tracking_m": tracking}
    rows = rms_by_phase(phase, columns)

    def fmt(v: float | None) -> str:
        return "-" if v is None else f"{v:.3f}"

    lines = ["| stage | relative estimate RMS (m) | GPS-only relative RMS (m) | tracking RMS (m) |", "| --- | --- | --- | --- |"]
    lines += [f"| {k} | {fmt(v['relative_estimate_m'])} | {fmt(v['relative_gps_m'])} | {fmt(v['tracking_m'])} |" for k, v in rows.items()]
    return rows, "\n".join(lines) + "\n"


def write_paper_figures(series: RunSeries, out_dir: Path) -> PlotResult:
    """Write Figs. 4-7 as PNGs and Table I as markdown into ``out_dir``."""
    if not series.has_truth:
        raise LogError(f"{series.path}: the paper's figures need the truth topics /truth/quad and /truth/ship")
    out_dir.mkdir(parents=True, exist_ok=True)
    files: list[Path] = []
    nav = series.nav_arrays() if series.nav else None
    quad, ship = series.quad, series.ship
    assert quad is not None and ship is not None

    # Fig. 4: trajectories with orientation
    fig, ax = plt.subplots(figsize=(7, 6))
    ax.plot(quad.p[:, 0], quad.p[:, 1], color="C0", lw=1.2, label="quadrotor (truth)")
    ax.plot(ship.p[:, 0], ship.p[:, 1], color="C1", lw=1.2, label="landing pad (truth)")
    if nav is not None:
        ax.plot(nav["p_E_Q"][:, 0], nav["p_E_Q"][:, 1], color="C0", lw=0.6, ls="--", label="quadrotor (estimate)")
        ax.plot(nav["p_E_S"][:, 0], nav["p_E_S"][:, 1], color="C1", lw=0.6, ls="--", label="ship (estimate)")
    span = float(np.ptp(np.vstack([quad.p[:, :2], ship.p[:, :2]]), axis=0).max())
    for track, colour in ((quad, "C0"), (ship, "C1")):
        idx = np.linspace(0, len(track.t_s) - 1, 15).astype(int)
        axis = 1 if track is ship else 0  # the pad's forward axis is y, the body's x
        ax.quiver(track.p[idx, 0], track.p[idx, 1], track.R[idx, 0, axis], track.R[idx, 1, axis], color=colour,
                  angles="xy", scale_units="xy", scale=1.0 / (0.04 * span), width=0.004)  # fmt: skip
    ax.plot(*quad.p[0, :2], "o", color="C0", ms=6, mfc="white", label="start")
    ax.plot(*quad.p[-1, :2], "x", color="k", ms=8, mew=2, label=f"end ({series.end_s:.0f} s)")
    points = np.vstack([quad.p[:, :2], ship.p[:, :2]] + ([nav["p_E_Q"][:, :2], nav["p_E_S"][:, :2]] if nav is not None else []))
    points = points[np.all(np.isfinite(points), axis=1)]
    lo, hi = points.min(axis=0), points.max(axis=0)
    pad = 0.08 * max(float((hi - lo).max()), 1.0)
    ax.set_xlim(lo[0] - pad, hi[0] + pad)
    ax.set_ylim(lo[1] - pad, hi[1] + pad)
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    ax.set_aspect("equal", adjustable="box")
    ax.set_title("Fig. 4: trajectories in E (arrows: heading)")
    ax.legend(fontsize=8, loc="best")
    files.append(save_figure(fig, out_dir / "fig4_trajectories.png"))

    if nav is not None:
        t = nav["t_s"]
        true_rel = series.true_relative_at(t)
        err = np.hypot(*(nav["p_Qp_M"][:, :2] - true_rel[:, :2]).T)
        err[~nav["valid"]] = np.nan
        # Fig. 5: relative error, estimate vs GPS-only
        fig, ax = plt.subplots(figsize=(8, 4.4))
        phases = phase_bands(ax, series.phases, series.end_s, labels=False)
        ax.plot(t, series.gps_relative_error_at(t), color="C3", lw=1, label="GPS-only relative error")
        ax.plot(t, err, color="C2", lw=1, label=f"relative estimate error ({series.extra.get('estimator', 'estimate')})")
        ax.set_yscale("log")
        ax.set_xlim(0.0, series.end_s)
        ax.set_xlabel("time (s)")
        ax.set_ylabel("horizontal relative error (m)")
        ax.set_title("Fig. 5: relative position error (shading: mission phase)")
        ax.legend(fontsize=8, loc="lower left")
        _phase_legend(ax, phases)
        files.append(save_figure(fig, out_dir / "fig5_relative_error.png"))

        # Fig. 6: tag attitude in BFI vs truth
        valid = nav["valid"]
        fig, axes = plt.subplots(3, 1, figsize=(8, 6), sharex=True)
        true_R = series.true_R_Qp_M_at(t)
        est_e = np.degrees(np.array([euler_zyx_from_R(R) for R in nav["R_Qp_M"]]).reshape(-1, 3))
        true_e = np.degrees(np.array([euler_zyx_from_R(R) for R in true_R]).reshape(-1, 3))
        for k, (axk, name) in enumerate(zip(axes, ("roll", "pitch", "yaw"), strict=True)):
            axk.plot(t, true_e[:, k], color="k", lw=0.8, label="truth")
            axk.plot(t[valid], est_e[valid, k], ".", ms=1.5, color="C2", label="estimate (relative estimate valid)")
            axk.set_ylabel(f"{name} (deg)")
        axes[0].legend(fontsize=8, loc="upper left", markerscale=4)
        axes[0].set_title("Fig. 6: pad attitude in the BFI frame")
        axes[-1].set_xlabel("time (s)")
        files.append(save_figure(fig, out_dir / "fig6_tag_attitude.png"))

        # Fig. 7: tracking in stage C
        phase = phase_at(series.phases, t)
        sel = np.isin(phase, ["track", "descend"])
        fig, axes = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
        for k, (axk, name) in enumerate(zip(axes, ("x (BFI)", "y (BFI)"), strict=True)):
            axk.plot(t[sel], true_rel[sel, k], color="k", lw=0.8, label="truth")
            axk.plot(t[sel & valid], nav["p_Qp_M"][sel & valid, k], color="C2", lw=0.8, label="estimate")
            axk.axhline(0, color="#888888", lw=0.5)
            axk.set_ylabel(f"pad {name} (m)")
        axes[0].legend(fontsize=8)
        axes[0].set_title("Fig. 7: relative tracking (pad position in BFI)")
        axes[-1].set_xlabel("time (s)")
        files.append(save_figure(fig, out_dir / "fig7_tracking.png"))

        wind_file = _wind_figure(series, out_dir)
        if wind_file is not None:
            files.append(wind_file)

    _, table = stage_rms_table(series) if nav is not None else ({}, "")
    if table:
        write_text_atomic(out_dir / "table1_stage_rms.md", table)
        files.append(out_dir / "table1_stage_rms.md")
    return PlotResult(files, table)


def _wind_figure(series: RunSeries, out_dir: Path) -> Path | None:
    """The estimated wind (east, north) with its 2-sigma band against the truth; None when no estimate has a wind."""
    t = np.array([e.stamp_ns for e in series.nav], dtype=float) / 1e9
    w = np.array([e.wind_E_mps for e in series.nav]).reshape(-1, 3)
    P = np.array([e.cov_wind for e in series.nav]).reshape(-1, 3, 3)
    known = np.maximum(P[:, 0, 0], P[:, 1, 1]) < UNKNOWN_WIND_VAR / 10.0
    if not np.any(known):
        return None
    truth = series.true_wind_at(t)
    score = wind_rms(t, w, P, truth) if truth is not None else None
    fig, axes = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
    for k, (axk, name) in enumerate(zip(axes, ("east", "north"), strict=True)):
        sd = np.sqrt(np.maximum(P[:, k, k], 0.0))
        est = np.where(known, w[:, k], np.nan)
        axk.fill_between(t, est - 2 * sd, est + 2 * sd, where=known, color="C2", alpha=0.25, lw=0, label="estimate 2-sigma")
        axk.plot(t, est, color="C2", lw=0.9, label=f"estimate ({series.extra.get('estimator', 'estimate')})")
        if truth is not None:
            axk.plot(series.wind[0], series.wind[1][:, k], color="k", lw=0.6, label="truth (/truth/wind)")
        shown = np.concatenate([est[known], [] if truth is None else series.wind[1][:, k]])
        axk.set_ylim(float(np.nanmin(shown)) - 3.0, float(np.nanmax(shown)) + 3.0)  # the prior's band would flatten the rest
        rms_k = None if score is None else score[name]
        axk.set_ylabel(f"wind {name} (m/s)" + ("" if rms_k is None else f"\nRMS {rms_k:.2f}"))
    axes[0].legend(fontsize=8, loc="upper right")
    axes[0].set_title(f"Wind in E (RMS from {score['after_s']:g} s after the first estimate)" if score else "Wind in E")
    axes[-1].set_xlabel("time (s)")
    axes[-1].set_xlim(0.0, series.end_s)
    return save_figure(fig, out_dir / "wind.png")


def save_figure(fig, path: Path, dpi: int = 120) -> Path:
    """Lay out, write (to a temporary name, then renamed) and close a figure."""
    fig.tight_layout()
    with replacing(path) as tmp:
        fig.savefig(tmp, dpi=dpi, bbox_inches="tight")  # legends placed outside the axes stay on the canvas
    plt.close(fig)
    return path
