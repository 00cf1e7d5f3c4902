"""The sweep's report: the runs grouped and reduced (:func:`summarize`), as JSON, markdown and a PNG.

Per group of estimator and condition: success rate with its Wilson 95% interval,
touchdown error percentiles, per-phase RMS pooled over runs
(:mod:`shipnav.evaluation.metrics`). :func:`write_summary` writes ``DIR/summary.json``,
``DIR/summary.md`` and ``DIR/success_rate.png``.
"""

from __future__ import annotations

import itertools
import json
import os
from pathlib import Path
from typing import Any

from shipnav.evaluation.atomic import replacing, write_text_atomic
from shipnav.evaluation.metrics import aggregate_phase_rms, mean_interval, paired_difference_interval, percentiles, wilson_interval
from shipnav.evaluation.sweep.plan import SweepPlan, json_value, spec_json
from shipnav.evaluation.sweep.results import RESULTS_FILE, SUCCESS_PNG, SUMMARY_JSON, SUMMARY_MD
from shipnav.metrics_core import pool_nees
from shipnav.overrides import canonical

__all__ = ["plot_success_rate", "summarize", "summary_markdown", "write_summary"]


def summarize(plan: SweepPlan, records: Any) -> dict[str, Any]:
    """Group the plan's runs by estimator and condition and reduce each group.

    Per group: ``n_runs`` (finished, errors excluded), ``n_errors``, ``n_missing`` (planned,
    not yet run), ``outcomes`` counts, ``success`` = landings / n_runs with its Wilson 95%
    interval, touchdown ``horizontal_error_m`` and ``vertical_speed_mps`` percentiles over
    the runs that touched the deck (landed, crashed or missed), and per-phase RMS pooled
    over runs (:func:`~shipnav.evaluation.metrics.aggregate_phase_rms`), as is the wind estimate's RMS per
    horizontal axis (``wind_rms_mps``: ``east``, ``north``). Records of runs
    outside the plan (an earlier, larger sweep in the same directory) are left out.
    """
    by_id = {r["run_id"]: r for r in records}  # a later record of a run (retried) supersedes an earlier one
    in_plan: dict[tuple[str, str], list[tuple[int, dict[str, Any]]]] = {}
    for run_id, record in by_id.items():
        where = plan.tasks.locate(run_id)
        if where is not None:
            in_plan.setdefault((where[0].condition_id, where[1]), []).append((where[2], record))
    n_seeds = len(plan.seeds)
    groups = []
    by_seed: dict[tuple[str, str], dict[int, dict[str, Any]]] = {}
    for cond in plan.conditions:
        for estimator in plan.spec.estimators:
            found = [r for _, r in sorted(in_plan.get((cond.condition_id, estimator), []), key=lambda item: item[0])]
            ok = [r for r in found if r["status"] == "ok"]
            errors = [r for r in found if r["status"] != "ok"]
            outcomes: dict[str, int] = {}
            for r in ok:
                outcomes[r["outcome"]] = outcomes.get(r["outcome"], 0) + 1
            k, n = outcomes.get("landed", 0), len(ok)
            lo, hi = wilson_interval(k, n)
            touch = [r["touchdown"] for r in ok if r.get("touchdown", {}).get("horizontal_error_m") is not None]
            rms = aggregate_phase_rms(r.get("rms") or {} for r in ok)
            stage_c = aggregate_phase_rms({"stage_c": (r.get("rms") or {}).get(p) or {}} for r in ok for p in STAGE_C).get("stage_c", {})
            transients = [r["switch_transient"] for r in ok if (r.get("switch_transient") or {}).get("peak_m") is not None]
            settled = [t["settling_s"] for t in transients if t.get("settling_s") is not None]
            wind = aggregate_phase_rms({"wind": {k: (r.get("wind_rms_mps") or {}).get(k) for k in ("east", "north")}} for r in ok).get(
                "wind", {}
            )
            sim_s, cpu_s = sum(r.get("sim_time_s") or 0.0 for r in ok), sum(r.get("cpu_time_s") or 0.0 for r in ok)
            groups.append(
                {
                    "estimator": estimator,
                    "condition_id": cond.condition_id,
                    "scenario": cond.scenario_source,
                    "scenario_name": cond.scenario.scenario.name,
                    "condition": {key: json_value(v) for key, v in cond.values},
                    "n_runs": n,
                    "n_errors": len(errors),
                    "n_missing": n_seeds - len(found),
                    "errors": sorted({r.get("error") or "" for r in errors})[:5],
                    "outcomes": dict(sorted(outcomes.items())),
                    "success": {"landed": k, "n": n, "rate": (k / n) if n else None, "wilson95": [lo, hi]},
                    "touchdown": {
                        "n": len(touch),
                        "horizontal_error_m": percentiles(t["horizontal_error_m"] for t in touch),
                        "vertical_speed_mps": percentiles(t["vertical_speed_mps"] for t in touch),
                    },
                    "rms": {ph: {m: v.to_dict() for m, v in ms.items()} for ph, ms in rms.items()},
                    "rms_stage_c": {m: v.to_dict() for m, v in stage_c.items()},
                    "switch_transient": {
                        "n": len(transients),
                        "peak_m": percentiles(t["peak_m"] for t in transients),
                        "settled": len(settled),
                        "settling_s": percentiles(settled),
                    },
                    "nees": {key: pool_nees([(r.get("nees") or {}).get(key) or {} for r in ok]) for key in NEES_KEYS},
                    "wind_rms_mps": {k: v.to_dict() for k, v in wind.items()},
                    "wall_time_s_mean": (sum(r["wall_time_s"] for r in ok) / n) if n else None,
                    "realtime_factor_cpu": (sim_s / cpu_s) if cpu_s > 0 else None,
                    "realtime_factor_wall_mean": (sum(r["sim_time_s"] / r["wall_time_s"] for r in ok if r.get("wall_time_s")) / n)
                    if n and all(r.get("wall_time_s") and r.get("sim_time_s") is not None for r in ok)
                    else None,
                }
            )
            by_seed[(cond.condition_id, estimator)] = {seed: r for seed, r in in_plan.get((cond.condition_id, estimator), [])}
    return {"sweep": spec_json(plan.spec), "n_planned": len(plan.tasks), "groups": groups, "paired": _paired(plan, by_seed)}


