"""Executing a sweep: one run (:func:`run_task`), the pools that run many, and :func:`run_sweep`.

Runs execute in a local process pool (``workers`` processes, spawned), in this process
(``workers=0``, for debugging), or on a Dask distributed cluster
(``scheduler="tcp://host:port"``). A run that raises is recorded with ``status =
"error"`` and its message, and the sweep goes on. ``resume=True`` skips every run
already in ``results.jsonl`` (a half-written last line, from a kill during the write, is
dropped and its run done again); a run is identified by its scenario, grid point,
estimator and seed, and a resume whose scenario file changed since is refused rather
than mixing two scenarios under one name.
"""

from __future__ import annotations

import contextlib
import itertools
import json
import os
import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from shipnav.errors import ShipnavError, UsageError
from shipnav.evaluation.atomic import owned, write_text_atomic
from shipnav.evaluation.sweep.plan import RunTask, SweepSpec, json_value, plan_sweep, spec_json
from shipnav.evaluation.sweep.report import summarize, write_summary
from shipnav.evaluation.sweep.results import RESULTS_FILE, SPEC_FILE, dumps_record, read_results
from shipnav.evaluation.workers import run_pool
from shipnav.io.scenario import dump_scenario

__all__ = ["ProgressFn", "SweepResult", "run_sweep", "run_task"]


def _identity(task: RunTask) -> dict[str, Any]:
    return {
        "run_id": task.run_id,
        "condition_id": task.condition_id,
        "scenario_source": task.scenario_source,
        "condition": {k: json_value(v) for k, v in task.condition},
        "scenario_sha": task.scenario_sha,
    }


def _error_record(task: RunTask, message: str, wall_time_s: float) -> dict[str, Any]:
    return {
        **_identity(task),
        "status": "error",
        "error": message,
        "scenario": task.scenario.scenario.name,
        "seed": task.seed,
        "estimator": task.estimator,
        "outcome": "error",
        "landed": False,
        "wall_time_s": wall_time_s,
    }


def run_task(task: RunTask) -> dict[str, Any]:
    """Fly one mission and return its results line: identity, ``status`` and the summary JSON.

    ``cpu_time_s`` (this process's CPU time during the run) is added to the summary.
    Any exception of the run becomes ``status = "error"`` with ``"Type: message"``
    (KeyboardInterrupt and SystemExit pass through: they stop the sweep, not the run).
    """
    from shipnav.sim.runner import run_mission

    wall0, cpu0 = time.perf_counter(), time.process_time()
    try:
        if task.log_path is None:
            result = run_mission(task.scenario, estimator=task.estimator, seed=task.seed)
        else:
            from shipnav.io.mcap_log import LogWriter

            Path(task.log_path).parent.mkdir(parents=True, exist_ok=True)
            meta = {"mode": "sweep", "run_id": task.run_id, "seed": str(task.seed), "estimator": task.estimator}
            with LogWriter(task.log_path, force=True, scenario_toml=dump_scenario(task.scenario), metadata=meta) as log:
                result = run_mission(task.scenario, estimator=task.estimator, seed=task.seed, log=log)
        summary = result.summary()
    except Exception as exc:
        return _error_record(task, f"{type(exc).__name__}: {exc}".splitlines()[0], time.perf_counter() - wall0)
    # cpu_time_s beside the runner's wall_time_s: on a shared machine their ratio shows how much CPU the run got.
    return {**_identity(task), "status": "ok", "error": None, **summary, "cpu_time_s": time.process_time() - cpu0}


def _worker_failed(exc: BaseException) -> ShipnavError:
    return ShipnavError(
        f"a worker failed outside a run ({type(exc).__name__}: {exc}); finished runs are kept, --resume runs the rest".splitlines()[0]
    )


def _run_local(tasks: Iterable[RunTask], workers: int) -> Iterator[dict[str, Any]]:
    if workers == 0:
        for task in tasks:
            yield run_task(task)
        return
    # run_task catches the run's own errors: an exception here is a dead worker (BrokenProcessPool)
    yield from run_pool(run_task, tasks, workers, on_error=_worker_failed)


DASK_IN_FLIGHT = 256  # tasks submitted to the scheduler ahead of their results


def _run_dask(tasks: Iterable[RunTask], scheduler: str) -> Iterator[dict[str, Any]]:
    try:
        from distributed import Client
        from distributed import as_completed as dask_as_completed
    except ImportError:
        raise UsageError("--scheduler needs dask.distributed: pip install 'dask[distributed]'") from None
    try:
        client = Client(scheduler, timeout="10s")
    except (OSError, TimeoutError) as exc:
        raise UsageError(f"--scheduler {scheduler}: cannot connect: {exc}") from None
    with client:
        source = iter(tasks)
        pending = {client.submit(run_task, t, pure=False) for t in itertools.islice(source, DASK_IN_FLIGHT)}
        queue = dask_as_completed(list(pending))
        try:
            for future in queue:
                pending.discard(future)
                if future.status != "finished":  # run_task catches the run's own errors: a worker was lost
                    raise _worker_failed(future.exception())
                yield future.result()
                nxt = next(source, None)
                if nxt is not None:
                    new = client.submit(run_task, nxt, pure=False)
                    pending.add(new)
                    queue.add(new)
        finally:
            client.cancel(list(pending))


