from __future__ import annotations

import sys
from pathlib import Path

import jobs_workfns as wf
import pytest
from jobs_workfns import make_units, run_grouped

from afford_sim.errors import ConfigError, DependencyNotInstalled
from afford_sim.jobs import (
    LocalRunner,
    RayRunner,
    ResultStore,
    Unit,
    UnitFailedError,
    content_key,
    make_runner,
    run_units,
)
from afford_sim.jobs.ray_cluster import import_ray


def test_serial_and_two_workers_give_identical_bytes(tmp_path: Path) -> None:
    log = tmp_path / "prepare.log"
    shared = {"offset": 0.5, "prepare_log": str(log)}
    serial, serial_report = run_grouped(tmp_path / "serial", LocalRunner(1), shared)
    assert serial_report.n_prepared == 3  # one per group: the units of a group run together
    assert len(log.read_text().splitlines()) == 3
    pooled, pooled_report = run_grouped(tmp_path / "pooled", LocalRunner(2), shared)
    assert pooled == serial
    assert pooled_report.n_run == 9 and pooled_report.n_retried == 0
    assert 3 <= pooled_report.n_prepared <= 6  # at most once per group per worker


def test_resume_skips_done_units_and_reports_progress(tmp_path: Path) -> None:
    units = make_units(5)
    store = ResultStore(tmp_path / "out", "job", {})
    run_units(units[:2], wf.numbers, store, runner=LocalRunner())
    calls: list[int] = []
    report = run_units(units, wf.numbers, store, runner=LocalRunner(), progress=calls.append)
    assert (report.n_units, report.n_already_done, report.n_run) == (5, 2, 3)
    assert calls == [2, 1, 1, 1]
    assert len(report.unit_seconds) == 3


def test_worker_death_is_retried_once(tmp_path: Path) -> None:
    units = make_units(6)
    crash = Unit(
        content_key({"seed": 99, "crash": "once"}), "crashing unit", {"seed": 99, "crash": "once"}
    )
    store = ResultStore(tmp_path / "out", "job", {})
    shared = {"marker_dir": str(tmp_path)}
    report = run_units([*units, crash], wf.exit_once, store, runner=LocalRunner(2), shared=shared)
    assert report.n_retried == 1 and report.n_run == 7
    assert all(store.done(u) for u in [*units, crash])


def test_unit_dying_every_time_fails_with_its_name(tmp_path: Path) -> None:
    units = make_units(4)
    poison = Unit(
        content_key({"seed": 98, "crash": "always"}), "poison unit", {"seed": 98, "crash": "always"}
    )
    store = ResultStore(tmp_path / "out", "job", {})
    shared = {"marker_dir": str(tmp_path)}
    with pytest.raises(UnitFailedError, match=r"'poison unit'.*died on all 3 attempts") as info:
        run_units(
            [*units, poison], wf.exit_once, store, runner=LocalRunner(2, retries=2), shared=shared
        )
    assert info.value.label == "poison unit" and info.value.attempts == 3
    assert not store.done(poison)
    finished = [u for u in units if (store.units_dir / u.key).exists()]
    assert finished and all(store.done(u) for u in finished)  # results so far stay on disk
    report = run_units(units, wf.exit_once, store, runner=LocalRunner(2), shared=shared)
    assert report.n_already_done == len(finished)


@pytest.mark.parametrize("workers", [1, 2])
def test_typed_error_of_a_work_function_propagates(tmp_path: Path, workers: int) -> None:
    units = [*make_units(3), Unit(content_key({"bad": 1}), "bad unit", {"seed": 7, "bad": True})]
    store = ResultStore(tmp_path / "out", "job", {})
    with pytest.raises(ConfigError, match="seed 7: expected a good unit") as info:
        run_units(units, wf.raise_config, store, runner=LocalRunner(workers))
    assert any("'bad unit'" in note for note in info.value.__notes__)


def test_work_returning_text_is_named(tmp_path: Path) -> None:
    store = ResultStore(tmp_path / "out", "job", {})
    with pytest.raises(
        ConfigError, match=r"unit 'unit 0'.*mapping of file name.*got entry 'out.txt': str"
    ):
        run_units(make_units(2), wf.returns_text, store, runner=LocalRunner(1))


def test_work_that_cannot_be_pickled_is_refused_for_workers(tmp_path: Path) -> None:
    store = ResultStore(tmp_path / "out", "job", {})
    with pytest.raises(ConfigError, match="must be picklable"):
        run_units(make_units(2), lambda p, s, g: {"r": b""}, store, runner=LocalRunner(2))


def test_duplicate_keys_are_refused(tmp_path: Path) -> None:
    (unit,) = make_units(1)
    twin = Unit(unit.key, "twin", {"seed": 1})
    store = ResultStore(tmp_path / "out", "job", {})
    with pytest.raises(ConfigError, match="same key"):
        run_units([unit, twin], wf.numbers, store, runner=LocalRunner())


def test_make_runner() -> None:
    assert isinstance(make_runner("local", workers=3), LocalRunner)
    ray_runner = make_runner("ray", workers=2)
    assert isinstance(ray_runner, RayRunner) and ray_runner.workers == 2
    with pytest.raises(ConfigError, match="one of local, ray; got 'dask'"):
        make_runner("dask")
    with pytest.raises(ConfigError, match="takes no cluster address"):
        make_runner("local", address="ray://head:10001")
    with pytest.raises(ConfigError, match="workers >= 1"):
        LocalRunner(0)


def test_missing_ray_names_the_extra(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "ray", None)
    with pytest.raises(DependencyNotInstalled, match=r"pip install 'afford-sim\[ray\]'"):
        import_ray()