STAGE_C = ("track", "descend")  # the phases under relative control: the paper's stage C
NEES_KEYS = ("relative_position", "quad_position")  # the run summary's ``nees`` entries


def _paired(plan: SweepPlan, by_seed: dict[tuple[str, str], dict[int, dict[str, Any]]]) -> list[dict[str, Any]]:
    """Paired comparisons over the seeds both sides finished: the first estimator against each
    other one (per condition), and the first grid point of a scenario against each other one
    (per estimator). Differences are ``b - a``."""
    pairs: list[tuple[str, str, str, str]] = []
    estimators = plan.spec.estimators
    for cond in plan.conditions:
        pairs += [(cond.condition_id, estimators[0], cond.condition_id, b) for b in estimators[1:]]
    if plan.spec.grid:
        for source in plan.spec.scenarios:
            conds = [c.condition_id for c in plan.conditions if c.scenario_source == source]
            pairs += [(conds[0], e, b, e) for e in estimators for b in conds[1:]]
    out = []
    for cond_a, est_a, cond_b, est_b in pairs:
        runs_a, runs_b = by_seed.get((cond_a, est_a), {}), by_seed.get((cond_b, est_b), {})
        seeds = sorted(s for s in runs_a.keys() & runs_b.keys() if runs_a[s]["status"] == runs_b[s]["status"] == "ok")
        la = [bool(runs_a[s].get("landed")) for s in seeds]
        lb = [bool(runs_b[s].get("landed")) for s in seeds]
        counts = {
            "both": sum(a and b for a, b in zip(la, lb, strict=True)),
            "only_b": sum(b and not a for a, b in zip(la, lb, strict=True)),
            "only_a": sum(a and not b for a, b in zip(la, lb, strict=True)),
            "neither": sum(not a and not b for a, b in zip(la, lb, strict=True)),
        }
        d, lo, hi = paired_difference_interval(counts["both"], counts["only_b"], counts["only_a"], counts["neither"])
        diffs = [
            runs_b[s]["touchdown"]["horizontal_error_m"] - runs_a[s]["touchdown"]["horizontal_error_m"]
            for s in seeds
            if (runs_a[s].get("touchdown") or {}).get("horizontal_error_m") is not None
            and (runs_b[s].get("touchdown") or {}).get("horizontal_error_m") is not None
        ]
        out.append(
            {
                "a": {"condition_id": cond_a, "estimator": est_a},
                "b": {"condition_id": cond_b, "estimator": est_b},
                "n_seeds": len(seeds),
                "landed": counts,
                "landed_difference": {"b_minus_a": d if seeds else None, "newcombe95": [lo, hi]},
                "touchdown_error_difference_m": {"n": len(diffs), **mean_interval(diffs), "median": percentiles(diffs, (50.0,))["p50"]},
                "only_a_seeds": [s for s, a, b in zip(seeds, la, lb, strict=True) if a and not b][:20],
                "only_b_seeds": [s for s, a, b in zip(seeds, la, lb, strict=True) if b and not a][:20],
            }
        )
    return out


