"""The reader fuzzer: targets, reproducible cases, outcome classes and the worker-pool runner.

A *target* is a reader of afford_sim (``read_ply``, ``read_tensor``, ``read_legacy`` ...) or a
CLI command that reads a file (``detect --descriptor``, ``import-legacy`` ...). A *case* is one
mutated input, a pure function of ``(target, seed, index)``: the index picks a seed of the
target's corpus (:mod:`fuzz_corpus`) and one to three mutations (:mod:`fuzz_mutators`) with
``numpy.random.default_rng([seed, crc32(target), index])``. A case ends in one outcome:

==========  ====================================================================================
ok          the reader returned (the CLI exited 0)
typed       an :class:`~afford_sim.errors.AffordSimError` (the CLI exited 2 with one line)
untyped     any other exception from a reader; its class is the exception type and the
            innermost afford_sim frame ``file:line (function)``
traceback   an exception escaped ``afford_sim.cli.main`` (or it exited neither 0 nor 2)
memory      ``MemoryError`` (the case tried to map more than the cap, 2.5 GiB above the
            worker's size, set with ``RLIMIT_AS``), or the worker's peak RSS rose > 2 GiB
timeout     the worker was still on the case after the hard timeout and was killed
crash       the worker process died on the case (segfault, ``os._exit``, OOM killer)
==========  ====================================================================================

and, apart from the outcome, is *slow* when it took more than 5 s. Cases run in worker processes
(``multiprocessing`` spawn, one case in flight per worker) so that a hang, a crash or a runaway
allocation costs one case, not the campaign; a killed or dead worker is replaced. Each worker
runs every seed of a target once, unmutated and untimed, before its first case of that target,
so lazy imports and numba compilation are not counted as slowness. Peak memory is not traced
per allocation (``tracemalloc`` would slow the pure-Python readers several fold); the address
space cap makes large allocations fail fast, and a worker whose peak RSS has grown by more than
1.5 GiB retires after its case, so a later case's growth is never hidden above a high base.

Modules: ``fuzz_targets`` (what is fuzzed), ``fuzz_corpus`` (seeds written by afford_sim's
writers), ``fuzz_mutators`` and its parts (how inputs are mutated), ``fuzz_cases`` (cases and
outcome classes); this module runs campaigns. ``validation/fuzz_readers.py`` is the command
line, ``tests/fuzz/`` the default-suite tests.
"""

from __future__ import annotations

import contextlib
import logging
import multiprocessing as mp
import os
import pickle
import shutil
import tempfile
import time
import warnings
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from multiprocessing.connection import Connection, wait
from pathlib import Path
from typing import Any

import numpy as np
from fuzz_cases import OUTCOMES, Case, Outcome, classify_call, make_case, write_case
from fuzz_corpus import Corpus, build_corpus
from fuzz_targets import TARGETS, CliResult, Target, default_targets, verdicts_reader

__all__ = [
    "OUTCOMES", "TARGETS", "Case", "CliResult", "Corpus", "Outcome", "Summary", "Target",
    "build_corpus", "classify_call", "default_targets", "make_case", "replay", "run_campaign",
    "run_case", "split_cases", "summarise", "verdicts_reader", "write_case",
]  # fmt: skip

SLOW_S = 5.0
"""A case above this wall time is slow, seconds."""
CASE_TIMEOUT_S = 30.0
"""A worker still on one case after this long is killed, seconds."""
MEMORY_CAP_BYTES = 5 << 29
"""Address space a case may map above the worker's current size (2.5 GiB)."""
MEMORY_FAIL_BYTES = 2 << 30
"""Peak RSS growth above which a case is a memory failure (2 GiB)."""
BOOT_TIMEOUT_S = 180.0
"""A worker that has not reported ready after this long is replaced, seconds."""
RETIRE_RSS_BYTES = 3 << 29
"""A worker whose peak RSS exceeds its current RSS by this much (1.5 GiB) is replaced."""

# --- memory guard ------------------------------------------------------------------------------


def _statm() -> tuple[int, int]:
    """(virtual size, resident size) of this process, bytes (0, 0 off Linux)."""
    try:
        fields = Path("/proc/self/statm").read_text().split()
    except OSError:
        return 0, 0
    page = os.sysconf("SC_PAGE_SIZE")
    return int(fields[0]) * page, int(fields[1]) * page


def _peak_rss() -> int:
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024


