"""A small job driver for the kill -9 test: ``python jobs_driver.py OUT LOG N WORKERS``."""

from __future__ import annotations

import sys
from pathlib import Path

from jobs_workfns import make_units, sleep_and_log

from afford_sim.jobs import LocalRunner, ResultStore, run_units


def main() -> None:
    out, log, n, workers = Path(sys.argv[1]), sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
    store = ResultStore(out, "kill-test", {"n": n}, manifest_interval_s=0.0)
    shared = {"log": log, "sleep_s": 0.3}
    report = run_units(
        make_units(n), sleep_and_log, store, runner=LocalRunner(workers), shared=shared
    )
    print(report.n_already_done, report.n_run, flush=True)


if __name__ == "__main__":
    main()
