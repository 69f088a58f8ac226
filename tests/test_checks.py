"""Boundary checks: check_pose refuses poses that are not rigid or lie absurdly far away."""

from __future__ import annotations

import numpy as np
import pytest

from afford_sim._checks import MAX_COORDINATE_M, check_pose
from afford_sim.errors import FrameError, ShapeError


def _pose(t: list[float]) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = t
    return T


def test_far_but_bounded_translation_is_accepted() -> None:
    T = _pose([MAX_COORDINATE_M, -MAX_COORDINATE_M, 12.5])
    np.testing.assert_array_equal(check_pose(T), T)


@pytest.mark.parametrize("t", [[1e30, 0.0, 0.0], [0.0, -2e6, 0.0], [0.0, 0.0, 1.000001e6]])
def test_translation_beyond_the_bound_is_a_frame_error(t: list[float]) -> None:
    with pytest.raises(FrameError, match=r"T_world_object: expected a translation within") as err:
        check_pose(_pose(t), "T_world_object")
    assert "metres" in str(err.value)


@pytest.mark.parametrize(("R", "det"), [(3.0 * np.eye(3), "det=27"), (np.zeros((3, 3)), "det=0")])
def test_scaled_or_zero_rotation_is_a_frame_error(R: np.ndarray, det: str) -> None:
    T = np.eye(4)
    T[:3, :3] = R
    with pytest.raises(FrameError, match=det):
        check_pose(T, "T_anchor_object")


def test_non_finite_pose_is_a_shape_error() -> None:
    with pytest.raises(ShapeError, match="finite"):
        check_pose(_pose([np.inf, 0.0, 0.0]))
