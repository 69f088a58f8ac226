"""Resumable batch jobs: many independent units, run locally or on Ray, same code and results.

The model
---------
**Units.** A job is a list of units (:class:`Unit`), each an independent piece of work (one scan
chunk, one library object). A unit carries JSON-able ``params`` (everything its work needs), a
human ``label``, and optionally a ``group`` with ``group_params``: units of one group share an
object that ``prepare_group(group_params, shared)`` builds once per worker (e.g. the loaded scene
of its chunks). A ``shared`` object (e.g. a descriptor library) is sent once per worker.

**Content keys.** ``Unit.key`` is :func:`content_key` of whatever decides the unit's result
(input file hashes, parameters, code version): sha256 of canonical JSON, 32 hex digits. A changed
parameter gives a new key, so the unit is redone; the same parameters give the same key, so a
finished unit is skipped.

**Work functions.** ``work(params, shared, group_obj) -> {file name: bytes}`` is a module-level
function (workers import it by name) whose result depends only on ``params``, the group object
and ``shared``; it returns plain file bytes (JSON, npz), never pickles. Results are therefore
byte-identical whatever the runner or worker count.

**Store layout** (:class:`ResultStore`)::

    <root>/manifest.json              job, meta (job parameters), units: key -> label, status
    <root>/units/<key>/<files>        one folder per finished unit
    <root>/units/<key>/.done.json     sha256 and size of every file, written last
    <root>/units/.tmp-<key>-<hex>/    a unit being written

A root made with another job name or meta is refused (choose another folder or pass the same
parameters). One driver at a time per root.

**Runners.** :class:`LocalRunner` runs in the driver (``workers=1``) or in ``spawn`` worker
processes; :class:`RayRunner` runs Ray tasks on a local Ray or a cluster, results coming back to
the driver, which alone writes the store. :func:`make_runner` picks one by name;
:func:`run_units` runs a job with either and returns a :class:`RunReport`.

Resume guarantees
-----------------
- A unit folder appears whole or not at all (built under a temporary name, then
  :func:`os.replace`); each result is written as soon as it arrives, so killing the driver
  (even ``kill -9``) loses at most the units in flight.
- The next run removes stale temporary folders, re-checks every finished folder against its
  ``.done.json`` (a truncated or altered file makes the unit redone) and runs only the rest.
- A worker that dies (``os._exit``, ``kill -9``, out of memory) costs only its unit, which is run
  again up to ``retries`` times; then :class:`UnitFailedError` names it. An exception raised by a
  work function stops the job with that exception's type after the units in flight finish;
  everything finished stays on disk.
"""

from afford_sim.jobs.execution import GROUP_CACHE_SIZE
from afford_sim.jobs.execution import PrepareFn
from afford_sim.jobs.execution import UnitFailedError
from afford_sim.jobs.execution import UnitResult
from afford_sim.jobs.execution import WorkFn
from afford_sim.jobs.local import LocalRunner
from afford_sim.jobs.ray_cluster import RayRunner
from afford_sim.jobs.runners import RUNNER_KINDS
from afford_sim.jobs.runners import RunReport
from afford_sim.jobs.runners import make_runner
from afford_sim.jobs.runners import run_units
from afford_sim.jobs.store import ResultStore
from afford_sim.jobs.units import Unit
from afford_sim.jobs.units import content_key

__all__ = [
    "GROUP_CACHE_SIZE",
    "RUNNER_KINDS",
    "LocalRunner",
    "PrepareFn",
    "RayRunner",
    "ResultStore",
    "RunReport",
    "Unit",
    "UnitFailedError",
    "UnitResult",
    "WorkFn",
    "content_key",
    "make_runner",
    "run_units",
]
