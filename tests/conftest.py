"""Fixtures shared by the whole test suite."""

from __future__ import annotations

from pathlib import Path

import pytest

REAL_DATA_DIR = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "real"
"""The authors' real scans, in ``shared/data/real/`` beside the checkout (never copied in)."""


@pytest.fixture(scope="session")
def real_data_dir() -> Path:
    """Folder of the real scans; skips the test when it is absent."""
    if not REAL_DATA_DIR.is_dir():
        pytest.skip(
            f"real data folder {REAL_DATA_DIR} is absent; it is ../shared/data/real/ beside the "
            "checkout (bowl.ply, kitchen5.ply, scene-stool.pcd)"
        )
    return REAL_DATA_DIR
