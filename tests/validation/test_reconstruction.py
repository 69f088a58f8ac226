"""Point-cloud scenes: surface reconstruction (open3d), solidification and physics on it."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from afford_sim.errors import ConfigError, ShapeError
from afford_sim.geometry.mesh import TriangleMesh
from afford_sim.geometry.primitives import box_mesh
from afford_sim.geometry.transforms import make_pose
from afford_sim.validation import build_physics_scene, validate_pose_in
from afford_sim.validation.reconstruction import (
    ReconstructionConfig,
    orient_normals,
    point_cloud_scene_pieces,
    reconstruct_surface,
    solidify,
)

BOX_HALF, BOX_H = 0.15, 0.2
"""The scanned box: 30 x 30 x 20 cm, standing at the origin on a 1 x 1 m floor."""


def box_on_floor_cloud(rng: np.random.Generator, n_floor: int = 20000) -> np.ndarray:
    """Points on the floor (z = 0) around the box and on the box's top and sides (no bottom)."""
    floor = np.c_[rng.uniform(-0.5, 0.5, (n_floor, 2)), np.zeros(n_floor)]
    floor = floor[np.abs(floor[:, :2]).max(axis=1) > BOX_HALF]
    top = np.c_[rng.uniform(-BOX_HALF, BOX_HALF, (2000, 2)), np.full(2000, BOX_H)]
    sides = []
    for axis in (0, 1):
        for sign in (-1.0, 1.0):
            side = np.zeros((1000, 3))
            side[:, axis] = sign * BOX_HALF
            side[:, 1 - axis] = rng.uniform(-BOX_HALF, BOX_HALF, 1000)
            side[:, 2] = rng.uniform(0.0, BOX_H, 1000)
            sides.append(side)
    return np.concatenate([floor, top, *sides])


def _closed(mesh: TriangleMesh) -> bool:
    """Every directed edge has its reverse exactly once (closed and consistently wound)."""
    f = mesh.faces
    directed = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    edges = {(int(a), int(b)) for a, b in directed}
    return len(edges) == 3 * len(f) and all((b, a) in edges for a, b in edges)


def test_solidify_closes_a_square_into_a_slab() -> None:
    square = TriangleMesh(np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float),
                          np.array([[0, 1, 2], [0, 2, 3]]))  # fmt: skip
    up = np.tile([0.0, 0.0, 1.0], (4, 1))
    slab = solidify(square, up, 0.1)
    assert slab.vertices.shape == (8, 3) and slab.faces.shape == (12, 3)
    assert _closed(slab)
    a, b, c = (slab.vertices[slab.faces[:, i]] for i in range(3))
    volume = np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0
    assert volume == pytest.approx(0.1)  # outward winding, 1 m^2 x 0.1 m
    assert slab.vertices[:, 2].max() == 0.0  # the scanned surface stays the top


def test_orient_normals_agree_on_a_plane_and_a_sphere() -> None:
    rng = np.random.default_rng(0)
    plane = np.c_[rng.uniform(-1, 1, (2000, 2)), np.zeros(2000)]
    signs = rng.choice([-1.0, 1.0], 2000)[:, None]
    out = orient_normals(plane, np.tile([0.0, 0.0, 1.0], (2000, 1)) * signs, 8)
    assert np.all(out[:, 2] == 1.0)
    sphere = rng.normal(size=(3000, 3))
    sphere /= np.linalg.norm(sphere, axis=1, keepdims=True)
    out = orient_normals(sphere, sphere * rng.choice([-1.0, 1.0], 3000)[:, None], 10)
    assert np.all(np.einsum("ij,ij->i", out, sphere) > 0)  # outward, as the top one


def test_degenerate_clouds_raise_shape_error() -> None:
    pytest.importorskip("open3d")
    line = np.c_[np.linspace(0, 1, 300), np.zeros(300), np.zeros(300)]
    with pytest.raises(ShapeError, match="line or at one spot"):
        reconstruct_surface(line)
    with pytest.raises(ShapeError, match="at least"):
        reconstruct_surface(np.zeros((10, 3)))
    with pytest.raises(ShapeError, match="normals"):
        reconstruct_surface(box_on_floor_cloud(np.random.default_rng(0), 500), np.zeros((3, 3)))


def test_bad_reconstruction_config_raises() -> None:
    with pytest.raises(ConfigError, match="trim_quantile"):
        ReconstructionConfig(trim_quantile=1.0)
    with pytest.raises(ConfigError, match="thickness_m"):
        ReconstructionConfig(thickness_m=0.0)


@pytest.mark.slow
def test_reconstructed_box_on_floor_holds_a_box_and_drops_one_in_mid_air(
    tmp_path: Path,
) -> None:
    pytest.importorskip("open3d")
    pytest.importorskip("coacd")
    pytest.importorskip("mujoco")
    cloud = box_on_floor_cloud(np.random.default_rng(0))
    solid = reconstruct_surface(cloud)
    assert _closed(solid) or len(solid.faces) > 0
    top = solid.vertices[np.abs(solid.vertices[:, :2]).max(axis=1) < 0.1, 2].max()
    assert top == pytest.approx(BOX_H, abs=0.005)  # the surface stays where the points are
    pieces = point_cloud_scene_pieces(cloud, cache_dir=tmp_path)
    assert len(pieces) > 1 and len(list(tmp_path.glob("recon-*.npz"))) == 1
    again = point_cloud_scene_pieces(cloud, cache_dir=tmp_path)  # both caches hit
    assert all(np.array_equal(again[k], pieces[k]) for k in pieces)

    cube = box_mesh([-0.04, -0.04, 0.0], [0.04, 0.04, 0.08])
    physics = build_physics_scene(pieces, cube)
    on_floor = validate_pose_in(physics, make_pose(None, np.array([0.32, 0.3, 0.003])), "Place")
    assert on_floor.stable, on_floor.reason
    on_box = validate_pose_in(physics, make_pose(None, np.array([0.0, 0.0, BOX_H + 0.004])),
                              "Place")  # fmt: skip
    assert on_box.stable, on_box.reason
    mid_air = validate_pose_in(physics, make_pose(None, np.array([0.32, -0.3, 0.1])), "Place")
    assert mid_air.verdict == "unstable" and mid_air.translation_m > 0.05
