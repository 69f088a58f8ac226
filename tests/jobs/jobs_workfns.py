"""Module-level work functions for the jobs tests (worker processes import them by name)."""

from __future__ import annotations

import io
import json
import os
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from afford_sim.errors import ConfigError
from afford_sim.jobs import ResultStore, Unit, content_key, run_units


def make_units(n: int, **extra: Any) -> list[Unit]:
    """Units with seeds 0..n-1 and the same extra params on all of them."""
    return [
        Unit(content_key({"seed": i, **extra}), f"unit {i}", {"seed": i, **extra}) for i in range(n)
    ]


def numbers(params: Mapping[str, Any], shared: Any, group_obj: Any) -> dict[str, bytes]:
    """Deterministic JSON and npz from the unit's seed, the shared offset and the group object."""
    rng = np.random.default_rng(params["seed"])
    values = rng.normal(size=8) + (shared or {}).get("offset", 0.0)
    if group_obj is not None:
        values = values + group_obj["base"]
    buffer = io.BytesIO()
    np.savez(buffer, values=values)
    summary = {"seed": params["seed"], "sum": float(values.sum()), "pid_free": True}
    return {"summary.json": json.dumps(summary).encode(), "values.npz": buffer.getvalue()}


def prepare_base(group_params: Mapping[str, Any], shared: Any) -> dict[str, Any]:
    """Group object: a constant from the group's parameters; logs each call when asked."""
    log = (shared or {}).get("prepare_log")
    if log:
        with open(log, "a", encoding="utf-8") as handle:
            handle.write(f"{group_params['base']} {os.getpid()}\n")
    return {"base": float(group_params["base"])}


def exit_once(params: Mapping[str, Any], shared: Any, group_obj: Any) -> dict[str, bytes]:
    """Kill the worker: on a unit's first attempt with ``crash='once'``, always with 'always'."""
    crash = params.get("crash")
    marker = Path(shared["marker_dir"]) / f"{params['seed']}.attempt"
    if crash == "always" or (crash == "once" and not marker.exists()):
        marker.touch()
        os._exit(1)
    return numbers(params, None, None)


def raise_config(params: Mapping[str, Any], shared: Any, group_obj: Any) -> dict[str, bytes]:
    """Raise a typed error for the unit with ``bad=True``."""
    if params.get("bad"):
        raise ConfigError(f"seed {params['seed']}: expected a good unit; got a bad one. Fix it")
    time.sleep(0.05)
    return numbers(params, None, None)


def returns_text(params: Mapping[str, Any], shared: Any, group_obj: Any) -> Any:
    """Return str instead of bytes (a bug the runner must name)."""
    return {"out.txt": "not bytes"}


def sleep_and_log(params: Mapping[str, Any], shared: Any, group_obj: Any) -> dict[str, bytes]:
    """Sleep, append the unit's seed to the log named in ``shared``, return its numbers."""
    time.sleep(shared["sleep_s"])
    with open(shared["log"], "a", encoding="utf-8") as handle:
        handle.write(f"{params['seed']}\n")
    return numbers(params, None, None)


def instant(params: Mapping[str, Any], shared: Any, group_obj: Any) -> dict[str, bytes]:
    """Return at once (runner overhead)."""
    return {"r": b"1"}


def burn(params: Mapping[str, Any], shared: Any, group_obj: Any) -> dict[str, bytes]:
    """CPU-bound numpy work for ``params['n']`` rounds of a 300x300 matrix product."""
    rng = np.random.default_rng(params["seed"])
    a = rng.normal(size=(300, 300)) / 300.0
    b = np.eye(300)
    for _ in range(params["n"]):
        b = np.tanh(a @ b)
    return {"r.json": json.dumps({"trace": float(np.trace(b))}).encode()}


def grouped_units() -> list[Unit]:
    units = []
    for scene in range(3):
        for chunk in range(3):
            params = {"seed": 10 * scene + chunk}
            group_params = {"base": float(scene)}
            key = content_key({"params": params, "group": group_params})
            units.append(
                Unit(key, f"scene {scene} chunk {chunk}", params, f"s{scene}", group_params)
            )
    return units


def merged(store: ResultStore, units: list[Unit]) -> dict[str, bytes]:
    return {
        f"{u.key}/{name}": store.read(u, name)
        for u in units
        for name in ("summary.json", "values.npz")
    }


def run_grouped(root: Path, runner: Any, shared: dict) -> tuple[dict[str, bytes], Any]:
    store = ResultStore(root, "grouped", {"v": 1})
    units = grouped_units()
    report = run_units(
        units, numbers, store, runner=runner, shared=shared, prepare_group=prepare_base
    )
    return merged(store, units), report


def prepare_fails(group_params: Mapping[str, Any], shared: Any) -> Any:
    """A prepare_group that raises a typed error."""
    raise ConfigError(f"group {group_params['base']}: expected a scene; got none. Fix it")
