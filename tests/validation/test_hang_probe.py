"""validation/hang_probe.py's summary: base rates and APs from given labels and scores."""

from __future__ import annotations

from collections.abc import Callable
from types import ModuleType

import numpy as np
import pytest


@pytest.fixture(scope="module")
def probe(validation_script: Callable[[str], ModuleType]) -> ModuleType:
    return validation_script("hang_probe")


def _room(labels: np.ndarray, scan: np.ndarray, clean: np.ndarray, dist: np.ndarray) -> dict:
    return {"seed": 0, "n": len(labels), "labels": labels, "hook_distance_m": dist,
            "score_scan": scan, "score_noise_free": clean}  # fmt: skip


def test_summary_counts_and_ranks_by_hand(probe) -> None:  # type: ignore[no-untyped-def]
    # 6 points; mug positives at 0 and 1, handbag at 2; points 4 and 5 lie beyond 3 cm
    y = np.zeros((6, 2), dtype=bool)
    y[[0, 1], 0] = True
    y[2, 1] = True
    dist = np.array([0.01, 0.02, 0.025, 0.029, 0.04, 0.05])
    perfect = np.column_stack([y[:, 0] * 1.0, y[:, 1] * 1.0])
    worst = 1.0 - perfect  # every negative above every positive
    rooms = [_room(y, worst, perfect, dist), {"seed": 1, "n": 0}]  # a room without hooks
    out = probe.summarise(rooms)
    assert out["rooms"] == 1 and out["test_points"] == 6
    mug = out["Hang-mug"]
    assert mug["positives"] == 2 and mug["base_rate"] == pytest.approx(2 / 6)
    assert mug["base_rate_within_3cm"] == pytest.approx(2 / 4)
    assert mug["ap_noise_free"] == pytest.approx(1.0)
    # worst order: every negative tied at 1, the positives at 0; the AP sums over distinct
    # thresholds, so all recall arrives at threshold 0 with precision 2/6 (2/4 within 3 cm)
    assert mug["ap_scan"] == pytest.approx(2 / 6)
    assert mug["ap_scan_within_3cm"] == pytest.approx(2 / 4)
    assert out["Hang-handbag"]["positives"] == 1


def test_summary_adds_up_the_physics_verdicts_per_group(probe) -> None:  # type: ignore[no-untyped-def]
    y = np.array([[True, False], [False, False]])
    dist = np.array([0.01, 0.04])
    rooms = []
    for verdicts in (["stable", "unstable"], ["stable"]):
        room = _room(y, np.zeros((2, 2)), np.zeros((2, 2)), dist)
        room["physics"] = {"Hang-mug": {"positive": verdicts, "beyond_3cm": ["penetrating"]}}
        rooms.append(room)
    out = probe.summarise(rooms)
    assert out["Hang-mug"]["physics"] == {"positive": {"stable": 2, "unstable": 1},
                                          "negative_within_3cm": {},
                                          "beyond_3cm": {"penetrating": 2}}  # fmt: skip
    assert "physics" not in out["Hang-handbag"]  # no verdicts for it
