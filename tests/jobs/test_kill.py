"""Kill -9 of the driver: the rerun redoes only the units that were not complete."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import jobs_workfns as wf
import pytest

from afford_sim.jobs import LocalRunner, ResultStore, run_units

DRIVER = Path(__file__).with_name("jobs_driver.py")
N_UNITS = 8
KILL_AFTER = 3
"""Units on disk when the driver is killed."""


def driver(out: Path, log: Path, workers: int) -> list[str]:
    return [sys.executable, str(DRIVER), str(out), str(log), str(N_UNITS), str(workers)]


def wait_for_units(units_dir: Path, n: int, proc: subprocess.Popen, timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if (
            units_dir.is_dir()
            and sum(1 for p in units_dir.iterdir() if not p.name.startswith(".")) >= n
        ):
            return
        assert proc.poll() is None, f"driver ended early: {proc.communicate()}"
        time.sleep(0.02)
    raise AssertionError(f"fewer than {n} units done after {timeout_s} s")


@pytest.mark.parametrize("workers", [1, pytest.param(2, marks=pytest.mark.slow)])
def test_kill_9_of_the_driver_loses_only_units_in_flight(tmp_path: Path, workers: int) -> None:
    out, log1, log2 = tmp_path / "out", tmp_path / "run1.log", tmp_path / "run2.log"
    proc = subprocess.Popen(
        driver(out, log1, workers), stdout=subprocess.PIPE, stderr=subprocess.PIPE
    )
    try:
        wait_for_units(out / "units", KILL_AFTER, proc, timeout_s=60)
    finally:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
    units = wf.make_units(N_UNITS)
    store = ResultStore(out, "kill-test", {"n": N_UNITS})
    done_before = {u.params["seed"] for u in units if store.done(u)}
    assert KILL_AFTER <= len(done_before) < N_UNITS
    time.sleep(0.5)  # orphaned workers of the killed driver notice and exit
    rerun = subprocess.run(driver(out, log2, workers), capture_output=True, text=True, timeout=120)
    assert rerun.returncode == 0, rerun.stderr
    n_already_done, n_run = map(int, rerun.stdout.split())
    assert n_already_done == len(done_before) and n_run == N_UNITS - len(done_before)
    ran_again = {int(line) for line in log2.read_text().split()}
    assert not ran_again & done_before, "a unit complete before the kill ran again"
    assert ran_again == set(range(N_UNITS)) - done_before
    # the merged result equals a fresh serial run's, byte for byte
    fresh = ResultStore(tmp_path / "fresh", "kill-test", {"n": N_UNITS})
    run_units(units, wf.numbers, fresh, runner=LocalRunner(1))
    for unit in units:
        for name in ("summary.json", "values.npz"):
            assert store.read(unit, name) == fresh.read(unit, name)
