"""What every runner shares: the work and prepare signatures, one unit's execution, the group cache.

The same :func:`run_unit` runs a unit in the driver (serial), in a worker process and in a Ray
task, so a unit's result cannot depend on where it ran.
"""

from __future__ import annotations

import time
from collections import OrderedDict
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

from afford_sim.errors import ConfigError, UnitFailedError
from afford_sim.jobs.units import Unit

__all__ = [
    "GROUP_CACHE_SIZE",
    "GroupCache",
    "PrepareFn",
    "ResultFn",
    "Runner",
    "UnitFailedError",
    "UnitResult",
    "WorkFn",
    "run_unit",
]

WorkFn = Callable[[Mapping[str, Any], Any, Any], Mapping[str, bytes]]
"""``work(params, shared, group_obj) -> {file name: bytes}``: a module-level, deterministic
function (it is sent to worker processes by reference)."""
PrepareFn = Callable[[Mapping[str, Any], Any], Any]
"""``prepare_group(group_params, shared) -> group_obj``, shared by the units of one group."""

GROUP_CACHE_SIZE = 2
"""Prepared group objects a worker keeps (least recently used is dropped first)."""


@dataclass(frozen=True)
class UnitResult:
    """What one unit's run returns to the driver.

    Attributes
    ----------
    files : dict of str to bytes
        File name to content, as the work function returned them.
    seconds : float
        Time spent in the work function, seconds (group preparation excluded).
    prepared : bool
        Whether this run had to call ``prepare_group`` (the group object was not cached).
    """

    files: dict[str, bytes]
    seconds: float
    prepared: bool


ResultFn = Callable[[Unit, UnitResult], None]
"""Called by a runner in the driver as soon as a unit's result arrives."""


class Runner(Protocol):
    """What :func:`afford_sim.jobs.runners.run_units` needs of a runner."""

    def execute(
        self,
        units: Sequence[Unit],
        work: WorkFn,
        shared: Any,
        prepare_group: PrepareFn | None,
        on_result: ResultFn,
    ) -> int:
        """Run every unit, call ``on_result`` per unit; return how many units were retried."""
        ...


class GroupCache:
    """Prepared group objects of one worker, least recently used dropped first.

    Parameters
    ----------
    prepare_group : callable or None
        ``prepare_group(group_params, shared)``; ``None`` gives every unit ``group_obj=None``.
    shared : Any
        The job's shared object.
    size : int
        How many prepared objects to keep.
    """

    def __init__(self, prepare_group: PrepareFn | None, shared: Any, size: int = GROUP_CACHE_SIZE):
        self._prepare = prepare_group
        self._shared = shared
        self._size = size
        self._objects: OrderedDict[str, Any] = OrderedDict()

    def get(self, unit: Unit) -> tuple[Any, bool]:
        """Return the unit's group object and whether it had to be prepared now."""
        if unit.group is None or self._prepare is None:
            return None, False
        if unit.group in self._objects:
            self._objects.move_to_end(unit.group)
            return self._objects[unit.group], False
        obj = self._prepare(dict(unit.group_params or {}), self._shared)
        self._objects[unit.group] = obj
        while len(self._objects) > self._size:
            self._objects.popitem(last=False)
        return obj, True


def check_files(unit: Unit, files: object) -> dict[str, bytes]:
    """Check a work function's return value: a mapping of str to bytes.

    Parameters
    ----------
    unit : Unit
        The unit it ran for (named in the error).
    files : object
        What the work function returned.

    Returns
    -------
    files : dict of str to bytes
        The same content as a plain dict.

    Raises
    ------
    ConfigError
        If ``files`` is not a mapping of str to bytes.
    """
    if isinstance(files, Mapping):
        bad = [(k, v) for k, v in files.items() if not (isinstance(k, str) and _is_bytes(v))]
        got = f"entry {bad[0][0]!r}: {type(bad[0][1]).__name__}" if bad else ""
    else:
        got = type(files).__name__
    if got:
        raise ConfigError(
            f"unit {unit.label!r}: the work function must return a mapping of file name (str) to "
            f"bytes, e.g. {{'result.json': json.dumps(r).encode()}}; got {got}. Fix the work "
            "function (never return pickles or arrays)"
        )
    assert isinstance(files, Mapping)
    return {str(k): bytes(v) for k, v in files.items()}


def _is_bytes(value: object) -> bool:
    return isinstance(value, (bytes, bytearray))


def run_unit(unit: Unit, work: WorkFn, shared: Any, cache: GroupCache) -> UnitResult:
    """Run one unit where it stands (driver, worker process or Ray task).

    Parameters
    ----------
    unit : Unit
        The unit.
    work : callable
        The job's work function.
    shared : Any
        The job's shared object.
    cache : GroupCache
        This worker's prepared group objects.

    Returns
    -------
    result : UnitResult
        The files and the time spent in ``work``.
    """
    group_obj, prepared = cache.get(unit)
    start = time.perf_counter()
    files = work(unit.params, shared, group_obj)
    seconds = time.perf_counter() - start
    return UnitResult(check_files(unit, files), seconds, prepared)


def note_unit(err: BaseException, unit: Unit) -> BaseException:
    """Add a note naming the unit to an exception raised by its work, and return it."""
    err.add_note(f"while running unit {unit.label!r} (key {unit.key})")
    return err


def grouped(units: Sequence[Unit]) -> list[Unit]:
    """Order units so that those of one group follow each other (first appearance order)."""
    order: dict[str | None, int] = {}
    for unit in units:
        order.setdefault(unit.group, len(order))
    return sorted(units, key=lambda u: order[u.group])
