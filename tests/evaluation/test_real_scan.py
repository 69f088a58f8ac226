"""Place truth of labelled real captures, on a synthetic organised cloud: a table and a box."""

from __future__ import annotations

import numpy as np
import pytest

from afford_sim.evaluation import (
    footprint_from_points,
    labelled_scan,
    real_place_labels,
    real_scan_pieces,
)
from afford_sim.evaluation.real_scan import fit_plane
from afford_sim.geometry.transforms import transform_points

BOX_LO, BOX_HI = np.array([0.05, -0.05, 0.0]), np.array([0.15, 0.05, 0.1])


def _look_at(eye: np.ndarray) -> np.ndarray:
    """T_table_camera of a camera at ``eye`` looking at the origin (x right, y down, z forward)."""
    z = -eye / np.linalg.norm(eye)
    x = np.cross(z, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    T = np.eye(4)
    T[:3, :3] = np.column_stack([x, y, z])
    T[:3, 3] = eye
    return T


@pytest.fixture(scope="module")
def capture():
    """(points_camera, labels, T_camera_table) of a 80 x 60 cm table with a 10 cm box."""
    rng = np.random.default_rng(3)
    g = np.arange(-0.4, 0.4, 0.004)
    tx, ty = np.meshgrid(g, np.arange(-0.3, 0.3, 0.004))
    table = np.column_stack([tx.ravel(), ty.ravel(), np.zeros(tx.size)])
    under = np.all((table[:, :2] >= BOX_LO[:2]) & (table[:, :2] <= BOX_HI[:2]), axis=1)
    table = table[~under]
    s = np.arange(0.0, 0.1 + 1e-9, 0.004)
    a, b = np.meshgrid(s, s)
    a, b = a.ravel(), b.ravel()
    top = np.column_stack([BOX_LO[0] + a, BOX_LO[1] + b, np.full(a.size, BOX_HI[2])])
    front = np.column_stack([BOX_LO[0] + a, np.full(a.size, BOX_LO[1]), b])
    side = np.column_stack([np.full(a.size, BOX_LO[0]), BOX_LO[1] + a, b])
    box = np.concatenate([top, front, side])
    points_table = np.concatenate([table, box])
    labels = np.r_[np.ones(len(table), int), np.full(len(box), 20)]
    T_table_camera = _look_at(np.array([-0.1, -0.7, 0.6]))
    points_camera = transform_points(np.linalg.inv(T_table_camera), points_table)
    points_camera += rng.normal(0.0, 0.001, points_camera.shape)
    return points_camera, labels, T_table_camera


def test_fit_plane_recovers_a_noisy_plane(rng) -> None:
    pts = np.column_stack([rng.uniform(-1, 1, (500, 2)), rng.normal(0, 0.002, 500)])
    outliers = rng.uniform(-1, 1, (200, 3))
    n, d, inl = fit_plane(np.vstack([pts, outliers]), rng, 0.01, 100)
    assert abs(n[2]) == pytest.approx(1.0, abs=1e-3) and abs(d) < 0.002
    assert inl[:500].mean() > 0.99


def test_table_frame_puts_the_table_at_zero_and_the_camera_above(capture) -> None:
    points_camera, labels, _ = capture
    scan = labelled_scan(points_camera, labels, np.random.default_rng(0))
    assert scan.background == 1 and scan.objects() == [20]
    assert np.abs(scan.points_table[scan.table, 2]).max() < 0.01
    assert scan.table[labels == 1].mean() > 0.99
    box_top = scan.points_table[labels == 20, 2].max()
    assert box_top == pytest.approx(0.1, abs=0.005)
    assert scan.camera_table[2] > 0.5  # the camera looks down at the table


def test_place_labels_on_table_next_to_box_and_on_its_top(capture) -> None:
    points_camera, labels, T_table_camera = capture
    scan = labelled_scan(points_camera, labels, np.random.default_rng(0))
    # known points in the synthetic table frame -> the fitted table frame
    T_fit = scan.T_table_camera @ np.linalg.inv(T_table_camera)
    known = np.array(
        [
            [-0.2, 0.0, 0.0],  # free table
            [0.03, 0.0, 0.0],  # 2 cm from the box: the box is inside the footprint
            [0.10, 0.0, 0.1],  # centre of the box's 10 x 10 cm top
            [0.396, 0.0, 0.0],  # on the table's edge: half the disc unobserved
        ]
    )
    pts = transform_points(T_fit, known)
    a = np.linspace(0, 2 * np.pi, 24, endpoint=False)
    mug = footprint_from_points(
        "Place-mug", np.column_stack([0.03 * np.cos(a), 0.03 * np.sin(a), np.linspace(0, 0.05, 24)])
    )
    assert real_place_labels(scan, pts, mug).tolist() == [True, False, True, False]
    big = footprint_from_points(
        "Place-plate",
        np.column_stack([0.09 * np.cos(a), 0.09 * np.sin(a), np.linspace(0, 0.02, 24)]),
    )
    assert real_place_labels(scan, pts, big).tolist() == [True, False, False, False]


def test_pieces_of_a_capture(capture) -> None:
    points_camera, labels, _ = capture
    scan = labelled_scan(points_camera, labels, np.random.default_rng(0))
    pieces = real_scan_pieces(scan)
    assert set(pieces) == {"table/0", "object_20/0"}
    box = pieces["object_20/0"]
    assert box[:, 2].min() == pytest.approx(0.0, abs=1e-9)  # extruded down to the table
    assert box[:, 2].max() == pytest.approx(0.1, abs=0.005)
    assert pieces["table/0"][:, 2].min() == pytest.approx(-0.03)
