"""Run units on this machine: in the driver (one worker) or in spawned worker processes.

The pool is a set of ``spawn`` processes, one pipe each, not a
:class:`concurrent.futures.ProcessPoolExecutor`: the driver then knows which unit a dead worker
was running (the executor only says that *some* worker died, and kills the others' work), starts
one fresh worker in its place and resubmits that unit alone, at most ``retries`` times. The work
function, ``prepare_group`` and ``shared`` travel once per worker, when it starts; group objects
are prepared inside the worker on demand and kept in a small cache, and the driver gives a worker
the units of the group it last ran when there are any.
"""

from __future__ import annotations

import contextlib
import logging
import multiprocessing
import os
import pickle
import threading
import time
import traceback
from collections import deque
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from multiprocessing.connection import Connection, wait
from typing import Any

from afford_sim.errors import ConfigError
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

__all__ = ["LocalRunner"]

log = logging.getLogger(__name__)

_PARENT_POLL_S = 0.5
"""How often a worker checks that the driver is alive, seconds."""
_STOP_TIMEOUT_S = 5.0
"""How long a worker may take to exit after being told to, seconds, before it is terminated."""


def serve(conn: Connection, work: WorkFn, prepare_group: PrepareFn | None, shared: Any) -> None:
    """Worker process loop: receive a unit, run it, send back its result or its exception.

    Parameters
    ----------
    conn : multiprocessing.connection.Connection
        This worker's end of its pipe to the driver.
    work, prepare_group, shared
        As in :func:`afford_sim.jobs.runners.run_units`.
    """
    _exit_with_parent()
    cache = GroupCache(prepare_group, shared)
    try:
        while True:
            try:
                unit = conn.recv()
            except (EOFError, OSError):  # the driver is gone
                return
            if unit is None:
                return
            try:
                conn.send(_run(unit, work, shared, cache))
            except (BrokenPipeError, OSError):
                return
    except KeyboardInterrupt:  # Ctrl-C reaches the whole process group; the driver reports it
        return


def _run(unit: Unit, work: WorkFn, shared: Any, cache: GroupCache) -> tuple[str, Any]:
    try:
        return "ok", run_unit(unit, work, shared, cache)
    except Exception as err:
        err.add_note("worker traceback:\n" + traceback.format_exc())
        return "error", _picklable(err)


def _exit_with_parent() -> None:
    """Leave at once when the driver dies (kill -9) instead of finishing a unit nobody collects."""
    parent = os.getppid()

    def watch() -> None:
        while True:
            time.sleep(_PARENT_POLL_S)
            if os.getppid() != parent:
                os._exit(0)

    threading.Thread(target=watch, name="afford-sim-parent-watch", daemon=True).start()


def _picklable(err: Exception) -> Exception:
    try:
        pickle.loads(pickle.dumps(err))
    except Exception:
        return RuntimeError(f"{type(err).__name__}: {err} (the exception could not be pickled)")
    return err


@dataclass
class _Worker:
    process: Any
    conn: Connection
    unit: Unit | None = None
    last_group: str | None = None


@dataclass
class _Queue:
    """Units waiting to run, by group, so a worker can be given its last group's units."""

    by_group: dict[str | None, deque[Unit]] = field(default_factory=dict)

    def push(self, unit: Unit, *, front: bool = False) -> None:
        queue = self.by_group.setdefault(unit.group, deque())
        queue.appendleft(unit) if front else queue.append(unit)

    def pop(self, prefer: str | None) -> Unit:
        group = prefer if prefer in self.by_group else next(iter(self.by_group))
        queue = self.by_group[group]
        unit = queue.popleft()
        if not queue:
            del self.by_group[group]
        return unit

    def __len__(self) -> int:
        return sum(len(q) for q in self.by_group.values())


class LocalRunner:
    """Run units on this machine.

    Parameters
    ----------
    workers : int
        1: run in the driver, one unit after another. More: that many worker processes.
    retries : int
        How many times a unit whose worker died (``os._exit``, ``kill -9``, out of memory) is
        run again before the job fails with :class:`UnitFailedError`.

    Raises
    ------
    ConfigError
        If ``workers < 1`` or ``retries < 0``.
    """

    def __init__(self, workers: int = 1, retries: int = 2) -> None:
        if workers < 1 or retries < 0:
            raise ConfigError(
                f"LocalRunner: expected workers >= 1 and retries >= 0; got workers={workers}, "
                f"retries={retries}. Pass e.g. --workers 4"
            )
        self.workers = workers
        self.retries = retries

    def execute(
        self,
        units: Sequence[Unit],
        work: WorkFn,
        shared: Any,
        prepare_group: PrepareFn | None,
        on_result: ResultFn,
    ) -> int:
        """Run every unit and hand each result to ``on_result`` as it arrives.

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
            Units that were run again after their worker died.

        Raises
        ------
        UnitFailedError
            If a unit's worker died on every attempt (after the units in flight finished).
        Exception
            The first exception a work function raised, with its type, after the units in flight
            finished.
        """
        if not units:
            return 0
        if self.workers == 1:
            cache = GroupCache(prepare_group, shared)
            for unit in grouped(units):
                try:
                    result = run_unit(unit, work, shared, cache)
                except Exception as err:
                    note_unit(err, unit)
                    raise
                on_result(unit, result)
            return 0
        pool = _Pool(min(self.workers, len(units)), self.retries, (work, prepare_group, shared))
        return pool.run(units, on_result)


