"""Fixtures of the reader fuzz tests: the harness in ``validation/`` and one shared campaign.

The harness (``validation/fuzzing.py`` and its ``fuzz_*`` modules) is not part of the package;
its folder goes on ``sys.path`` here, so the test modules ``import fuzzing``. The worker
processes it spawns inherit that path.

One campaign runs per session (:data:`READER_CASES` cases per reader, :data:`CLI_CASES` per CLI
target, seed :data:`SEED`, two workers) and every per-target test reads its slice, so the whole
directory stays well under a minute on two cores.
"""

from __future__ import annotations

import os
import sys
from collections import defaultdict
from pathlib import Path
from typing import Any

import pytest

VALIDATION = Path(__file__).resolve().parents[2] / "validation"
if str(VALIDATION) not in sys.path:
    sys.path.insert(0, str(VALIDATION))

import fuzzing  # noqa: E402

THREADS_AT_START = {v: os.environ.get(v) for v in fuzzing._THREAD_VARIABLES}
"""The thread variables of this process before any campaign (a campaign must leave them)."""

SEED = 0
"""Campaign seed of the default suite (a failure's reproducer names it)."""
READER_CASES = 200
"""Cases per reader."""
CLI_CASES = 25
"""Cases per CLI target (each runs a whole command)."""


@pytest.fixture(scope="session")
def threads_at_start() -> dict[str, str | None]:
    """:data:`THREADS_AT_START` (taken when this file was imported, before any campaign)."""
    return THREADS_AT_START


@pytest.fixture(scope="session")
def corpus() -> Any:
    return fuzzing.build_corpus()


@pytest.fixture(scope="session")
def campaign(corpus: Any) -> dict[str, list[dict[str, Any]]]:
    """Records of the session's campaign, by target (every target of a default campaign)."""
    counts = {
        name: CLI_CASES if fuzzing.TARGETS[name].cli else READER_CASES
        for name in fuzzing.default_targets()
    }
    records = fuzzing.run_campaign(counts, seed=SEED, workers=2, corpus=corpus)
    by_target: dict[str, list[dict[str, Any]]] = defaultdict(list)
    for r in records:
        by_target[r["target"]].append(r)
    return dict(by_target)