def _f(value: float | None, fmt: str = ".2f") -> str:
    return "-" if value is None else format(value, fmt)


def _nees_cell(group: dict[str, Any]) -> str:
    """The pooled mean NEES of the relative and the quadrotor position, ``-`` where a run has none."""
    nees = group.get("nees") or {}
    return " / ".join(_f((nees.get(k) or {}).get("mean")) for k in NEES_KEYS)


def summary_markdown(summary: dict[str, Any]) -> str:
    """The summary as markdown: a success/touchdown table and a per-phase RMS table."""
    sweep = summary["sweep"]
    lines = [
        "# Sweep summary",
        "",
        f"Scenarios {', '.join(sweep['scenarios'])}; estimators {', '.join(sweep['estimators'])}; "
        f"seeds {sweep['seeds']} ({sweep['n_seeds']}); {summary['n_planned']} runs planned.",
        "",
        "Success = landed / finished runs (errors excluded); 95% Wilson interval. Touchdown percentiles over runs that touched the deck.",
        "",
        "| estimator | condition | runs | errors | missing | landed | success (95% CI) | outcomes "
        "| touchdown err p50/p90/p95 (m) | vertical speed p50/p95 (m/s) |",
        "| --- | --- | ---: | ---: | ---: | ---: | --- | --- | --- | --- |",
    ]
    for g in summary["groups"]:
        s, td = g["success"], g["touchdown"]
        h, v = td["horizontal_error_m"], td["vertical_speed_mps"]
        rate = "-" if s["rate"] is None else f"{100 * s['rate']:.1f}% [{100 * s['wilson95'][0]:.1f}, {100 * s['wilson95'][1]:.1f}]"
        outcomes = ", ".join(f"{k} {n}" for k, n in g["outcomes"].items()) or "-"
        lines.append(
            f"| {g['estimator']} | {g['condition_id']} | {g['n_runs']} | {g['n_errors']} | {g['n_missing']} | {s['landed']} | {rate} "
            f"| {outcomes} | {_f(h['p50'])} / {_f(h['p90'])} / {_f(h['p95'])} | {_f(v['p50'])} / {_f(v['p95'])} |"
        )
    lines += [
        "",
        "Per-phase RMS pooled over runs, sqrt(mean of the runs' RMS^2) (m); in parentheses the number of runs with a value.",
        "",
        "| estimator | condition | phase | relative estimate | relative GPS | tracking |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for g in summary["groups"]:
        for phase, metrics in g["rms"].items():
            cells = []
            for metric in ("relative_estimate_m", "relative_gps_m", "tracking_m"):
                m = metrics.get(metric)
                cells.append("-" if m is None or m["pooled"] is None else f"{m['pooled']:.3f} ({m['n']})")
            lines.append(f"| {g['estimator']} | {g['condition_id']} | {phase} | {' | '.join(cells)} |")
    lines += [
        "",
        "Stage C (track and descend) pooled over runs and both phases (m); switch to relative control: "
        "tracking-error peak and settling below 0.5 m; speed: simulated seconds per CPU second.",
        "",
        "| estimator | condition | stage-C relative estimate | stage-C relative GPS | stage-C tracking "
        "| switch peak p50/p95 (m) | settled (runs), settling p50 (s) | NEES relative / quadrotor (3 dof) | x real time (CPU) "
        "| wind RMS E / N (m/s) |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | ---: | --- |",
    ]
    for g in summary["groups"]:
        sc, st = g.get("rms_stage_c") or {}, g.get("switch_transient") or {}
        cells = [_f((sc.get(m) or {}).get("pooled"), ".3f") for m in ("relative_estimate_m", "relative_gps_m", "tracking_m")]
        peak, settle = st.get("peak_m") or {}, st.get("settling_s") or {}
        lines.append(
            f"| {g['estimator']} | {g['condition_id']} | {' | '.join(cells)} | {_f(peak.get('p50'))} / {_f(peak.get('p95'))} "
            f"| {st.get('settled', 0)}/{st.get('n', 0)}, {_f(settle.get('p50'), '.1f')} | {_nees_cell(g)} "
            f"| {_f(g.get('realtime_factor_cpu'), '.1f')} "
            f"| {_f(((g.get('wind_rms_mps') or {}).get('east') or {}).get('pooled'), '.2f')} / "
            f"{_f(((g.get('wind_rms_mps') or {}).get('north') or {}).get('pooled'), '.2f')} |"
        )
    if summary.get("paired"):
        lines += [
            "",
            "Paired on the same seeds (b - a): landing-rate difference with Newcombe's 95% interval, and the touchdown "
            "error difference over seeds where both touched down (mean with its t interval).",
            "",
            "| a | b | seeds | landed both / only a / only b / neither | landed b - a (95% CI) | touchdown err b - a (m) |",
            "| --- | --- | ---: | --- | --- | --- |",
        ]
        for p in summary["paired"]:
            c, d, t = p["landed"], p["landed_difference"], p["touchdown_error_difference_m"]
            lo, hi = d["newcombe95"]
            diff = "-" if d["b_minus_a"] is None else f"{100 * d['b_minus_a']:+.1f} pp [{100 * lo:+.1f}, {100 * hi:+.1f}]"
            td = "-" if t["mean"] is None else f"{t['mean']:+.3f}" + ("" if t["low"] is None else f" [{t['low']:+.3f}, {t['high']:+.3f}]")
            lines.append(
                f"| {p['a']['estimator']} {p['a']['condition_id']} | {p['b']['estimator']} {p['b']['condition_id']} | {p['n_seeds']} "
                f"| {c['both']} / {c['only_a']} / {c['only_b']} / {c['neither']} | {diff} | {td} (n {t['n']}) |"
            )
    errors = [(g["estimator"], g["condition_id"], e) for g in summary["groups"] for e in g["errors"]]
    if errors:
        lines += ["", "Errors (first of each kind):", ""]
        lines += [f"- {est} / {cond}: {msg}" for est, cond, msg in errors]
    return "\n".join(lines) + "\n"


def _scenario_labels(summary: dict[str, Any]) -> dict[str, str]:
    """Scenario source -> its name for figures (the file stem where two sources share a name)."""
    names = {g["scenario"]: g.get("scenario_name") or Path(g["scenario"]).stem for g in summary["groups"]}
    repeated = {n for n in names.values() if list(names.values()).count(n) > 1}
    return {src: (Path(src).stem if name in repeated else name) for src, name in names.items()}


def plot_success_rate(summary: dict[str, Any], path: str | os.PathLike[str]) -> Path:
    """PNG of the success rate (Wilson 95% bars) against the first swept grid key.

    One series per estimator, scenario and value of the other grid keys, each offset a little
    along x so that equal rates stand side by side; with no grid the x axis is the scenario
    (by name). The legend sits below the axes, inside the figure.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    grid_keys = list(summary["sweep"]["grid"])
    x_key = grid_keys[0] if grid_keys else None
    names = _scenario_labels(summary)
    several = len(summary["sweep"]["scenarios"]) > 1
    lines: dict[str, list[tuple[Any, float, float, float]]] = {}
    for g in summary["groups"]:
        if g["success"]["rate"] is None:
            continue
        x = g["condition"][x_key] if x_key else names[g["scenario"]]
        rest = [f"{k}={canonical(v)}" for k, v in g["condition"].items() if k != x_key]
        label = ", ".join([g["estimator"], *([names[g["scenario"]]] if x_key and several else []), *rest])
        lo, hi = g["success"]["wilson95"]
        lines.setdefault(label, []).append((x, g["success"]["rate"], lo, hi))
    numeric = x_key is not None and all(
        isinstance(p[0], (int, float)) and not isinstance(p[0], bool) for pts in lines.values() for p in pts
    )
    if numeric:
        xs_all = sorted({float(p[0]) for pts in lines.values() for p in pts})
        spacing = min((b - a for a, b in itertools.pairwise(xs_all)), default=1.0) or 1.0
        categories: list[str] = []
    else:
        order = [names[s] for s in summary["sweep"]["scenarios"]] if x_key is None else []
        seen = {canonical(p[0]) for pts in lines.values() for p in pts}
        categories = [c for c in order if c in seen] or sorted(seen)
        spacing = 1.0
    n_series = max(1, len(lines))
    width = 0.6 * spacing / n_series if n_series > 1 else 0.0  # the spread of one x's series
    fig, ax = plt.subplots(figsize=(7.0, 4.6), layout="constrained")
    for k, (label, pts) in enumerate(lines.items()):
        pts = sorted(pts, key=lambda p: p[0] if numeric else categories.index(canonical(p[0])))
        offset = (k - (n_series - 1) / 2) * width
        xs = [(float(p[0]) if numeric else categories.index(canonical(p[0]))) + offset for p in pts]
        rates = [100 * p[1] for p in pts]
        err = [[100 * max(0.0, p[1] - p[2]) for p in pts], [100 * max(0.0, p[3] - p[1]) for p in pts]]
        ax.errorbar(xs, rates, yerr=err, marker="o", capsize=3, linestyle="-" if numeric else "none", label=label)
    if numeric:
        ax.set_xticks(xs_all, [canonical(v) for v in xs_all])
    else:
        ax.set_xticks(range(len(categories)), categories)
        ax.set_xlim(-0.5, len(categories) - 0.5)
    ax.set_xlabel(x_key or "scenario")
    ax.set_ylabel("landed (%)")
    ax.set_ylim(-3, 103)
    ax.grid(alpha=0.3)
    if lines:
        fig.legend(loc="outside lower center", ncol=min(3, n_series), fontsize=8, frameon=False)
    ax.set_title(f"Landing success over {summary['sweep']['n_seeds']} seeds (bars: Wilson 95% interval)", fontsize=10)
    path = Path(path)
    try:
        with replacing(path) as tmp:
            fig.savefig(tmp, dpi=120)
    finally:
        plt.close(fig)
    return path


def write_summary(summary: dict[str, Any], out: Path) -> tuple[Path, ...]:
    """``summary.json``, ``summary.md`` and ``success_rate.png`` in ``out``, each written whole
    (:mod:`shipnav.evaluation.atomic`): a failure leaves the previous files as they were."""
    json_path, md_path = out / SUMMARY_JSON, out / SUMMARY_MD
    text_json = json.dumps(summary, indent=2, allow_nan=False) + "\n"
    text_md = summary_markdown(summary)
    png = plot_success_rate(summary, out / SUCCESS_PNG)
    write_text_atomic(json_path, text_json)
    write_text_atomic(md_path, text_md)
    return (out / RESULTS_FILE, json_path, md_path, png)
