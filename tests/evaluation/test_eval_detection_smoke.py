"""Smoke test of validation/eval_detection.py's core on a tiny setup (no library, no scans)."""

from __future__ import annotations

import json
import struct
from pathlib import Path

import numpy as np
import pytest

from afford_sim.descriptors.agglomeration import AgglomerationConfig, agglomerate
from afford_sim.descriptors.tensor import TensorConfig, compute_interaction_tensor, place_on_anchor
from afford_sim.evaluation import TruthScene, affordance_labels, footprint_from_points
from afford_sim.evaluation.runs import read_labelled_pcd
from afford_sim.evaluation.solids import ConvexSolids
from afford_sim.geometry.primitives import bowl_mesh, box_mesh
from afford_sim.geometry.sampling import sample_surface
from afford_sim.scenes.modelling.polygons import rectangle_xy
from afford_sim.scenes.rooms.annotations import SceneAnnotations, SupportSurface


@pytest.fixture(scope="module")
def ev(validation_script):  # type: ignore[no-untyped-def]
    return validation_script("eval_detection")


def _brute_force_ap(scores: np.ndarray, labels: np.ndarray) -> float:
    """Sum over distinct thresholds t (descending) of (R(t) - R(prev)) * P(t), by counting."""
    ap, prev_r = 0.0, 0.0
    for t in sorted(set(scores.tolist()), reverse=True):
        sel = scores >= t
        p = (sel & labels).sum() / sel.sum()
        r = (sel & labels).sum() / labels.sum()
        ap += (r - prev_r) * p
        prev_r = r
    return float(ap)


def test_average_precision_matches_brute_force(ev, rng) -> None:
    for trial in range(20):
        n = int(rng.integers(1, 60))
        scores = np.round(rng.random(n), 1 if trial % 2 else 6)  # ties on odd trials
        labels = rng.random(n) < 0.3
        if not labels.any():
            labels[0] = True
        got = ev.ep.pr_curve(scores, labels, int(labels.sum()))["ap"]
        assert got == pytest.approx(_brute_force_ap(scores, labels), abs=1e-12)
    perfect = ev.ep.pr_curve(np.array([0.9, 0.8, 0.1]), np.array([True, True, False]), 2)
    assert perfect["ap"] == pytest.approx(1.0)


def test_read_labelled_pcd_drops_nan_pixels(ev, tmp_path: Path) -> None:
    xyz = np.array([[0.1, 0.2, 0.9], [np.nan, np.nan, np.nan], [0.3, -0.1, 1.2]], np.float32)
    labels = np.array([1, 0, 20], np.uint32)
    header = (
        "VERSION 0.7\nFIELDS label x y z\nSIZE 4 4 4 4\nTYPE U F F F\nCOUNT 1 1 1 1\n"
        "WIDTH 3\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 3\nDATA binary\n"
    )
    body = b"".join(struct.pack("<I3f", int(k), *p) for k, p in zip(labels, xyz, strict=True))
    path = tmp_path / "c.pcd"
    path.write_bytes(header.encode("ascii") + body)
    pts, lab = read_labelled_pcd(path)
    assert pts.shape == (2, 3) and lab.tolist() == [1, 20]
    assert pts[1] == pytest.approx([0.3, -0.1, 1.2])


@pytest.fixture(scope="module")
def tiny(ev):
    table = box_mesh([-0.3, -0.3, -0.04], [0.3, 0.3, 0.0])
    rng = np.random.default_rng(0)
    tensors, footprints = [], []
    for name, query, n_q in (
        ("bowl", bowl_mesh(), 3_000),
        ("box", box_mesh([-0.04, -0.03, 0.0], [0.04, 0.03, 0.05]), 2_000),
    ):
        q = sample_surface(query, n_q, rng).points
        s = sample_surface(table, 8_000, rng).points
        T = place_on_anchor(q, np.zeros(3))
        tensors.append(
            compute_interaction_tensor(
                q,
                s,
                T,
                np.zeros(3),
                affordance="Place",
                object_name=name,
                config=TensorConfig(n_keypoints=64),
                rng=rng,
            )
        )
        footprints.append(footprint_from_points(f"Place-{name}", q @ T[:3, :3].T + T[:3, 3]))
    names = [f.name for f in footprints]
    descs = {"agglomeration_1cm": agglomerate(tensors, AgglomerationConfig(cell_m=0.01))}
    example = sample_surface(table, 500, rng).points
    models = ev.DetectorSet(names, tensors, footprints, descs, [example, example])
    truth = TruthScene(
        SceneAnnotations(
            supports=(
                SupportSurface("t/top", "t", "table", 0.0, rectangle_xy((-0.3, -0.3), (0.3, 0.3))),
            )
        ),
        ConvexSolids.from_pieces({"t/0": table.vertices}),
    )
    cloud = sample_surface(table, 20_000, np.random.default_rng(1)).points
    scenes = []
    for split, seed in (("dev", 2), ("held_out", 3)):
        idx = np.random.default_rng(seed).choice(len(cloud), 8, replace=False)
        tp = cloud[idx]
        normals = np.tile([0.0, 0.0, 1.0], (len(tp), 1))
        labels = {
            n: affordance_labels(truth, tp, fp) for n, fp in zip(names, footprints, strict=True)
        }
        scenes.append(
            ev.EvaluationScene(
                f"table-{split}",
                "kitchen",
                split,
                cloud,
                tp,
                normals,
                ["uniform"] * len(tp),
                labels,
                {"t/0": table.vertices},
            )
        )
    return models, scenes


