"""Smoke test of validation/eval_pr.py's core on a tiny synthetic setup (no library, no scans)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from afford_sim.descriptors.agglomeration import AgglomerationConfig
from afford_sim.descriptors.tensor import TensorConfig, compute_interaction_tensor, place_on_anchor
from afford_sim.geometry.primitives import bowl_mesh, box_mesh
from afford_sim.geometry.sampling import sample_surface


def test_pr_curve_known_values(validation_script) -> None:  # type: ignore[no-untyped-def]
    ev = validation_script("eval_pr")
    c = ev.pr_curve(np.array([0.9, 0.8, 0.7, 0.6]), np.array([True, False, True, False]), 3)
    # step sum: 1/3 * 1 + 1/3 * 2/3
    assert c["ap"] == pytest.approx(1 / 3 + 2 / 9)
    assert np.all(np.diff(c["thresholds"]) < 0)
    assert np.isnan(ev.pr_curve(np.array([0.5]), np.array([False]), 0)["ap"])


def test_evaluate_tiny_scene(validation_script) -> None:  # type: ignore[no-untyped-def]
    ev = validation_script("eval_pr")
    table = box_mesh([-0.3, -0.3, -0.04], [0.3, 0.3, 0.0])
    rng = np.random.default_rng(0)
    tensors = []
    for name, query, n_q in (
        ("bowl", bowl_mesh(), 3_000),
        ("box", box_mesh([-0.04, -0.03, 0.0], [0.04, 0.03, 0.05]), 2_000),
    ):
        q = sample_surface(query, n_q, rng).points
        s = sample_surface(table, 8_000, rng).points
        tensors.append(compute_interaction_tensor(
            q, s, place_on_anchor(q, np.zeros(3)), np.zeros(3), affordance="Place",
            object_name=name, config=TensorConfig(n_keypoints=64), rng=rng,
        ))  # fmt: skip
    scene = sample_surface(table, 20_000, np.random.default_rng(1)).points
    variants = {
        "agglomeration 1 cm": AgglomerationConfig(cell_m=0.01),
        "iT-All 1 cm": AgglomerationConfig(cell_m=0.01, variant="all"),
    }
    res = ev.evaluate([("table", scene)], tensors, variants, n_test_points=8, seed=0,
                      log=lambda *_: None)  # fmt: skip
    res = json.loads(json.dumps(res))  # JSON-ready
    assert res["n_test_points"] == 8 and res["n_scenes"] == 1
    assert res["n_pairs"] == 16
    assert res["affordances"] == ["Place-bowl", "Place-box"]
    assert res["n_gt_positive"] > 0  # the table top affords placing
    assert set(res["variants"]) == set(variants)
    for v in res["variants"].values():
        for key in ("any_orientation", "orientation_match"):
            d = v[key]
            assert 0.0 <= d["auc"] <= 1.0
            c = d["curve"]
            assert len(c["precision"]) == len(c["recall"]) == len(c["thresholds"]) > 0
            assert all(0.0 <= x <= 1.0 for x in c["precision"] + c["recall"])
            assert set(d["per_affordance_precision"]) == {"Place-bowl", "Place-box"}
        assert v["orientation_match"]["auc"] <= v["any_orientation"]["auc"] + 1e-12
    assert set(res["time_per_test_point_s"]) == {"single (all iTs)", *variants}
    assert all(r["reduction"] >= 1.0 for r in res["keypoint_reduction"].values())
