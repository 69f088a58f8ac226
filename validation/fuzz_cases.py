"""Fuzz cases and their outcomes: a case is a pure function of (target, seed, index).

:func:`make_case` picks a seed of the target's corpus and applies one to three mutations drawn
from ``numpy.random.default_rng([seed, crc32(target), index])``; :func:`classify_call` runs a
reader (or a CLI command) and sorts how it ended into :data:`OUTCOMES`, keying untyped
exceptions by type and innermost afford_sim frame. Part of the harness ``validation/fuzzing.py``.
"""

from __future__ import annotations

import time
import traceback
import zlib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from fuzz_bytes import MutationContext
from fuzz_corpus import Corpus
from fuzz_mutators import mutate
from fuzz_targets import CliResult, Target

import afford_sim
from afford_sim.errors import AffordSimError

MAX_FILE_BYTES = 16 << 20
"""A mutation that makes a file larger than this is dropped (keeps campaigns fast)."""
OUTCOMES = ("ok", "typed", "untyped", "traceback", "memory", "timeout", "crash")
"""Outcome classes of a case, one per case (see ``validation/fuzzing.py``)."""
_PACKAGE = Path(afford_sim.__file__).resolve().parent
_REPO = _PACKAGE.parent
_TRACEBACK = "Traceback (most recent call last)"


@dataclass
class Case:
    """One mutated input: files by name, the main file, and how it was made."""

    target: str
    seed: int
    index: int
    seed_name: str
    files: dict[str, bytes]
    main: str
    mutations: list[str]

    @property
    def reproducer(self) -> str:
        """``TARGET:SEED:INDEX``, the ``--replay`` argument of ``validation/fuzz_readers.py``."""
        return f"{self.target}:{self.seed}:{self.index}"


def case_rng(target: str, seed: int, index: int) -> np.random.Generator:
    """The generator of case ``index`` of ``target`` in a campaign of ``seed``."""
    return np.random.default_rng([seed, zlib.crc32(target.encode("utf-8")), index])


def make_case(target: Target, corpus: Corpus, seed: int, index: int) -> Case:
    """Build case ``index``: pick a seed of the target's corpus and mutate it 1 to 3 times."""
    rng = case_rng(target.name, seed, index)
    seeds = [s for key in target.corpus for s in corpus.seeds[key]]
    base = seeds[int(rng.integers(len(seeds)))]
    files = dict(base.files)
    mutable = sorted(base.formats)
    applied = []
    for _ in range(int(rng.choice([1, 1, 1, 1, 2, 2, 3]))):
        if base.main in base.formats and (len(mutable) == 1 or rng.random() < 0.5):
            fname = base.main
        else:
            fname = mutable[int(rng.integers(len(mutable)))]
        fmt = base.formats[fname]
        others = [s.files[f] for s in seeds if s is not base for f in s.files
                  if s.formats.get(f) == fmt]  # fmt: skip
        try:
            new, name = mutate(files[fname], fmt, rng, MutationContext(others, cli=target.cli))
        except Exception as exc:  # a mutator bug must not end the campaign
            new, name = files[fname][::-1], f"reversed (mutator error {type(exc).__name__})"
        if len(new) > MAX_FILE_BYTES:
            applied.append(f"{fname}:{name}(dropped: {len(new)} bytes)")
            continue
        files[fname] = new
        applied.append(f"{fname}:{name}")
    if len(mutable) > 1 and rng.random() < 0.03:
        gone = mutable[int(rng.integers(len(mutable)))]
        del files[gone]
        applied.append(f"{gone}:deleted")
    return Case(target.name, seed, index, base.name, files, base.main, applied)


def write_case(case: Case, target: Target, corpus: Corpus, folder: Path) -> Path:
    """Write a case's files (and its target's support files) into ``folder``; return it."""
    folder.mkdir(parents=True, exist_ok=True)
    for name, data in case.files.items():
        (folder / name).write_bytes(data)
    for name in target.support:
        (folder / name).write_bytes(corpus.support[name])
    return folder


# --- outcomes ----------------------------------------------------------------------------------


@dataclass
class Outcome:
    """How one case ended.

    Attributes
    ----------
    outcome : str
        One of :data:`OUTCOMES`.
    key : str
        Class key: exception type and innermost afford_sim frame (``""`` for ok and typed).
    message : str
        First 300 characters of the exception or of the CLI's stderr.
    elapsed_s : float
        Wall time of the call, seconds.
    detail : str
        Full traceback of an untyped exception, or the CLI's output (replays print it).
    """

    outcome: str
    key: str = ""
    message: str = ""
    elapsed_s: float = 0.0
    detail: str = ""


def innermost_frame(exc: BaseException) -> str:
    """``afford_sim/x.py:LINE (function)`` of the innermost afford_sim frame, else ``"-"``."""
    where = "-"
    for fs in traceback.extract_tb(exc.__traceback__):
        path = Path(fs.filename).resolve()
        if _PACKAGE in path.parents:
            where = f"{path.relative_to(_REPO).as_posix()}:{fs.lineno} ({fs.name})"
    return where


def exception_key(exc: BaseException) -> str:
    """Class key of an exception: ``Type @ afford_sim/x.py:LINE (function)``."""
    kind = type(exc)
    name = kind.__qualname__
    if kind.__module__ != "builtins":
        name = f"{kind.__module__}.{name}"
    return f"{name} @ {innermost_frame(exc)}"


def classify_call(fn: Callable[[], Any], *, cli: bool = False) -> Outcome:
    """Run ``fn`` and classify how it ended (see the module docstring)."""
    t0 = time.perf_counter()
    try:
        result = fn()
    except AffordSimError as exc:
        return Outcome("typed", "", str(exc)[:300], time.perf_counter() - t0)
    except MemoryError as exc:
        return Outcome("memory", exception_key(exc), str(exc)[:300], time.perf_counter() - t0,
                       traceback.format_exc())  # fmt: skip
    except (Exception, SystemExit) as exc:
        kind = "traceback" if cli else "untyped"
        return Outcome(kind, exception_key(exc), str(exc)[:300], time.perf_counter() - t0,
                       traceback.format_exc())  # fmt: skip
    elapsed = time.perf_counter() - t0
    if not isinstance(result, CliResult):
        return Outcome("ok", elapsed_s=elapsed)
    detail = f"exit {result.code}\n--- stdout\n{result.stdout}--- stderr\n{result.stderr}"
    if _TRACEBACK in result.stderr:
        return Outcome("traceback", "traceback printed on stderr", result.stderr[-300:], elapsed,
                       detail)  # fmt: skip
    if result.code == 0:
        return Outcome("ok", elapsed_s=elapsed, detail=detail)
    if result.code == 2:
        return Outcome("typed", "", result.stderr.strip()[:300], elapsed, detail)
    return Outcome("traceback", f"exit code {result.code}", result.stderr.strip()[:300], elapsed,
                   detail)  # fmt: skip
