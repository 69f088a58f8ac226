"""Continuous rotational symmetry of a surface, and the pose error modulo it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from afford_sim.geometry.primitives import box_mesh, merge_meshes, revolve_profile
from afford_sim.geometry.rotations import rpy_matrix
from afford_sim.geometry.sampling import sample_surface
from afford_sim.geometry.symmetry import symmetric_angle, symmetry_axes
from afford_sim.geometry.transforms import make_pose

CAN = np.array([[0.0, 0.0], [0.05, 0.0], [0.05, 0.12], [0.0, 0.12]])


def _samples(mesh: object, n: int = 20_000) -> np.ndarray:
    return sample_surface(mesh, n, np.random.default_rng(0)).points  # type: ignore[arg-type]


def test_a_can_is_symmetric_about_its_axis_only() -> None:
    axes = symmetry_axes(_samples(revolve_profile(CAN, 48)))
    assert axes.shape == (1, 3) and abs(abs(axes[0, 2]) - 1.0) < 1e-3


def test_a_sphere_is_symmetric_about_every_axis() -> None:
    a = np.linspace(-math.pi / 2, math.pi / 2, 40)
    profile = np.column_stack([0.04 * np.cos(a), 0.04 * np.sin(a)])
    assert len(symmetry_axes(_samples(revolve_profile(profile, 64)))) == 3


@pytest.mark.parametrize("case", ["box", "can with a handle", "hexagonal prism 5 cm"])
def test_shapes_without_continuous_symmetry_have_no_axis(case: str) -> None:
    if case == "box":
        mesh = box_mesh([-0.05, -0.05, 0.0], [0.05, 0.05, 0.03])  # 90-degree symmetric only
    elif case == "can with a handle":
        handle = box_mesh([0.05, -0.01, 0.03], [0.08, 0.01, 0.09])
        mesh = merge_meshes(revolve_profile(CAN, 48), handle)
    else:  # 60-degree symmetric; 5 cm across corners is 3 mm from round
        mesh = revolve_profile(CAN, 6)
    assert len(symmetry_axes(_samples(mesh))) == 0


def test_the_error_modulo_an_axis_is_the_axis_tilt() -> None:
    axis = np.array([[1.0, 0.0, 0.0]])  # a nail along x
    T = make_pose(None, np.zeros(3))
    rolled = make_pose(rpy_matrix(math.radians(30.0), 0.0, 0.0), np.zeros(3))
    tilted = make_pose(rpy_matrix(math.radians(30.0), math.radians(4.0), 0.0), np.zeros(3))
    assert symmetric_angle(T, rolled, axis) == pytest.approx(0.0, abs=1e-12)
    assert symmetric_angle(T, rolled) == pytest.approx(math.radians(30.0))
    assert symmetric_angle(T, tilted, axis) == pytest.approx(math.radians(4.0), abs=1e-9)
    assert symmetric_angle(T, tilted, np.eye(3)) == 0.0