class _Pool:
    def __init__(self, size: int, retries: int, payload: tuple[Any, ...]) -> None:
        self.size = size
        self.retries = retries
        self.payload = payload
        self.context = multiprocessing.get_context("spawn")
        self.attempts: dict[str, int] = {}
        self.failure: BaseException | None = None

    def _start(self) -> _Worker:
        parent, child = self.context.Pipe(duplex=True)
        # not a daemon, so that a work function may start processes of its own
        process = self.context.Process(target=serve, args=(child, *self.payload), daemon=False)
        try:
            with _thread_share(self.size):
                process.start()
        except (pickle.PicklingError, AttributeError, TypeError) as err:
            raise ConfigError(
                "LocalRunner(workers>1): the work function, prepare_group and shared must be "
                f"picklable (module-level functions, plain data); pickling failed: {err}. Move "
                "the functions to module level or use workers=1"
            ) from err
        child.close()  # so that the worker's death closes the pipe
        return _Worker(process, parent)

    def run(self, units: Sequence[Unit], on_result: ResultFn) -> int:
        queue = _Queue()
        for unit in grouped(units):
            queue.push(unit)
        workers = [self._start() for _ in range(self.size)]
        try:
            while True:
                if self.failure is None:
                    for i, worker in enumerate(workers):
                        if worker.unit is None and len(queue):
                            if not worker.process.is_alive():  # exited between two units
                                workers[i] = worker = self._start()
                            self._dispatch(worker, queue.pop(worker.last_group))
                busy = [w for w in workers if w.unit is not None]
                if not busy:
                    break
                ready = set(wait([w.conn for w in busy] + [w.process.sentinel for w in busy]))
                for i, worker in enumerate(workers):
                    if worker.conn in ready or worker.process.sentinel in ready:
                        workers[i] = self._collect(worker, queue, on_result)
        finally:
            _stop(workers)
        if self.failure is not None:
            raise self.failure
        return sum(1 for n in self.attempts.values() if n > 1)

    def _dispatch(self, worker: _Worker, unit: Unit) -> None:
        self.attempts[unit.key] = self.attempts.get(unit.key, 0) + 1
        worker.unit = unit
        worker.last_group = unit.group
        worker.conn.send(unit)

    def _collect(self, worker: _Worker, queue: _Queue, on_result: ResultFn) -> _Worker:
        unit = worker.unit
        assert unit is not None
        try:
            # nothing to read but the sentinel fired: dead (a grandchild may hold the pipe open)
            if not worker.conn.poll(0):
                return self._died(worker, unit, queue)
            status, value = worker.conn.recv()
        except (EOFError, OSError):
            return self._died(worker, unit, queue)
        worker.unit = None
        if status == "ok":
            assert isinstance(value, UnitResult)
            on_result(unit, value)
        elif self.failure is None:
            self.failure = note_unit(value, unit)
        else:
            log.error("unit %s also failed: %s", unit.label, value)
        return worker

    def _died(self, worker: _Worker, unit: Unit, queue: _Queue) -> _Worker:
        worker.process.join(_STOP_TIMEOUT_S)
        code = worker.process.exitcode
        worker.conn.close()
        attempts = self.attempts[unit.key]
        log.warning("worker running unit %s died (exit code %s), attempt %d of %d",
                    unit.label, code, attempts, 1 + self.retries)  # fmt: skip
        worker.unit = None
        if self.failure is not None:
            return worker  # draining: no new work, no replacement
        if attempts > self.retries:
            self.failure = UnitFailedError(
                f"unit {unit.label!r} (key {unit.key}): expected its worker to finish; it died on "
                f"all {attempts} attempts (last exit code {code}: negative is a signal, -9 often "
                "the out-of-memory killer). Run this unit alone with workers=1 to see the crash, "
                "or give the workers more memory",
                label=unit.label, key=unit.key, attempts=attempts,
            )  # fmt: skip
            return worker
        queue.push(unit, front=True)
        return self._start()


_THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
                     "NUMBA_NUM_THREADS")  # fmt: skip
"""Thread pools a spawned worker sizes from its environment when it starts."""


@contextlib.contextmanager
def _thread_share(n_workers: int) -> Iterator[None]:
    """Give each spawned worker its share of the cores (variables the user set are kept).

    Without this, K workers each start one BLAS/numba thread per core: K x cores threads
    fighting over the cores.
    """
    share = str(max(1, (os.cpu_count() or 1) // max(1, n_workers)))
    added = [v for v in _THREAD_VARIABLES if v not in os.environ]
    for v in added:
        os.environ[v] = share
    try:
        yield
    finally:
        for v in added:
            os.environ.pop(v, None)


def _stop(workers: list[_Worker]) -> None:
    for worker in workers:
        try:
            worker.conn.send(None)
        except (BrokenPipeError, OSError):
            pass
    for worker in workers:
        worker.process.join(_STOP_TIMEOUT_S)
        if worker.process.is_alive():
            worker.process.terminate()
            worker.process.join(_STOP_TIMEOUT_S)
        worker.conn.close()
