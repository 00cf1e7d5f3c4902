"""The plots of ``shipnav compare`` (from the per-log results of :func:`shipnav.evaluation.compare.compare_logs`).

- ``compare_relative_error.png``: horizontal relative error against time, one line per
  estimator, with the GPS-only baseline and the mission phases as bands (first log with truth);
- ``compare_heading_bias.png``: heading-bias estimate with its 3-sigma bounds
  :math:`\\hat b_\\psi \\pm 3\\sqrt{P_{b_\\psi}}` against the truth (same log);
- ``compare_nees.png``: relative-position NEES against time with the one-sample chi-square
  95% band (3 dof) (same log);
- ``compare_error_cdf.png``: empirical CDF of the stage-C horizontal relative error over
  every log, per estimator, with the GPS-only baseline.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from shipnav.evaluation.metrics import nees_band
from shipnav.evaluation.plots import phase_bands, save_figure

__all__ = ["write_compare_plots"]

STAGE_C = ("track", "descend")


def write_compare_plots(results: Sequence[dict[str, Any]], estimators: Sequence[str], out_dir: Path) -> list[Path]:
    """Write the four comparison figures into ``out_dir``; returns their paths (none without truth)."""
    files: list[Path] = []

    def has_errors(r: dict[str, Any]) -> bool:
        return bool(r.get("facts", {}).get("truth")) and any("relative_horizontal_m" in s for s in r.get("series", {}).values())

    first = next((r for r in results if has_errors(r)), None)
    if first is None:
        return files
    phases, end_s = first["facts"]["phases"], first["facts"]["duration_s"]
    name_of_log = Path(first["log"]).name

    fig, ax = plt.subplots(figsize=(9, 4))
    phase_bands(ax, phases, end_s)
    gps_drawn = False
    for k, name in enumerate(estimators):
        s = first["series"].get(name)
        if not s or "relative_horizontal_m" not in s:
            continue
        if not gps_drawn:
            ax.plot(s["t_s"], s["gps_relative_horizontal_m"], color="k", lw=0.8, label="GPS-only")
            gps_drawn = True
        ax.plot(s["t_s"], s["relative_horizontal_m"], color=f"C{k}", lw=0.9, label=name)
    ax.set_yscale("log")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("horizontal relative error (m)")
    ax.set_title(f"relative position error ({name_of_log})")
    ax.legend(fontsize=8)
    files.append(save_figure(fig, out_dir / "compare_relative_error.png", dpi=110))

    fig, ax = plt.subplots(figsize=(9, 4))
    phase_bands(ax, phases, end_s)
    truth_drawn = False
    for k, name in enumerate(estimators):
        s = first["series"].get(name)
        if not s or "heading_bias_est_rad" not in s:
            continue
        if not truth_drawn and np.any(np.isfinite(s["heading_bias_true_rad"])):
            ax.plot(s["t_s"], np.degrees(s["heading_bias_true_rad"]), color="k", lw=1.2, label="truth")
            truth_drawn = True
        est = np.degrees(s["heading_bias_est_rad"])
        three_sigma = 3.0 * np.degrees(np.sqrt(np.maximum(s["heading_bias_var_rad2"], 0.0)))
        ax.plot(s["t_s"], est, color=f"C{k}", lw=0.9, label=name)
        ax.fill_between(s["t_s"], est - three_sigma, est + three_sigma, color=f"C{k}", alpha=0.15, lw=0)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("heading bias (deg)")
    ax.set_title("heading-bias estimate with 3-sigma bounds vs truth")
    ax.legend(fontsize=8)
    files.append(save_figure(fig, out_dir / "compare_heading_bias.png", dpi=110))

    fig, ax = plt.subplots(figsize=(9, 4))
    phase_bands(ax, phases, end_s)
    lo, hi = nees_band(3, 1)
    for k, name in enumerate(estimators):
        s = first["series"].get(name)
        if not s or len(s.get("nees_relative", [])) == 0:
            continue
        label = f"{name} (mean {np.mean(s['nees_relative']):.2f})"
        ax.plot(s["nees_relative_t_s"], s["nees_relative"], ".", ms=1.5, color=f"C{k}", label=label)
    ax.axhline(lo, color="k", ls="--", lw=0.8, label=f"95% band, 3 dof [{lo:.2f}, {hi:.2f}]")
    ax.axhline(hi, color="k", ls="--", lw=0.8)
    ax.set_yscale("log")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("relative position NEES")
    ax.set_title("relative-position NEES (consistent filter: ~95% of points inside the band)")
    ax.legend(fontsize=8)
    files.append(save_figure(fig, out_dir / "compare_nees.png", dpi=110))

    fig, ax = plt.subplots(figsize=(7, 4.5))
    gps_by_log: dict[int, np.ndarray] = {}
    for k, name in enumerate(estimators):
        chunks = []
        for r in results:
            s = r.get("series", {}).get(name)
            if not s or "relative_horizontal_m" not in s:
                continue
            sel = np.isin(s["phase"], STAGE_C)
            chunks.append(s["relative_horizontal_m"][sel])
            gps_by_log.setdefault(int(r["index"]), s["gps_relative_horizontal_m"][sel])
        x = np.concatenate(chunks) if chunks else np.zeros(0)
        x = np.sort(x[np.isfinite(x)])
        if x.size:
            ax.plot(x, np.arange(1, x.size + 1) / x.size, color=f"C{k}", label=f"{name} (p95 {np.percentile(x, 95):.3f} m)")
    g = np.concatenate(list(gps_by_log.values())) if gps_by_log else np.zeros(0)
    g = np.sort(g[np.isfinite(g)])
    if g.size:
        ax.plot(g, np.arange(1, g.size + 1) / g.size, color="k", label=f"GPS-only (p95 {np.percentile(g, 95):.2f} m)")
    ax.set_xscale("log")
    ax.set_xlabel("stage-C horizontal relative error (m)")
    ax.set_ylabel("fraction of samples")
    ax.set_title(f"error CDF over {len(results)} logs")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    files.append(save_figure(fig, out_dir / "compare_error_cdf.png", dpi=110))
    return files
