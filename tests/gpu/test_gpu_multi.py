"""The GPU path of multi-affordance detection (torch), checked on the CPU.

Independent references: the compiled numba path and the faithful reference path (crop and
KD-tree per test point) on random cluttered scenes; nearest points against scipy's KD-tree;
the float32 search with its certificate against float64. ``--device cuda`` without a GPU
falls back to the compiled path and says why.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from afford_sim.descriptors.agglomeration import AgglomerationConfig, agglomerate
from afford_sim.descriptors.multi_detection import (
    MultiDetectionConfig,
    detect_affordances,
    score_multi,
)
from afford_sim.errors import ConfigError, ShapeError
from afford_sim.geometry.neighbours import SceneIndex
from afford_sim.geometry.primitives import box_mesh
from afford_sim.geometry.sampling import sample_surface

torch = pytest.importorskip("torch")

from afford_sim.gpu import multi as gpu_multi  # noqa: E402
from afford_sim.gpu import resolve_device, score_multi_torch  # noqa: E402


@pytest.fixture(scope="module")
def joint(place_bowl_tensor):  # type: ignore[no-untyped-def]
    return agglomerate([place_bowl_tensor], AgglomerationConfig(cell_m=0.01, layout="joint"))


def _random_scene(seed: int) -> tuple[SceneIndex, np.ndarray]:
    """A table top with random boxes on it, and test points drawn from its upper points."""
    rng = np.random.default_rng(seed)
    meshes = [box_mesh((-0.5, -0.5, -0.04), (0.5, 0.5, 0.0))] + [
        box_mesh(lo, lo + rng.uniform(0.03, 0.12, 3))
        for lo in rng.uniform([-0.3, -0.3, 0.0], [0.2, 0.2, 0.0], size=(4, 3))
    ]
    pts = np.concatenate([sample_surface(m, 5_000, rng).points for m in meshes])
    tops = pts[pts[:, 2] > -1e-6]
    return SceneIndex(pts), tops[rng.choice(len(tops), 6, replace=False)]


@pytest.mark.parametrize("seed", [0, 3])
def test_torch_path_gives_the_compiled_scores(joint, seed: int) -> None:  # type: ignore[no-untyped-def]
    pytest.importorskip("numba")
    scene, test_points = _random_scene(seed)
    compiled = score_multi(scene, test_points, joint, MultiDetectionConfig(method="compiled"))
    got = score_multi_torch(scene, test_points, joint, device="cpu")
    ref = score_multi(scene, test_points, joint, MultiDetectionConfig(method="reference"))
    assert got.shape == ref.shape and ref.max() > 0.3
    np.testing.assert_allclose(got, compiled, atol=1e-9, rtol=0)
    assert np.all(got <= ref + 1e-9) and np.all(ref - got < np.exp(-8.0))  # the same bound


def test_mixed_precision_search_is_exact_and_certified(monkeypatch: pytest.MonkeyPatch) -> None:
    """float32 products, candidates re-measured in float64: the KD-tree's nearest points, also
    when the certificate fails (a grid of exact ties forces the float64 fallback)."""
    rng = np.random.default_rng(0)
    x = rng.uniform(-0.5, 0.5, (3_000, 3))
    grid = np.stack(np.meshgrid(*[np.arange(-5, 6) * 0.004] * 3, indexing="ij"), -1).reshape(-1, 3)
    x = np.vstack([x, grid])
    y = rng.uniform(-0.4, 0.4, (700, 3))
    y[:50] = grid[rng.choice(len(grid), 50)] + 0.002  # equidistant from 8 grid points
    xt, yt = torch.as_tensor(x), torch.as_tensor(y)
    d_true, _ = cKDTree(x).query(y)
    monkeypatch.setattr(gpu_multi, "_CHUNK_ELEMENTS", 100_000)  # several chunks
    # k = 1 leaves every centroid uncertified (all searched again in float64)
    for precision, k in (("float64", 8), ("mixed", 8), ("mixed", 2), ("mixed", 1)):
        monkeypatch.setattr(gpu_multi, "_CANDIDATES", k)
        idx, d2 = gpu_multi._nearest(torch, xt, yt, precision)
        np.testing.assert_allclose(np.sqrt(d2.numpy()), d_true, rtol=0, atol=1e-12)
        np.testing.assert_allclose(np.linalg.norm(x[idx.numpy()] - y, axis=1), d_true, atol=1e-12)


def test_torch_detections_equal_compiled_ones(joint) -> None:  # type: ignore[no-untyped-def]
    pytest.importorskip("numba")
    scene, test_points = _random_scene(5)
    config = MultiDetectionConfig(0.3, method="compiled")
    done: list[int] = []
    scores = score_multi_torch(scene, test_points, joint, config, device="cpu",
                               precision="mixed", progress=done.append)  # fmt: skip
    assert sum(done) == len(test_points)
    a = detect_affordances(scene, test_points, joint, config, scores=scores)
    b = detect_affordances(scene, test_points, joint, config)
    assert a.detections
    assert [(d.affordance, d.orientation) for d in a.detections] == [
        (d.affordance, d.orientation) for d in b.detections
    ]
    for x, y in zip(a.detections, b.detections, strict=True):
        np.testing.assert_array_equal(x.T_world_object, y.T_world_object)
        assert x.score == pytest.approx(y.score, abs=1e-9)
    with pytest.raises(ShapeError, match="scores"):
        detect_affordances(scene, test_points, joint, config, scores=scores[:2])


def test_device_choice_falls_back_to_the_cpu_without_a_gpu(monkeypatch: pytest.MonkeyPatch) -> None:
    assert resolve_device("cpu") == (None, None)
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    gpu, note = resolve_device("cuda")
    assert gpu is None and note and "no CUDA device" in note
    monkeypatch.setattr(torch.cuda, "is_available", lambda: True)
    monkeypatch.setattr(torch.cuda, "device_count", lambda: 1)
    assert resolve_device("cuda:0") == ("cuda:0", None)
    gpu, note = resolve_device("cuda:3")
    assert gpu is None and note and "1 CUDA device" in note
    with pytest.raises(ConfigError, match="device"):
        resolve_device("gpu")
    with pytest.raises(ConfigError, match="precision"):
        gpu_multi.score_torch(np.zeros((2, 3)), np.zeros((1, 3)), np.zeros((1, 3)),
                                np.ones(1), np.zeros(1, int),
                                (np.zeros((1, 3)), np.ones(1), np.ones(1), np.ones(1),
                                 np.zeros(1, int)), 1, 0.5, precision="half")  # fmt: skip


def test_the_pipeline_scores_on_the_gpu_path_when_given_a_device(joint) -> None:  # type: ignore[no-untyped-def]
    """pipeline.detect_multi with a torch device ("cpu" here): the CPU path's detections."""
    pytest.importorskip("numba")
    from afford_sim.pipeline.detect import detect_multi

    scene, test_points = _random_scene(2)
    config = MultiDetectionConfig(0.3, method="compiled")
    normals = np.tile([0.0, 0.0, 1.0], (len(test_points), 1))
    a = detect_multi(scene, test_points, joint, config, test_normals=normals, gpu="cpu")
    b = detect_multi(scene, test_points, joint, config, test_normals=normals)
    assert a.detections and a.stats["normal_check"] == 1.0
    poses = [d.to_dict()["pose"] for d in b.detections]
    assert [d.to_dict()["pose"] for d in a.detections] == poses
    assert a.stats["test_points_per_s"] > 0