@contextlib.contextmanager
def memory_cap(extra_bytes: int = MEMORY_CAP_BYTES) -> Any:
    """Cap this process's address space at its current size plus ``extra_bytes`` meanwhile."""
    try:
        import resource
    except ImportError:  # not POSIX: no cap
        yield
        return
    vm, _ = _statm()
    soft, hard = resource.getrlimit(resource.RLIMIT_AS)
    limit = vm + extra_bytes
    if vm == 0 or (hard != resource.RLIM_INFINITY and limit > hard):
        yield
        return
    resource.setrlimit(resource.RLIMIT_AS, (limit, hard))
    try:
        yield
    finally:
        resource.setrlimit(resource.RLIMIT_AS, (soft, hard))


def run_case(target: Target, case: Case, corpus: Corpus, workdir: Path) -> dict[str, Any]:
    """Write, run and classify one case under the memory cap; return a result record."""
    folder = write_case(case, target, corpus, workdir / f"case-{case.index}")
    _, rss0 = _statm()
    peak0 = _peak_rss()
    with memory_cap():
        out = classify_call(lambda: target.run(folder, case.main), cli=target.cli)
    peak1 = _peak_rss()
    shutil.rmtree(folder, ignore_errors=True)
    growth = peak1 - rss0 if peak1 > peak0 else 0
    if growth > MEMORY_FAIL_BYTES and out.outcome in ("ok", "typed"):
        out = Outcome("memory", f"peak RSS +{growth / 2**30:.1f} GiB in {target.name}",
                      f"{out.outcome} after a peak {growth / 2**30:.1f} GiB above the start",
                      out.elapsed_s)  # fmt: skip
    _, rss1 = _statm()
    return {
        "target": target.name, "index": case.index, "seed_name": case.seed_name,
        "mutations": case.mutations, "outcome": out.outcome, "key": out.key,
        "message": out.message, "elapsed_s": out.elapsed_s, "peak_growth_mb": growth / 2**20,
        "retire": _peak_rss() - rss1 > RETIRE_RSS_BYTES,
    }  # fmt: skip


# --- workers -----------------------------------------------------------------------------------


def quiet() -> None:
    """Silence logging and warnings (fuzzed readers warn a lot; the outcome is what counts)."""
    logging.getLogger().addHandler(logging.NullHandler())
    logging.disable(logging.CRITICAL)
    warnings.simplefilter("ignore")


def warm_up(target: Target, corpus: Corpus, workdir: Path) -> None:
    """Run the seeds of ``target`` once, unmutated (imports, numba compilation, caches).

    Readers run every seed; CLI targets, which cost more, the first seed of each corpus key.
    """
    if target.hidden:
        return
    for key in target.corpus:
        for k, s in enumerate(corpus.seeds[key][:1] if target.cli else corpus.seeds[key]):
            case = Case(target.name, 0, -1 - k, s.name, dict(s.files), s.main, [])
            folder = write_case(case, target, corpus, workdir / f"warm-{key}-{k}")
            classify_call(lambda f=folder, c=case: target.run(f, c.main), cli=target.cli)
            shutil.rmtree(folder, ignore_errors=True)


def _worker_main(conn: Connection, corpus_path: str, seed: int) -> None:
    quiet()
    with open(corpus_path, "rb") as fh:
        corpus: Corpus = pickle.load(fh)
    # inside the campaign folder, so a killed worker leaves nothing behind once it ends
    workdir = Path(tempfile.mkdtemp(prefix="worker-", dir=os.path.dirname(corpus_path)))
    warmed: set[str] = set()
    conn.send(("ready", os.getpid()))
    try:
        while (task := conn.recv()) is not None:
            name, index = task
            target = TARGETS[name]
            if name not in warmed:
                warm_up(target, corpus, workdir)
                warmed.add(name)
            case = make_case(target, corpus, seed, index)
            conn.send(("start", index))
            result = run_case(target, case, corpus, workdir)
            conn.send(("done", result))
            if result["retire"]:
                break
    except (EOFError, KeyboardInterrupt):
        pass
    finally:
        shutil.rmtree(workdir, ignore_errors=True)


@dataclass
class _Worker:
    proc: Any
    conn: Connection
    ready: bool = False
    task: tuple[str, int] | None = None
    t_sent: float = 0.0
    t_start: float | None = None
    t_boot: float = field(default_factory=time.monotonic)


_THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
                     "NUMBA_NUM_THREADS")  # fmt: skip
"""Thread pools a spawned worker sizes from its environment when it starts: one thread each."""


