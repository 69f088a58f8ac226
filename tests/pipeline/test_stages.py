"""The pipeline's stages on a tiny scene: a table-top file, Place-bowl, MuJoCo.

Independent expectations: the table's top face (z = 0.74 m) is where a bowl can be placed, its
sides are not; a bowl released on the top face settles; summaries count what they are given.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from afford_sim.descriptors.agglomeration import AgglomerationConfig, agglomerate
from afford_sim.errors import AffordSimError, ConfigError
from afford_sim.geometry.mesh import PointCloud
from afford_sim.geometry.primitives import box_mesh
from afford_sim.geometry.sampling import sample_surface
from afford_sim.io import write_mesh, write_points
from afford_sim.pipeline import (
    CheckRequest,
    Verdict,
    choose_checks,
    detect,
    load_scene,
    prepare,
    summarise,
    verify,
)
from afford_sim.validation.engine import make_engine

TOP = 0.74
TABLE = box_mesh((-0.6, -0.4, 0.70), (0.6, 0.4, TOP))


@pytest.fixture(scope="module")
def descriptor(place_bowl_tensor):  # type: ignore[no-untyped-def]
    return agglomerate([place_bowl_tensor], AgglomerationConfig(cell_m=0.01, layout="joint"))


@pytest.fixture(scope="module")
def table_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("stages") / "table.ply"
    write_mesh(path, TABLE)
    return path


def test_load_scene_reads_a_mesh_file(table_file: Path) -> None:
    scene = load_scene(table_file, np.random.default_rng(0), 6)
    assert scene.test_points.shape == scene.test_normals.shape == (6, 3)
    assert not scene.scan and scene.engine_name == "mujoco"
    assert np.allclose(np.linalg.norm(scene.test_normals, axis=1), 1.0)
    assert set(scene.collision().pieces)  # a closed box: one convex piece at least


def test_detect_finds_the_top_face_and_not_the_sides(table_file: Path, descriptor) -> None:  # type: ignore[no-untyped-def]
    scene = load_scene(table_file, np.random.default_rng(0), 8)
    prepared = prepare(scene)
    top = sample_surface(box_mesh((-0.3, -0.2, TOP - 1e-3), (0.3, 0.2, TOP)), 30,
                         np.random.default_rng(1)).points  # fmt: skip
    top[:, 2] = TOP
    side = np.column_stack([np.full(10, 0.6), np.linspace(-0.3, 0.3, 10), np.full(10, 0.72)])
    scene.test_points = np.vstack([top, side])
    scene.test_normals = np.vstack([np.tile([0, 0, 1.0], (30, 1)), np.tile([1.0, 0, 0], (10, 1))])
    result = detect(prepared, descriptor)
    on_top = [d for d in result.detections if d.point[2] > TOP - 1e-6]
    assert len(on_top) >= 15 and all(d.point[0] < 0.59 for d in result.detections)
    half = detect(prepared, descriptor, points=slice(0, 20)).detections
    assert [d.to_dict() for d in half] == [d.to_dict() for d in result.detections
                                           if any(np.array_equal(d.point, p) for p in top[:20])]
    chosen = choose_checks(result.detections, per_affordance=1, max_checks=4)
    assert chosen == [0]  # one checkable pair (Place-bowl): its best detection


def test_parts_search_one_grid_and_detect_as_each_part_alone(
    table_file: Path, descriptor, monkeypatch: pytest.MonkeyPatch
) -> None:  # type: ignore[no-untyped-def]
    """Two descriptor parts of one run build the scene's bucket grid once, and give the
    detections each part gives on a scene of its own (where it builds its own grid)."""
    import afford_sim.descriptors.multi_detection as md
    from afford_sim.pipeline.detect import DescriptorPart, detect_parts

    scene = load_scene(table_file, np.random.default_rng(0), 12)
    scene.test_points = np.column_stack([np.linspace(-0.3, 0.3, 12), np.zeros(12),
                                         np.full(12, TOP)])  # fmt: skip
    scene.test_normals = np.tile([0, 0, 1.0], (12, 1))
    alone = [detect(prepare(scene), descriptor).detections for _ in range(2)]
    built = []
    real = md.build_bucket_grid  # every grid of detection is built there (scene_grid)
    monkeypatch.setattr(md, "build_bucket_grid", lambda *a, **k: built.append(1) or real(*a, **k))
    parts = [DescriptorPart(f"part {k}", descriptor, 0.7) for k in range(2)]
    merged = detect_parts(prepare(scene), parts).detections
    assert len(built) == 1
    want = sorted((d.to_dict() for d in alone[0] + alone[1]), key=lambda d: -d["score"])
    assert [d.to_dict() for d in merged] == want and merged


def test_pruned_parts_detect_what_unpruned_parts_detect(table_file: Path, descriptor) -> None:  # type: ignore[no-untyped-def]
    """The pipeline prunes by default (what cannot reach a threshold is dropped): the same
    detections as every score computed, at two thresholds."""
    from afford_sim.pipeline.detect import DescriptorPart, detect_parts

    scene = load_scene(table_file, np.random.default_rng(0), 12)
    scene.test_points = np.column_stack([np.linspace(-0.3, 0.3, 12), np.zeros(12),
                                         np.full(12, TOP)])  # fmt: skip
    scene.test_normals = np.tile([0, 0, 1.0], (12, 1))
    scene.test_normals[::3] = [1.0, 0.0, 0.0]  # a wall's: the normal check rejects them all
    parts = [DescriptorPart("strict", descriptor, 0.8), DescriptorPart("loose", descriptor, 0.5)]
    result = detect_parts(prepare(scene), parts)
    pruned = result.detections
    plain = detect_parts(prepare(scene), parts, prune=False).detections
    assert pruned and len(pruned) == len(plain)
    # the wall points' triples are not scored, in either part: the stats add them up
    per_part = 4 * descriptor.n_affordances * descriptor.n_orientations
    assert result.stats["n_skipped_normal"] == 2 * per_part
    for a, b in zip(pruned, plain, strict=True):
        da, db = a.to_dict(), b.to_dict()
        assert da.pop("score") == pytest.approx(db.pop("score"), abs=1e-12)
        assert da == db


def test_verify_settles_the_best_detection(table_file: Path, descriptor) -> None:  # type: ignore[no-untyped-def]
    scene = load_scene(table_file, np.random.default_rng(0), 8)
    scene.test_points = np.array([[0.0, 0.0, TOP], [0.1, 0.1, TOP]])
    scene.test_normals = np.tile([0, 0, 1.0], (2, 1))
    result = detect(prepare(scene), descriptor)
    assert result.detections, "the bowl should be placeable at the table's centre"
    seen: list[Verdict] = []
    verdicts = verify(result.detections[:1], scene.collision(), make_engine("mujoco"),
                      on_verdict=seen.append)  # fmt: skip
    assert seen == verdicts and verdicts[0].verdict == "stable", verdicts[0].validation.reason
    assert verdicts[0].to_dict()["object"] == "bowl"
    off = result.detections[0].T_world_object.copy()
    off[0, 3] = 0.62  # beyond the edge
    request = CheckRequest("Place", "bowl", off)
    more = verify([request], scene.collision(), make_engine("mujoco"))
    assert more[0].verdict == "unstable"
    counts = summarise([*verdicts, *more])
    assert counts["n"] == 2 and counts["by_verdict"]["stable"] == 1
    assert counts["by_affordance"]["Place"]["unstable"] == 1


def test_threaded_verify_equals_the_serial_run_in_order(table_file: Path) -> None:
    """Two threads: the same verdicts in the same order, delivered as the serial run does;
    a request that fails part-way keeps the verdicts before it and names its index."""
    scene = load_scene(table_file, np.random.default_rng(0), 4)
    collision = scene.collision()
    poses = []
    for x, z in [(0.0, TOP + 0.002), (0.62, TOP + 0.002), (0.2, TOP + 0.004), (0.0, TOP - 0.02),
                 (-0.3, TOP + 0.002), (0.7, TOP + 0.002)]:  # fmt: skip
        T = np.eye(4)
        T[0, 3], T[2, 3] = x, z
        poses.append(CheckRequest("Place", "bowl" if x < 0.5 else "mug", T))
    serial = verify(poses, collision, make_engine("mujoco"))
    seen: list[Verdict] = []
    threaded = verify(poses, collision, make_engine("mujoco"), on_verdict=seen.append, threads=2)
    assert [v.to_dict() for v in threaded] == [v.to_dict() for v in serial]
    assert seen == threaded and [v.index for v in seen] == list(range(len(poses)))
    words = [v.verdict for v in serial]
    assert words[0] == "stable" and words[1] != "stable"  # the mug beyond the edge falls
    bad = [*poses[:3], CheckRequest("Place", "bowl", np.full((4, 4), np.nan)), *poses[3:]]
    got: list[Verdict] = []
    with pytest.raises(AffordSimError, match="detection 3"):
        verify(bad, collision, make_engine("mujoco"), on_verdict=got.append, threads=2)
    assert [v.to_dict() for v in got] == [v.to_dict() for v in serial[:3]]
    with pytest.raises(ConfigError, match="threads"):
        verify(poses, collision, make_engine("mujoco"), threads=-1)


def test_a_cloud_scene_is_a_scan(tmp_path: Path) -> None:
    cloud = sample_surface(TABLE, 50_000, np.random.default_rng(0)).points
    write_points(tmp_path / "t.ply", PointCloud(cloud))
    scene = load_scene(tmp_path / "t.ply", np.random.default_rng(0), 5)
    assert scene.scan and scene.collision().scan is not None


def test_the_agglomerated_library_is_cached_by_content(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import shutil

    import afford_sim.descriptors.agglomeration as agglomeration
    from afford_sim.pipeline import library_descriptor
    from afford_sim.resources import CACHE_ENV

    shipped = Path(__file__).resolve().parents[2] / "descriptors" / "library"
    lib = tmp_path / "lib"
    lib.mkdir()
    for name in ("Place-bowl", "Place-mug"):
        shutil.copyfile(shipped / f"{name}.npz", lib / f"{name}.npz")
    monkeypatch.setenv(CACHE_ENV, str(tmp_path / "cache"))
    first = library_descriptor(lib)
    cached = list((tmp_path / "cache" / "agglomerated").glob("*.npz"))
    assert len(cached) == 1

    def no_agglomeration(*args: object, **kwargs: object) -> None:
        raise AssertionError("agglomerated again instead of reading the cache")

    monkeypatch.setattr(agglomeration, "agglomerate", no_agglomeration)
    again = library_descriptor(lib)
    assert again.n_cells == first.n_cells and np.array_equal(again.weights, first.weights)
    monkeypatch.undo()
    monkeypatch.setenv(CACHE_ENV, str(tmp_path / "cache"))
    cached[0].write_bytes(b"not a zip")  # a damaged cache file is rebuilt, not trusted
    assert np.array_equal(library_descriptor(lib).weights, first.weights)
    (lib / "Place-mug.npz").unlink()  # another library: another key
    assert library_descriptor(lib).n_affordances == 1
    assert len(list((tmp_path / "cache" / "agglomerated").glob("*.npz"))) == 2
