"""Smoke test of validation/engine_agreement.py: ~10 placements in MuJoCo and PyBullet."""

from __future__ import annotations

import json

import pytest

pytest.importorskip("mujoco")
pytest.importorskip("pybullet")



def test_engine_agreement_smoke(validation_script):  # type: ignore[no-untyped-def]
    ea = validation_script("engine_agreement")
    counts = {"good": 3, "lifted": 2, "edge": 2, "sunk": 3}
    result = ea.run_agreement([("kitchen", 0)], ["brick"], counts, seed=0)

    placements, fig = result["placements"], result["figures"]
    assert len(placements) == 10
    for p in placements:
        assert p["kind"] in ea.POSE_KINDS
        assert p["agree"] == (p["mujoco"]["verdict"] == p["bullet"]["verdict"])
        for engine in ("mujoco", "bullet"):
            s = p[engine]
            assert set(s) == {"verdict", "reason", "translation_m", "rotation_deg"}
            assert s["verdict"] in ea.VERDICTS and s["reason"]
    assert fig["n"] == 10
    assert fig["n_by_kind"] == counts
    for engine in ("mujoco", "bullet"):
        assert sum(fig["counts"][engine].values()) == 10
    assert sum(sum(row.values()) for row in fig["confusion"].values()) == 10
    assert fig["n_disagreements"] == sum(not p["agree"] for p in placements)
    json.dumps(result["figures"])  # JSON-ready

    # Clearly stable (footprint on the surface, 2 mm above) and clearly penetrating (sunk 1 cm):
    # both engines give the same, expected verdict.
    for p in placements:
        if p["kind"] == "good":
            assert p["mujoco"]["verdict"] == p["bullet"]["verdict"] == "stable", p
        if p["kind"] == "sunk":
            assert p["mujoco"]["verdict"] == p["bullet"]["verdict"] == "penetrating", p
    assert fig["agreement_by_kind"]["good"] == 1.0
    assert fig["agreement_by_kind"]["sunk"] == 1.0

    text = ea.report(result)
    assert "confusion" in text and "agreement" in text