def _start_worker(ctx: Any, corpus_path: str, seed: int) -> _Worker:
    """Spawn a worker with one thread per pool; the variables are set for the spawn only.

    Setting them in this process for good (as this did until 2026-12-18) leaked
    ``NUMBA_NUM_THREADS=1`` into the caller: a numba pool launched after it has one thread, and
    numba refuses every later compile once the variable is gone again ("Cannot set
    NUMBA_NUM_THREADS to a different value once the threads have been launched").
    """
    parent, child = ctx.Pipe()
    proc = ctx.Process(target=_worker_main, args=(child, corpus_path, seed), daemon=True)
    added = [v for v in _THREAD_VARIABLES if v not in os.environ]
    for v in added:
        os.environ[v] = "1"
    try:
        proc.start()
    finally:
        for v in added:
            os.environ.pop(v, None)
    child.close()
    return _Worker(proc, parent)


def _stop(w: _Worker) -> None:
    w.proc.join(0.5)  # a worker that died on its own keeps its exit code
    with contextlib.suppress(Exception):
        w.proc.kill()
    w.proc.join(5)
    with contextlib.suppress(Exception):
        w.conn.close()


def interleave(counts: dict[str, int]) -> list[tuple[str, int]]:
    """Tasks ``(target, index)`` with the targets interleaved (workers see a mix)."""
    order = list(counts)
    return [(n, i) for i in range(max(counts.values(), default=0)) for n in order if i < counts[n]]


def split_cases(total: int, names: Sequence[str]) -> dict[str, int]:
    """Share ``total`` cases among targets by weight (each gets at least one)."""
    weights = np.array([TARGETS[n].weight for n in names], dtype=np.float64)
    raw = total * weights / weights.sum()
    counts = np.maximum(1, np.floor(raw)).astype(int)
    for i in np.argsort(raw - np.floor(raw))[::-1][: max(0, total - int(counts.sum()))]:
        counts[i] += 1
    return {n: int(c) for n, c in zip(names, counts, strict=True)}


