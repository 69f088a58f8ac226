"""Run units as Ray tasks: a local Ray instance or a cluster (``ray://`` or ``host:port``).

``shared`` goes to the object store once (:func:`ray.put`); each group gets one task that
prepares its object, whose reference the group's unit tasks take as an argument, so the object
is built once per group and read from the object store by every worker that needs it (it must
therefore be picklable). Unit tasks return their files' bytes to the driver, which writes them
with the store, so workers never need the driver's disk. Ray retries a task whose worker died
(``max_retries``); an exception of the work function is not retried and is raised in the driver
with its own type. Ray is imported only here, when a run starts.
"""

from __future__ import annotations

import logging
import time
from collections import Counter
from collections.abc import Mapping, Sequence
from typing import Any

from afford_sim.errors import ConfigError, DependencyNotInstalled
from afford_sim.jobs.execution import (
    GroupCache,
    PrepareFn,
    ResultFn,
    UnitFailedError,
    UnitResult,
    WorkFn,
    grouped,
    note_unit,
    run_unit,
)
from afford_sim.jobs.units import Unit

__all__ = ["RayRunner", "import_ray"]

log = logging.getLogger(__name__)

_IN_FLIGHT_PER_CPU = 2
"""Unit tasks submitted per cluster CPU at a time (bounds the driver's memory for results)."""


def import_ray() -> Any:
    """Import Ray, or raise :class:`DependencyNotInstalled` with the install line."""
    try:
        import ray
    except ImportError as err:
        raise DependencyNotInstalled(
            "RayRunner needs Ray, which is not installed; install the extra with "
            "pip install 'afford-sim[ray]' (or run with the local runner)"
        ) from err
    return ray


def ray_prepare(prepare_group: PrepareFn, group_params: Mapping[str, Any], shared: Any) -> Any:
    """Ray task body: prepare one group's object."""
    return prepare_group(dict(group_params), shared)


def ray_unit(unit: Unit, work: WorkFn, shared: Any, group_obj: Any) -> UnitResult:
    """Ray task body: run one unit with its already prepared group object."""
    return run_unit(unit, work, shared, _Given(group_obj))


class _Given(GroupCache):
    def __init__(self, obj: Any) -> None:
        super().__init__(None, None)
        self._obj = obj

    def get(self, unit: Unit) -> tuple[Any, bool]:
        return self._obj, False


class RayRunner:
    """Run units as Ray tasks.

    Parameters
    ----------
    address : str or None
        Cluster to join (``"ray://head:10001"``, ``"auto"``); ``None`` starts Ray on this machine.
    workers : int or None
        CPUs of a local Ray (``None``: all); ignored with ``address``.
    retries : int
        Ray's ``max_retries`` of a unit task whose worker died.
    runtime_env : mapping or None
        Ray runtime environment (e.g. ``{"env_vars": {...}}``, ``{"py_modules": [...]}``) for
        work functions the workers cannot import otherwise.

    Notes
    -----
    Used as a context manager, the runner keeps Ray up across runs; otherwise each run starts
    and stops it. Ray is shut down only if this runner started it.
    """

    def __init__(
        self,
        address: str | None = None,
        workers: int | None = None,
        retries: int = 2,
        runtime_env: Mapping[str, Any] | None = None,
    ) -> None:
        if (workers is not None and workers < 1) or retries < 0:
            raise ConfigError(
                f"RayRunner: expected workers >= 1 (or None) and retries >= 0; got "
                f"workers={workers}, retries={retries}"
            )
        self.address = address
        self.workers = workers
        self.retries = retries
        self.runtime_env = dict(runtime_env) if runtime_env else None
        self._started = False
        self.startup_seconds = 0.0

    def __enter__(self) -> RayRunner:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def start(self) -> Any:
        """Start or join Ray unless it is up; return the ``ray`` module."""
        ray = import_ray()
        if ray.is_initialized():
            return ray
        begin = time.perf_counter()
        kwargs: dict[str, Any] = {"runtime_env": self.runtime_env, "log_to_driver": True}
        if self.address is None:
            kwargs.update(num_cpus=self.workers, include_dashboard=False)
        ray.init(address=self.address, **kwargs)
        self._started = True
        self.startup_seconds = time.perf_counter() - begin
        log.info("Ray up in %.1f s: %s", self.startup_seconds, ray.cluster_resources())
        return ray

    def stop(self) -> None:
        """Shut Ray down if this runner started it."""
        if self._started:
            import_ray().shutdown()
            self._started = False

    def execute(
        self,
        units: Sequence[Unit],
        work: WorkFn,
        shared: Any,
        prepare_group: PrepareFn | None,
        on_result: ResultFn,
    ) -> int:
        """Run every unit as a Ray task and hand each result to ``on_result`` as it arrives.

        Parameters
        ----------
        units : sequence of Unit
            Units to run.
        work, shared, prepare_group
            As in :func:`afford_sim.jobs.runners.run_units`.
        on_result : callable
            ``on_result(unit, result)``, called in the driver.

        Returns
        -------
        n_retried : int
            Always 0: Ray retries dead workers' tasks itself and does not tell the driver.

        Raises
        ------
        UnitFailedError
            If a unit's task failed for a system reason (worker or node death) on every try.
        Exception
            The first exception a work function (or ``prepare_group``) raised, with its type.
        """
        started_here = not self._started
        ray = self.start()
        try:
            _Submission(ray, self.retries, work, shared, prepare_group).run(units, on_result)
        finally:
            if started_here:
                self.stop()
        return 0