@dataclass(frozen=True, slots=True)
class SweepResult:
    """What a sweep did: files written, counts, and the summary (see :func:`summarize`)."""

    out_dir: Path
    n_planned: int
    n_skipped: int
    n_run: int
    n_errors: int
    wall_time_s: float
    summary: dict[str, Any]
    files: tuple[Path, ...]


# The parts of a sweep's spec that a resume must share with the sweep already in the directory
# (the seeds may differ: more seeds of the same plan continue it); option names for the message.
_PLAN_KEYS = {"scenarios": "--scenario", "estimators": "--estimators", "grid": "--grid", "overrides": "--set", "keep_logs": "--keep-logs"}


def _check_same_plan(spec_path: Path, spec: SweepSpec) -> None:
    """Refuse a resume whose plan differs from the one recorded in ``sweep.json``, naming what differs."""
    try:
        recorded = json.loads(spec_path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        return  # a results file without its spec (an older sweep): the scenario hashes still guard it
    except (json.JSONDecodeError, UnicodeDecodeError):
        raise UsageError(f"{spec_path}: is not a sweep spec (JSON); use a new --out or --force") from None
    now = spec_json(spec)
    for key, option in _PLAN_KEYS.items():
        if key in recorded and recorded[key] != now[key]:
            raise UsageError(
                f"--resume: {option} {_plan_text(now[key])} here, {_plan_text(recorded[key])} in {spec_path}: resuming would mix "
                "two plans in one results.jsonl (runs under another version of its scenario or settings); "
                "use a new --out, or --force to start over"
            )


def _plan_text(value: Any) -> str:
    if isinstance(value, dict):
        return ", ".join(f"{k}={json.dumps(v)}" for k, v in value.items()) or "(none)"
    if isinstance(value, list):
        return ",".join(map(str, value))
    return json.dumps(value)


ProgressFn = Callable[[int, int, dict[str, Any]], None]


def run_sweep(
    spec: SweepSpec,
    out_dir: str | os.PathLike[str],
    *,
    workers: int = 1,
    scheduler: str | None = None,
    resume: bool = False,
    force: bool = False,
    retry_errors: bool = False,
    progress: ProgressFn | None = None,
    on_start: Callable[[int, int], None] | None = None,
) -> SweepResult:
    """Run the sweep into ``out_dir`` (see the module docstring); returns counts and the summary.

    ``progress(done, total, record)`` is called after each run is written;
    ``on_start(n_already_done, total)`` once, before the first run. An existing
    non-empty ``results.jsonl`` needs ``resume`` (continue) or ``force`` (start over).
    """
    if workers < 0:
        raise UsageError(f"--workers must be >= 0; got {workers}")
    if resume and force:
        raise UsageError("--resume and --force contradict each other: choose one")
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out {out}: exists and is not a directory")
    plan = plan_sweep(spec, out)
    out.mkdir(parents=True, exist_ok=True)
    results_path = out / RESULTS_FILE
    wall0 = time.perf_counter()
    with owned([out]):  # a second sweep onto this folder is refused while this one runs
        existing: dict[str, dict[str, Any]] = {}
        if results_path.exists() and results_path.stat().st_size > 0:
            if force:
                results_path.unlink()
            elif not resume:
                raise UsageError(f"{results_path}: exists; pass --resume to continue that sweep or --force to start over")
            else:
                _check_same_plan(out / SPEC_FILE, spec)
                for record in read_results(results_path, repair=True):
                    existing[record["run_id"]] = record  # a later line (a retried run) supersedes an earlier one
        done: set[str] = set()
        for run_id, record in existing.items():
            where = plan.tasks.locate(run_id)
            if where is None:
                continue  # a run of an earlier, larger sweep in this directory: kept in the file, not in this summary
            if record.get("scenario_sha") != where[0].scenario_sha:
                raise UsageError(
                    f"{results_path}: run {run_id!r} was made with another version of its scenario "
                    f"(sha {record.get('scenario_sha')} vs {where[0].scenario_sha}); use a new --out or --force"
                )
            if record["status"] == "ok" or not retry_errors:
                done.add(run_id)
        total = len(plan.tasks)
        n_done = n_skipped = len(done)
        write_text_atomic(out / SPEC_FILE, json.dumps(spec_json(spec), indent=2) + "\n")
        if on_start is not None:
            on_start(n_done, total)
        n_errors = 0
        records = dict(existing)
        if n_done < total:
            todo = (t for t in plan.tasks if t.run_id not in done)
            stream = _run_dask(todo, scheduler) if scheduler else _run_local(todo, workers)
            with results_path.open("a", encoding="utf-8") as fh, contextlib.closing(stream):
                for record in stream:
                    fh.write(dumps_record(record) + "\n")
                    fh.flush()
                    os.fsync(fh.fileno())
                    records[record["run_id"]] = record
                    n_errors += record["status"] == "error"
                    n_done += 1
                    if progress is not None:
                        progress(n_done, total, record)
        summary = summarize(plan, records.values())
        files = write_summary(summary, out)
    return SweepResult(out, total, n_skipped, total - n_skipped, n_errors, time.perf_counter() - wall0, summary, files)
