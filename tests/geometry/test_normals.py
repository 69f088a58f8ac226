import numpy as np
import pytest

from afford_sim.errors import ShapeError
from afford_sim.geometry.normals import estimate_normals, fit_local_planes


def test_board_top_and_underside_face_their_viewpoints(rng: np.random.Generator) -> None:
    xy = rng.uniform(-0.5, 0.5, size=(5000, 2))
    board = np.column_stack([xy, np.full(len(xy), 0.7)])
    at = board[:10]
    up = estimate_normals(board, at, np.array([0.0, 0.0, 2.0]))
    down = estimate_normals(board, at, np.array([0.0, 0.0, 0.0]))
    assert np.allclose(up, [0.0, 0.0, 1.0], atol=1e-9)
    assert np.allclose(down, [0.0, 0.0, -1.0], atol=1e-9)


def test_projection_removes_noise_along_the_normal(rng: np.random.Generator) -> None:
    xy = rng.uniform(-0.5, 0.5, size=(20_000, 2))
    noisy = np.column_stack([xy, 0.7 + rng.normal(scale=0.004, size=len(xy))])
    at = noisy[:200]
    _, on_plane = fit_local_planes(noisy, at, np.array([0.0, 0.0, 2.0]), k=32)
    before = np.abs(at[:, 2] - 0.7)
    after = np.abs(on_plane[:, 2] - 0.7)
    assert after.mean() < 0.35 * before.mean()
    assert np.allclose(on_plane[:, :2], at[:, :2], atol=2e-3)  # moved along the normal only


def test_normals_bad_input() -> None:
    pts = np.random.default_rng(0).normal(size=(50, 3))
    with pytest.raises(ShapeError, match="viewpoints"):
        estimate_normals(pts, pts[:5], np.zeros((4, 3)))
    with pytest.raises(ShapeError, match="k"):
        estimate_normals(pts, pts[:5], np.zeros(3), k=2)
