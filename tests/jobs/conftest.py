"""Fixtures of the jobs tests."""

from __future__ import annotations

from pathlib import Path

import pytest

from afford_sim.jobs import ResultStore


@pytest.fixture
def store(tmp_path: Path) -> ResultStore:
    return ResultStore(tmp_path / "out", "test-job", {"version": 1})