def test_evaluate_tiny_setup(ev, tiny) -> None:
    models, scenes = tiny
    variants = ["single", "agglomeration_1cm", "icp", "random", "normal_up"]
    res = ev.evaluate(
        scenes, models, variants, physics_k=0, rng=np.random.default_rng(0), log=lambda *_: None
    )
    res = json.loads(json.dumps(res))  # JSON-ready
    assert [r["split"] for r in res["scenes"]] == ["dev", "held_out"]
    for split in ("dev", "held_out"):
        figs = res[split]["variants"]
        assert set(figs) == set(variants)
        for v, f in figs.items():
            assert f["threshold"] == ev.THRESHOLDS[v]
            assert f["place_positives"] > 0 and f["place_pairs"] == 16
            assert 0.0 <= f["place_ap"] <= 1.0
            assert f["hang_ap"] is None and f["physics_checks"] == 0
            assert f["place_ap_generated"] == pytest.approx(f["place_ap"])
            assert f["place_ap_real"] is None
    # the truth on a bare table top: every point inside the footprint margin is positive, so
    # normal_up (all normals up) ties everything and scores the positive rate
    f = res["dev"]["variants"]["normal_up"]
    assert f["place_ap_pooled"] == pytest.approx(f["place_positives"] / f["place_pairs"])
    per = res["dev"]["per_affordance"]["single"]
    assert set(per) == {"Place-bowl", "Place-box"}
    assert f["place_recall"] == pytest.approx(1.0)


@pytest.mark.real_data
def test_real_capture_truth(ev, real_data_dir: Path) -> None:
    from afford_sim.evaluation import labelled_scan, real_place_labels

    path = real_data_dir / "sensor" / "learn3.pcd"
    if not path.exists():
        pytest.skip(f"{path} is absent (the labelled Kinect captures of shared/data/real/sensor)")
    points, labels = read_labelled_pcd(path)
    assert labels is not None and len(points) == len(labels) > 100_000
    assert np.isfinite(points).all()  # the NaN pixels are gone
    keep = np.random.default_rng(0).choice(len(points), 40_000, replace=False)
    scan = labelled_scan(points[keep], labels[keep], np.random.default_rng(0))
    assert scan.background == 1 and len(scan.objects()) == 2
    assert scan.table.mean() > 0.5 and scan.camera_table[2] > 0.3
    # the objects stand on the table: their points are above it
    assert np.median(scan.points_table[scan.labels != scan.background, 2]) > 0.02
    table = scan.points_table[scan.table][::500]
    a = np.linspace(0.0, 2.0 * np.pi, 24, endpoint=False)
    mug = footprint_from_points(
        "Place-mug", np.column_stack([0.03 * np.cos(a), 0.03 * np.sin(a), np.linspace(0, 0.1, 24)])
    )
    got = real_place_labels(scan, table, mug)
    assert 0.3 < got.mean() < 1.0  # most of the table affords it, not next to the boxes


def test_a_scene_unit_round_trips_and_its_bytes_are_stable() -> None:
    from afford_sim.evaluation.runs import _npz_bytes, scene_result

    arrays = {"score/single": np.arange(12.0).reshape(4, 3, 1),
              "label/Place-bowl": np.array([True, False, True, True])}  # fmt: skip
    first = _npz_bytes(arrays)
    assert _npz_bytes(dict(reversed(list(arrays.items())))) == first  # no clock, no order
    row = {"scene": "s", "kind": "kitchen", "split": "dev", "n_test_points": 4}
    doc = json.dumps({"row": row, "verdicts": {"single": {"Place-bowl": ["stable"]}}})
    r = scene_result(first, doc.encode())
    assert r.scores["single"].shape == (4, 3, 1) and r.labels["Place-bowl"].sum() == 3
    assert r.verdicts["single"]["Place-bowl"] == ["stable"] and len(r.test_points) == 4