def run_campaign(
    counts: dict[str, int],
    *,
    seed: int = 0,
    workers: int = 2,
    case_timeout_s: float = CASE_TIMEOUT_S,
    corpus: Corpus | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> list[dict[str, Any]]:
    """Run ``counts[target]`` cases of each target in ``workers`` processes; return the records.

    A worker that passes ``case_timeout_s`` on a case is killed (outcome ``timeout``); one that
    dies on a case gives ``crash``; both are replaced and the campaign goes on.
    """
    corpus = build_corpus() if corpus is None else corpus
    tasks = interleave(counts)[::-1]  # popped from the end
    total, records = len(tasks), []
    ctx = mp.get_context("spawn")
    with tempfile.TemporaryDirectory(prefix="afford-fuzz-") as tmp:
        corpus_path = os.path.join(tmp, "corpus.pickle")
        with open(corpus_path, "wb") as fh:
            pickle.dump(corpus, fh)
        pool = [_start_worker(ctx, corpus_path, seed) for _ in range(max(1, min(workers, total)))]
        boot_failures = 0

        def lost(w: _Worker, outcome: str, key: str, message: str, elapsed: float) -> None:
            name, index = w.task  # type: ignore[misc]
            case = make_case(TARGETS[name], corpus, seed, index)  # cheap: for the report
            records.append({"target": name, "index": index, "seed_name": case.seed_name,
                            "mutations": case.mutations, "outcome": outcome, "key": key,
                            "message": message, "elapsed_s": elapsed,
                            "peak_growth_mb": 0.0})  # fmt: skip
            if progress is not None:
                progress(len(records), total)

        try:
            while len(records) < total:
                for w in pool:
                    if w.ready and w.task is None and tasks:
                        w.task, w.t_sent, w.t_start = tasks.pop(), time.monotonic(), None
                        w.conn.send(w.task)
                ready = wait([w.conn for w in pool], timeout=0.2)
                now = time.monotonic()
                for i, w in enumerate(pool):
                    replace = False
                    if w.conn in ready:
                        try:
                            msg = w.conn.recv()
                        except (EOFError, OSError):
                            msg = None
                        if msg is None:
                            replace = True
                        elif msg[0] == "ready":
                            w.ready = True
                        elif msg[0] == "start":
                            w.t_start = now
                        elif msg[0] == "done":
                            records.append(msg[1])
                            w.task = None
                            if progress is not None:
                                progress(len(records), total)
                            replace = msg[1].get("retire", False)
                    started = w.t_start if w.t_start is not None else w.t_sent + 300.0
                    if w.task is not None and now - started > case_timeout_s:
                        lost(w, "timeout", f"timeout > {case_timeout_s:g} s in {w.task[0]}",
                             "worker killed", now - started)  # fmt: skip
                        w.task, replace = None, True
                    elif not replace and not w.proc.is_alive():
                        replace = True
                    elif not w.ready and now - w.t_boot > BOOT_TIMEOUT_S:
                        replace = True  # a worker that never reports ready
                    if replace:
                        _stop(w)
                        if w.task is not None:
                            code = w.proc.exitcode
                            lost(w, "crash", f"worker died (exit {code}) in {w.task[0]}",
                                 f"exit code {code}", now - (w.t_start or w.t_sent))  # fmt: skip
                        elif not w.ready:
                            boot_failures += 1
                            if boot_failures > 3:
                                raise RuntimeError("fuzz workers fail to start; run a case "
                                                   "with --replay to see why")  # fmt: skip
                        pool[i] = _start_worker(ctx, corpus_path, seed)
        finally:
            for w in pool:
                with contextlib.suppress(Exception):
                    w.conn.send(None)
                _stop(w)
    return records


# --- summary -----------------------------------------------------------------------------------


@dataclass
class Summary:
    """Counts of a campaign per target and outcome, and its distinct failure classes."""

    seed: int
    per_target: dict[str, dict[str, Any]] = field(default_factory=dict)
    classes: dict[str, dict[str, Any]] = field(default_factory=dict)
    slow_s: float = SLOW_S
    slowest: list[dict[str, Any]] = field(default_factory=list)
    """The five slowest cases: seconds, reproducer, outcome."""

    def totals(self) -> dict[str, Any]:
        """The campaign's headline numbers."""
        rows = self.per_target.values()
        n = {k: sum(r[k] for r in rows) for k in (*OUTCOMES, "slow", "cases")}
        return {
            "cases": n["cases"], "untyped": n["untyped"], "cli_tracebacks": n["traceback"],
            "slow": n["slow"], "memory": n["memory"], "timeouts": n["timeout"],
            "crashed": n["crash"],
            "max_case_s": round(max((r["max_s"] for r in rows), default=0.0), 3),
        }  # fmt: skip


def summarise(records: Iterable[dict[str, Any]], seed: int, slow_s: float = SLOW_S) -> Summary:
    """Aggregate case records into per-target counts and failure classes."""
    s = Summary(seed, slow_s=slow_s)
    records = sorted(records, key=lambda r: (r["target"], r["index"]))
    s.slowest = [
        {"s": round(r["elapsed_s"], 3), "reproducer": f"{r['target']}:{seed}:{r['index']}",
         "outcome": r["outcome"]}
        for r in sorted(records, key=lambda r: -r["elapsed_s"])[:5]
    ]  # fmt: skip
    for r in records:
        row = s.per_target.setdefault(
            r["target"], {"cases": 0, **dict.fromkeys(OUTCOMES, 0), "slow": 0, "max_s": 0.0}
        )
        row["cases"] += 1
        row[r["outcome"]] += 1
        row["slow"] += int(r["elapsed_s"] > slow_s)
        row["max_s"] = max(row["max_s"], round(r["elapsed_s"], 3))
        if r["outcome"] in ("ok", "typed"):
            continue
        c = s.classes.setdefault(r["key"], {
            "outcome": r["outcome"], "count": 0, "targets": [],
            "reproducer": f"{r['target']}:{seed}:{r['index']}", "message": r["message"][:200],
            "mutations": r["mutations"],
        })  # fmt: skip
        c["count"] += 1
        if r["target"] not in c["targets"]:
            c["targets"].append(r["target"])
    return s


def replay(
    reproducer: str, out: Path | None = None, corpus: Corpus | None = None
) -> tuple[Case, Outcome]:
    """Rebuild case ``TARGET:SEED:INDEX``, write its files to ``out`` and run it in-process."""
    name, seed, index = reproducer.rsplit(":", 2)
    target = TARGETS[name]
    corpus = build_corpus() if corpus is None else corpus
    case = make_case(target, corpus, int(seed), int(index))
    folder = write_case(case, target, corpus, out or Path(tempfile.mkdtemp(prefix="fuzz-case-")))
    quiet()
    with memory_cap():
        outcome = classify_call(lambda: target.run(folder, case.main), cli=target.cli)
    return case, outcome
