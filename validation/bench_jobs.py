"""Costs of afford_sim.jobs runners on this machine: scaling and per-unit overhead.

(a) Scaling: a CPU-bound numpy work function of about ``--unit-s`` seconds per unit (calibrated
here), ``--units`` units, run serially and with 2 local workers one after the other in the same
process (and on a 2-CPU local Ray); speed-up = serial wall / parallel wall. BLAS runs
single-threaded (``OMP_NUM_THREADS=1`` etc., set before numpy loads) so that a unit uses one core,
as in a batch whose parallelism is the workers.

(b) Per-unit overhead: a work function that returns at once; each runner runs ``--small`` and
then ``--large`` fresh units; the marginal cost ``(t_large - t_small) / (large - small)`` is the
overhead per unit (dispatch, transfer, the store's fsync'd write), and ``t_small`` minus the
small batch's share is the start-up (worker processes; Ray's start is reported on its own).

The local runners are measured first, before Ray starts (its idle processes take CPU).

Usage::

    python validation/bench_jobs.py [--units 12] [--unit-s 1.0] [--repeats 2] [--small 20]
        [--large 1020] [--no-ray]

Prints a table and ends with one JSON line. Other processes on the machine skew the figures; the
load average at the start is printed with them.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import json  # noqa: E402
import logging  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from collections.abc import Mapping  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402

from afford_sim.jobs import (  # noqa: E402
    LocalRunner,
    RayRunner,
    ResultStore,
    RunReport,
    Unit,
    content_key,
    run_units,
)

_SIZE = 200
"""Side of the matrices of the CPU-bound work function."""


def burn(params: Mapping[str, Any], shared: Any, group_obj: Any) -> dict[str, bytes]:
    """CPU-bound: ``params['rounds']`` products of a (200, 200) matrix, deterministic."""
    rng = np.random.default_rng(params["seed"])
    a = rng.normal(size=(_SIZE, _SIZE)) / _SIZE
    b = np.eye(_SIZE)
    for _ in range(params["rounds"]):
        b = np.tanh(a @ b)
    return {"r.json": json.dumps({"trace": float(np.trace(b))}).encode()}


def instant(params: Mapping[str, Any], shared: Any, group_obj: Any) -> dict[str, bytes]:
    """Return at once."""
    return {"r.json": b"{}"}


def units(n: int, tag: str, **params: Any) -> list[Unit]:
    return [
        Unit(content_key({"tag": tag, "i": i, **params}), f"{tag} {i}", {"seed": i, **params})
        for i in range(n)
    ]


def calibrate(unit_s: float) -> int:
    rounds = 20
    while True:
        start = time.perf_counter()
        burn({"seed": 0, "rounds": rounds}, None, None)
        took = time.perf_counter() - start
        if took > 0.2:
            return max(1, round(rounds * unit_s / took))
        rounds *= 4


def timed_run(root: Path, job_units: list[Unit], work: Any, runner: Any) -> RunReport:
    store = ResultStore(root, "bench", {"root": root.name}, manifest_interval_s=1.0)
    report = run_units(job_units, work, store, runner=runner)
    assert report.n_run == len(job_units)
    return report


def scaling(tmp: Path, runners: dict[str, Any], job: list[Unit], repeats: int) -> dict[str, float]:
    """Best wall time of each runner over ``repeats`` interleaved rounds, seconds."""
    best = dict.fromkeys(runners, float("inf"))
    for r in range(repeats):
        for name, runner in runners.items():
            report = timed_run(tmp / f"burn-{name}-{r}", job, burn, runner)
            best[name] = min(best[name], report.seconds)
    return best


def overhead(tmp: Path, name: str, runner: Any, small: int, large: int) -> dict[str, float]:
    few = timed_run(tmp / f"{name}-small", units(small, f"{name}-s"), instant, runner)
    many = timed_run(tmp / f"{name}-large", units(large, f"{name}-l"), instant, runner)
    per_unit = (many.seconds - few.seconds) / (large - small)
    return {
        "per_unit_s": per_unit,
        "write_per_unit_s": many.write_seconds / large,
        "startup_s": max(0.0, few.seconds - small * per_unit),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--units", type=int, default=12)
    parser.add_argument("--unit-s", type=float, default=1.0)
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--small", type=int, default=20)
    parser.add_argument("--large", type=int, default=1020)
    parser.add_argument("--no-ray", action="store_true")
    args = parser.parse_args()
    logging.basicConfig(level=logging.WARNING)
    figures: dict[str, Any] = {"cpus": os.cpu_count(), "load_1min": os.getloadavg()[0]}
    rounds = calibrate(args.unit_s)
    job = units(args.units, "burn", rounds=rounds)
    local = {"local1": LocalRunner(1), "local2": LocalRunner(2)}
    with tempfile.TemporaryDirectory() as folder:
        tmp = Path(folder)
        # local first, with no Ray processes about
        walls = scaling(tmp, local, job, args.repeats)
        cost = {name: overhead(tmp, name, r, args.small, args.large) for name, r in local.items()}
        if not args.no_ray:
            with RayRunner(workers=2) as ray:
                figures["ray_startup_s"] = ray.startup_seconds
                walls |= scaling(tmp, {"ray2": ray}, job, args.repeats)
                cost["ray2"] = overhead(tmp, "ray2", ray, args.small, args.large)
    # the same walls less each runner's start-up (worker processes importing afford_sim), as (b)
    # measured it: the speed-up of a long job, where start-up is paid once
    steady = {name: max(wall - cost[name]["startup_s"], 1e-9) for name, wall in walls.items()}
    figures["scaling"] = {
        "rounds": rounds,
        "units": args.units,
        "unit_s": walls["local1"] / args.units,
        "wall_s": walls,
        "speedup": {name: walls["local1"] / wall for name, wall in walls.items()},
        "speedup_without_startup": {name: steady["local1"] / w for name, w in steady.items()},
    }
    figures["overhead"] = cost
    figures["load_1min_end"] = os.getloadavg()[0]
    print_table(figures)
    print(json.dumps(figures))


def print_table(figures: dict[str, Any]) -> None:
    s = figures["scaling"]
    print(f"machine: {figures['cpus']} CPUs, load {figures['load_1min']:.2f} at start, "
          f"{figures['load_1min_end']:.2f} at end")  # fmt: skip
    if "ray_startup_s" in figures:
        print(f"Ray local start-up: {figures['ray_startup_s']:.2f} s")
    print(f"\n(a) scaling: {s['units']} units of {s['unit_s']:.2f} s ({s['rounds']} rounds), "
          "best of the repeats")  # fmt: skip
    print(f"{'runner':<10}{'wall s':>10}{'speed-up':>10}{'less start-up':>15}")
    for name, wall in s["wall_s"].items():
        print(f"{name:<10}{wall:>10.2f}{s['speedup'][name]:>10.2f}"
              f"{s['speedup_without_startup'][name]:>15.2f}")  # fmt: skip
    print("\n(b) overhead of a unit that returns at once")
    print(f"{'runner':<10}{'ms/unit':>10}{'of it write':>13}{'start-up s':>12}")
    for name, row in figures["overhead"].items():
        print(f"{name:<10}{row['per_unit_s'] * 1e3:>10.2f}{row['write_per_unit_s'] * 1e3:>13.2f}"
              f"{row['startup_s']:>12.2f}")  # fmt: skip


if __name__ == "__main__":
    main()
