"""RayRunner on a local Ray instance (slow: Ray takes seconds to start)."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import jobs_workfns as wf
import pytest
from jobs_workfns import make_units, run_grouped

from afford_sim.errors import ConfigError
from afford_sim.jobs import (
    LocalRunner,
    RayRunner,
    ResultStore,
    Unit,
    UnitFailedError,
    content_key,
    run_units,
)

pytestmark = pytest.mark.slow
pytest.importorskip("ray")


@pytest.fixture(scope="module")
def ray_runner() -> Iterator[RayRunner]:
    # the workers import the test's work functions from this folder
    env = {"env_vars": {"PYTHONPATH": str(Path(__file__).parent)}}
    with RayRunner(workers=2, retries=2, runtime_env=env) as runner:
        yield runner


def test_ray_gives_the_bytes_of_the_local_runners(tmp_path: Path, ray_runner: RayRunner) -> None:
    shared = {"offset": 0.5}
    serial, _ = run_grouped(tmp_path / "serial", LocalRunner(1), shared)
    pooled, _ = run_grouped(tmp_path / "pooled", LocalRunner(2), shared)
    on_ray, report = run_grouped(tmp_path / "ray", ray_runner, shared)
    assert serial == pooled == on_ray
    assert report.n_run == 9


def test_ray_typed_error_propagates_with_its_type(tmp_path: Path, ray_runner: RayRunner) -> None:
    units = [*make_units(3), Unit(content_key({"bad": 1}), "bad unit", {"seed": 7, "bad": True})]
    store = ResultStore(tmp_path / "out", "job", {})
    with pytest.raises(ConfigError, match="seed 7: expected a good unit") as info:
        run_units(units, wf.raise_config, store, runner=ray_runner)
    assert type(info.value) is ConfigError
    assert any("'bad unit'" in note for note in info.value.__notes__)


def test_ray_retries_a_dead_worker(tmp_path: Path, ray_runner: RayRunner) -> None:
    crash = Unit(
        content_key({"seed": 99, "crash": "once"}), "crashing unit", {"seed": 99, "crash": "once"}
    )
    units = [*make_units(3), crash]
    store = ResultStore(tmp_path / "out", "job", {})
    report = run_units(
        units, wf.exit_once, store, runner=ray_runner, shared={"marker_dir": str(tmp_path)}
    )
    assert report.n_run == 4 and all(store.done(u) for u in units)


def test_ray_unit_dying_every_time_fails_with_its_name(
    tmp_path: Path, ray_runner: RayRunner
) -> None:
    poison = Unit(
        content_key({"seed": 98, "crash": "always"}), "poison unit", {"seed": 98, "crash": "always"}
    )
    store = ResultStore(tmp_path / "out", "job", {})
    with pytest.raises(UnitFailedError, match="'poison unit'"):
        run_units(
            [*make_units(2), poison],
            wf.exit_once,
            store,
            runner=ray_runner,
            shared={"marker_dir": str(tmp_path)},
        )


def test_ray_typed_error_of_prepare_group_propagates(tmp_path: Path, ray_runner: RayRunner) -> None:
    unit = Unit(content_key({"g": 1}), "grouped unit", {"seed": 1}, "g", {"base": 1.0})
    store = ResultStore(tmp_path / "out", "job", {})
    with pytest.raises(ConfigError, match=r"group 1\.0: expected a scene") as info:
        run_units([unit], wf.numbers, store, runner=ray_runner, prepare_group=wf.prepare_fails)
    assert type(info.value) is ConfigError
