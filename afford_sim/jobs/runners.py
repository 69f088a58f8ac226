"""Run a job's units with a runner and a store: skip what is done, write each result at once.

:func:`run_units` is the one entry point; :func:`make_runner` builds the runner a CLI flag names.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

from afford_sim.errors import ConfigError
from afford_sim.jobs.execution import PrepareFn, Runner, UnitResult, WorkFn
from afford_sim.jobs.local import LocalRunner
from afford_sim.jobs.ray_cluster import RayRunner
from afford_sim.jobs.store import ResultStore
from afford_sim.jobs.units import Unit

__all__ = ["RUNNER_KINDS", "LocalRunner", "RayRunner", "RunReport", "make_runner", "run_units"]

log = logging.getLogger(__name__)

RUNNER_KINDS = ("local", "ray")
"""Names :func:`make_runner` accepts."""


@dataclass
class RunReport:
    """What one :func:`run_units` call did.

    Attributes
    ----------
    n_units : int
        Units asked for.
    n_already_done : int
        Units whose complete results were already in the store (skipped).
    n_run : int
        Units run and written by this call.
    n_retried : int
        Units run again after their worker died (local runners; Ray retries without telling).
    seconds : float
        Wall time of the whole call, seconds (worker and Ray start-up included).
    unit_seconds : list of float
        Time each run unit spent in the work function, seconds, in order of completion.
    n_prepared : int
        ``prepare_group`` calls reported by the units (local runners; Ray prepares each group
        once, in its own task, and reports 0).
    write_seconds : float
        Time the driver spent writing results, seconds.
    """

    n_units: int
    n_already_done: int
    n_run: int
    n_retried: int
    seconds: float
    unit_seconds: list[float] = field(default_factory=list)
    n_prepared: int = 0
    write_seconds: float = 0.0

    @property
    def overhead_seconds_per_unit(self) -> float:
        """Wall time per run unit not spent in the work function, seconds.

        ``(seconds - sum(unit_seconds)) / n_run``: start-up, transfers and writing per unit.
        Meaningful with one worker; with several, overlapping work makes it small or negative.
        """
        if not self.n_run:
            return 0.0
        return (self.seconds - sum(self.unit_seconds)) / self.n_run


def make_runner(kind: str, workers: int = 1, address: str | None = None) -> LocalRunner | RayRunner:
    """Build the runner a CLI names.

    Parameters
    ----------
    kind : {"local", "ray"}
        Where units run.
    workers : int
        Local: worker processes (1: in the driver). Ray: CPUs of a local Ray instance.
    address : str or None
        Ray cluster address (``"ray://head:10001"``, ``"auto"``); only with ``kind="ray"``.

    Returns
    -------
    runner : LocalRunner or RayRunner
        The runner.

    Raises
    ------
    ConfigError
        If ``kind`` is unknown, or ``address`` comes with the local runner.
    """
    if kind == "local":
        if address is not None:
            raise ConfigError(
                f"runner 'local' takes no cluster address; got address={address!r}. Pass "
                "--runner ray with an address, or drop the address"
            )
        return LocalRunner(workers=workers)
    if kind == "ray":
        return RayRunner(address=address, workers=workers if address is None else None)
    raise ConfigError(
        f"runner must be one of {', '.join(RUNNER_KINDS)}; got {kind!r}. Pass --runner local "
        "(this machine) or --runner ray (Ray, local or a cluster)"
    )


def _check_unique(units: Sequence[Unit]) -> None:
    seen: dict[str, str] = {}
    for unit in units:
        if unit.key in seen:
            raise ConfigError(
                f"units {seen[unit.key]!r} and {unit.label!r} have the same key {unit.key}; "
                "expected one key per unit (it names the result folder). Put what tells them "
                "apart into content_key(...)"
            )
        seen[unit.key] = unit.label


def run_units(
    units: Sequence[Unit],
    work: WorkFn,
    store: ResultStore,
    *,
    runner: Runner,
    shared: Any = None,
    prepare_group: PrepareFn | None = None,
    progress: Callable[[int], None] | None = None,
) -> RunReport:
    """Run the units that are not done yet and store each result as soon as it arrives.

    Parameters
    ----------
    units : sequence of Unit
        All units of the job (those already done are skipped).
    work : callable
        ``work(params, shared, group_obj) -> {file name: bytes}``; module-level, deterministic.
    store : ResultStore
        Where results go.
    runner : LocalRunner or RayRunner
        Where units run.
    shared : Any
        Object every unit reads (e.g. a descriptor library); sent once per worker.
    prepare_group : callable or None
        ``prepare_group(group_params, shared) -> group_obj`` for units with a group.
    progress : callable or None
        Called with the number of newly finished units: once with ``n_already_done`` at the
        start (when non-zero), then with 1 per unit (e.g. ``tqdm(total=len(units)).update``).

    Returns
    -------
    report : RunReport
        Counts and timings.

    Raises
    ------
    ConfigError
        If two units share a key, or the work function returns something other than bytes.
    UnitFailedError
        If a unit's worker died on every attempt.
    Exception
        The first exception of a work function, with its type; every unit finished before it
        stays on disk and is skipped by the next run.
    """
    start = time.perf_counter()
    _check_unique(units)
    store.clean_partial()
    todo = [u for u in units if not store.done(u)]
    store.register(units, pending={u.key for u in todo})
    report = RunReport(len(units), len(units) - len(todo), 0, 0, 0.0)
    if progress is not None and report.n_already_done:
        progress(report.n_already_done)

    def on_result(unit: Unit, result: UnitResult) -> None:
        begin = time.perf_counter()
        store.write(unit, result.files)
        report.write_seconds += time.perf_counter() - begin
        report.n_run += 1
        report.unit_seconds.append(result.seconds)
        report.n_prepared += int(result.prepared)
        if progress is not None:
            progress(1)

    try:
        if todo:
            report.n_retried = runner.execute(todo, work, shared, prepare_group, on_result)
    finally:
        store.flush()
        report.seconds = time.perf_counter() - start
    log.info("%d units: %d already done, %d run (%d retried) in %.1f s", report.n_units,
             report.n_already_done, report.n_run, report.n_retried, report.seconds)  # fmt: skip
    return report