class _Submission:
    def __init__(self, ray: Any, retries: int, work: WorkFn, shared: Any, prepare: Any) -> None:
        self.ray = ray
        self.work = work
        self.shared_ref = ray.put(shared)
        self.prepare = prepare
        opts = {"max_retries": retries, "retry_exceptions": False}
        self.unit_task = ray.remote(ray_unit).options(**opts)
        self.prepare_task = ray.remote(ray_prepare).options(**opts)
        cpus = int(ray.cluster_resources().get("CPU", 1))
        self.window = max(2, _IN_FLIGHT_PER_CPU * cpus)
        self.group_refs: dict[str, tuple[Any, int]] = {}
        self.failure: BaseException | None = None

    def _group_ref(self, unit: Unit) -> Any:
        if unit.group is None or self.prepare is None:
            return None
        ref, left = self.group_refs.get(unit.group, (None, 0))
        if ref is None:
            params = dict(unit.group_params or {})
            ref = self.prepare_task.remote(self.prepare, params, self.shared_ref)
            left = self.group_sizes[unit.group]
        left -= 1
        if left:
            self.group_refs[unit.group] = (ref, left)
        else:  # last unit submitted: the object lives while its tasks hold the reference
            self.group_refs.pop(unit.group, None)
        return ref

    def run(self, units: Sequence[Unit], on_result: ResultFn) -> None:
        ordered = grouped(units)
        self.group_sizes = Counter(u.group for u in ordered)
        todo = iter(ordered)
        in_flight: dict[Any, Unit] = {}
        while True:
            while self.failure is None and len(in_flight) < self.window:
                unit = next(todo, None)
                if unit is None:
                    break
                ref = self.unit_task.remote(unit, self.work, self.shared_ref, self._group_ref(unit))
                in_flight[ref] = unit
            if not in_flight:
                break
            (ref,), _ = self.ray.wait(list(in_flight), num_returns=1)
            self._collect(in_flight.pop(ref), ref, on_result)
        if self.failure is not None:
            raise self.failure

    def _collect(self, unit: Unit, ref: Any, on_result: ResultFn) -> None:
        exceptions = self.ray.exceptions
        try:
            result = self.ray.get(ref)
        except exceptions.RayTaskError as err:
            cause = err.cause if isinstance(err.cause, BaseException) else err
            self._fail(note_unit(cause, unit), unit)
            return
        except exceptions.RayError as err:
            self._fail(UnitFailedError(
                f"unit {unit.label!r} (key {unit.key}): expected its Ray task to finish; it "
                f"failed on every try with {type(err).__name__}: {err}. Check the workers' "
                "memory and logs, or run this unit alone with the local runner",
                label=unit.label, key=unit.key,
            ), unit)  # fmt: skip
            return
        on_result(unit, result)

    def _fail(self, err: BaseException, unit: Unit) -> None:
        if self.failure is None:
            self.failure = err
        else:
            log.error("unit %s also failed: %s", unit.label, err)
