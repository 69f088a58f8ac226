"""Fixtures shared by the whole test suite."""

from __future__ import annotations

import importlib.util
import os
import sys

# Headless rendering: MUJOCO_GL must be set before mujoco is first imported in this process
# (rendering tests import it late, but physics tests may import it first).
os.environ.setdefault("MUJOCO_GL", "egl")

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest

from afford_sim.descriptors.tensor import (
    InteractionTensor,
    compute_interaction_tensor,
    place_on_anchor,
)
from afford_sim.geometry.mesh import TriangleMesh
from afford_sim.geometry.primitives import box_mesh, merge_meshes
from afford_sim.geometry.sampling import sample_surface
from afford_sim.scenes.example import demo_query_object, demo_training_table

REAL_DATA_DIR = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "real"
"""The authors' real scans, in ``shared/data/real/`` beside the checkout (never copied in)."""


@pytest.fixture(scope="session")
def real_data_dir() -> Path:
    """Folder of the real scans; skips the test when it is absent."""
    if not REAL_DATA_DIR.is_dir():
        pytest.skip(
            f"real data folder {REAL_DATA_DIR} is absent; it is ../shared/data/real/ beside the "
            "checkout (bowl.ply, kitchen5.ply, scene-stool.pcd)"
        )
    return REAL_DATA_DIR


VALIDATION_DIR = Path(__file__).resolve().parents[1] / "validation"
"""The experiment scripts (``validation/*.py``), which are not part of the package."""


@pytest.fixture(scope="session")
def validation_script() -> Callable[[str], ModuleType]:
    """Load ``validation/<name>.py`` as module ``name`` (registered in ``sys.modules``, where
    the scripts' dataclasses look their module up), once per session."""

    def load(name: str) -> ModuleType:
        if name in sys.modules:
            return sys.modules[name]
        spec = importlib.util.spec_from_file_location(name, VALIDATION_DIR / f"{name}.py")
        assert spec is not None and spec.loader is not None
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        spec.loader.exec_module(module)
        return module

    return load


# --- shared engine fixtures (small, seeded) ------------------------------------------------------

SMALL_QUERY_POINTS = 20_000
"""Query (bowl) points of the shared trained example: 1/5 of the authors' 100k, ~5 s to train."""
SMALL_SCENE_POINTS = 60_000
"""Scene (table) points of the shared trained example: 1/5 of the authors' 300k."""


@pytest.fixture
def rng() -> np.random.Generator:
    """A freshly seeded generator for each test."""
    return np.random.default_rng(20240607)


@dataclass(frozen=True)
class TrainedExample:
    """A trained iT with everything it was trained from.

    Attributes
    ----------
    query_points_object : (n_q, 3) float64
        Dense query cloud in the object frame, metres.
    scene_points : (n_s, 3) float64
        Dense training scene cloud (scene frame, z up), metres.
    T_scene_object : (4, 4) float64
        Pose of the query object in the example interaction.
    tensor : InteractionTensor
        The descriptor. Shared by many tests: never mutate it (or its ``meta``).
    """

    query_points_object: np.ndarray
    scene_points: np.ndarray
    T_scene_object: np.ndarray
    tensor: InteractionTensor


def train_example(
    scene_mesh: TriangleMesh, n_query: int, n_scene: int, seed: int, anchor: tuple[float, ...]
) -> TrainedExample:
    """Train Place-bowl on ``scene_mesh`` with the bowl's bottom-mid on ``anchor`` (seeded)."""
    rng = np.random.default_rng(seed)
    query = sample_surface(demo_query_object(), n_query, rng).points
    scene = sample_surface(scene_mesh, n_scene, rng).points
    anchor_arr = np.asarray(anchor, dtype=np.float64)
    T_scene_object = place_on_anchor(query, anchor_arr)
    tensor = compute_interaction_tensor(
        query, scene, T_scene_object, anchor_arr,
        affordance="Place", object_name="bowl", rng=rng,
    )  # fmt: skip
    for arr in (query, scene, T_scene_object):
        arr.setflags(write=False)
    return TrainedExample(query, scene, T_scene_object, tensor)


@pytest.fixture(scope="session")
def train_place_example() -> Callable[..., TrainedExample]:
    """The function :func:`train_example`, for tests that train their own example."""
    return train_example


@pytest.fixture(scope="session")
def place_bowl() -> TrainedExample:
    """Place-bowl trained on the demo's table top (anchor at its centre), 20k + 60k points."""
    table = demo_training_table()
    return train_example(table, SMALL_QUERY_POINTS, SMALL_SCENE_POINTS, 0, (0.0, 0.0, 0.0))


@pytest.fixture(scope="session")
def place_bowl_tensor(place_bowl: TrainedExample) -> InteractionTensor:
    """The descriptor of :func:`place_bowl`."""
    return place_bowl.tensor


ROOM_POINTS_PER_M2 = 66_000
"""Surface density of the test room, about that of the demo room (2M points on ~30 m²)."""
OVERHANG_HEIGHT_M = 0.025
"""Underside of the overhang board: lower than the 4.7 cm bowl."""


@dataclass(frozen=True)
class SmallRoom:
    """A small room with known regions and a few test points in each.

    Attributes
    ----------
    mesh : TriangleMesh
        Floor (top z = 0), a wall (inner face x = 0.8), a table top (z = 0.5) and an overhang
        board on posts (underside z = 0.025), world frame, metres.
    points : (n, 3) float64
        Seeded dense surface sample (~66k points per m²).
    test_points : dict of str to (k, 3) float64
        Sample points of each region: ``"floor"``, ``"table top"``, ``"board top"`` (free
        horizontal surfaces), ``"wall"`` (vertical) and ``"under overhang"`` (floor under the
        board).
    """

    mesh: TriangleMesh
    points: np.ndarray
    test_points: dict[str, np.ndarray]

    @property
    def free_regions(self) -> tuple[str, ...]:
        return ("floor", "table top", "board top")


def _nearest_sample(points: np.ndarray, targets: np.ndarray) -> np.ndarray:
    from scipy.spatial import cKDTree

    _, idx = cKDTree(points).query(targets, k=1)
    return points[idx]


@pytest.fixture(scope="session")
def small_room() -> SmallRoom:
    """The room of :class:`SmallRoom`, sampled with a fixed seed."""
    floor = box_mesh([-0.8, -0.6, -0.02], [0.8, 0.6, 0.0])
    wall = box_mesh([0.8, -0.6, 0.0], [0.85, 0.6, 0.8])
    table = box_mesh([-0.2, 0.1, 0.46], [0.3, 0.5, 0.5])
    board = box_mesh([-0.7, -0.5, OVERHANG_HEIGHT_M], [-0.3, -0.1, OVERHANG_HEIGHT_M + 0.02])
    posts = [
        box_mesh([x, y, 0.0], [x + 0.02, y + 0.02, OVERHANG_HEIGHT_M])
        for x in (-0.7, -0.32)
        for y in (-0.5, -0.12)
    ]
    mesh = merge_meshes(floor, wall, table, board, *posts)
    rng = np.random.default_rng(11)
    points = sample_surface(mesh, int(ROOM_POINTS_PER_M2 * mesh.area), rng).points
    targets = {
        # free floor well away from the wall, the table and the board (> crop radius 0.1 m)
        "floor": [(-0.15, -0.3, 0.0), (0.4, -0.3, 0.0), (0.5, 0.3, 0.0), (0.0, -0.45, 0.0)],
        "table top": [(0.05, 0.3, 0.5), (0.0, 0.25, 0.5), (0.1, 0.35, 0.5)],
        "board top": [(-0.5, -0.3, OVERHANG_HEIGHT_M + 0.02)],
        "wall": [(0.8, 0.0, 0.3), (0.8, -0.3, 0.5), (0.8, 0.3, 0.2), (0.8, 0.1, 0.65)],
        # floor under the board, at least 0.1 m inside its edges and away from its posts
        "under overhang": [(-0.5, -0.3, 0.0), (-0.45, -0.25, 0.0), (-0.55, -0.35, 0.0)],
    }
    test_points = {k: _nearest_sample(points, np.array(v)) for k, v in targets.items()}
    points.setflags(write=False)
    return SmallRoom(mesh, points, test_points)


# --- a legacy descriptor written by hand from the spec (it-method.md §6) ------------------------


@dataclass(frozen=True)
class HandWrittenLegacy:
    """A two-affordance legacy descriptor whose files were written from the format description.

    Not from afford_sim's writer: each value below is chosen by hand for block 0 and rotated by
    ``R_z(o * 45 deg)`` for block ``o``, as the spec describes, so a reader can be checked value
    by value. 2 cells per block: cell 0 holds a Place-bowl and a Sit-human-sitting entry,
    cell 1 one Place-bowl entry (3 entries per block).

    Attributes
    ----------
    folder : Path
        The folder with the eight files of id ``descriptor_id`` (no sidecar).
    descriptor_id : int
        ``N`` of ``New<N>_Approx_descriptor_8*.pcd``.
    names : list of (str, str)
        (affordance, object) in csv order.
    centroids, counts, starts, points, vectors, weights, affordance_ids, orientations,
    keypoint_ids : numpy arrays
        What the files hold, in afford_sim's terms (0-based affordance ids).
    """

    folder: Path
    descriptor_id: int
    names: list[tuple[str, str]]
    centroids: np.ndarray
    counts: np.ndarray
    starts: np.ndarray
    points: np.ndarray
    vectors: np.ndarray
    weights: np.ndarray
    affordance_ids: np.ndarray
    orientations: np.ndarray
    keypoint_ids: np.ndarray


_HAND_BLOCK0 = [
    # (cell, affordance id 1-based, keypoint id, point xyz, vector xyz, weight)
    (0, 1, 7, (0.012, 0.001, 0.004), (0.0, 0.0, -0.004), 0.9),
    (0, 2, 3, (0.008, -0.001, 0.006), (0.0, 0.003, -0.004), 0.5),
    (1, 1, 12, (-0.02, 0.01, 0.03), (0.0, 0.0, -0.03), 0.1),
]
"""Block-0 entries; Place entries end on the support plane z = 0 with v_z < 0 (spec §6)."""


def _pcd_text(rows: np.ndarray) -> str:
    n = len(rows)
    header = (
        "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\n"
        f"WIDTH {n}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {n}\nDATA ascii\n"
    )
    return header + "".join(" ".join(f"{v:.10f}" for v in row) + "\n" for row in rows)


def _write_hand_legacy(folder: Path, descriptor_id: int = 992) -> HandWrittenLegacy:
    """Write :class:`HandWrittenLegacy`'s files into ``folder`` (created) and return it."""
    import struct

    folder.mkdir(parents=True, exist_ok=True)
    cells = sorted({c for c, *_ in _HAND_BLOCK0})
    p0 = np.array([e[3] for e in _HAND_BLOCK0])
    v0 = np.array([e[4] for e in _HAND_BLOCK0])
    cell0 = np.array([e[0] for e in _HAND_BLOCK0])
    c0 = np.array([p0[cell0 == c].mean(axis=0) for c in cells])  # centroid = mean of entries
    n0 = np.array([int((cell0 == c).sum()) for c in cells])
    rows: dict[str, list[np.ndarray]] = {k: [] for k in ("c", "p", "v", "x", "d", "m")}
    for o in range(8):
        t = o * np.pi / 4
        rz = np.array([[np.cos(t), -np.sin(t), 0.0], [np.sin(t), np.cos(t), 0.0], [0, 0, 1.0]])
        rows["c"].append(c0 @ rz.T)
        rows["p"].append(p0 @ rz.T)
        rows["v"].append(v0)  # vectors are stored unrotated in every block
        rows["x"].append(np.array([[e[1], o, e[2]] for e in _HAND_BLOCK0], dtype=float))
        rows["d"].append(np.c_[np.linalg.norm(v0, axis=1), [e[5] for e in _HAND_BLOCK0], [0] * 3])
    counts = np.tile(n0, 8)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    members = np.c_[counts, starts, np.zeros(len(counts))]
    base = folder / f"New{descriptor_id}_Approx_descriptor_8"
    tables = {"": "c", "_points": "p", "_vectors": "v", "_extra": "x", "_vdata": "d"}
    for suffix, key in tables.items():
        Path(f"{base}{suffix}.pcd").write_text(_pcd_text(np.concatenate(rows[key])))
    Path(f"{base}_members.pcd").write_text(_pcd_text(members))
    per_o = [sum(1 for e in _HAND_BLOCK0 if e[1] == a) for a in (1, 2)]  # entries per affordance
    matrix = np.array([per_o] * 8, dtype="<f4")  # row-major 8 x n_aff
    (folder / f"point_count{descriptor_id}.dat").write_bytes(
        struct.pack("<II", 8, 2) + matrix.tobytes(order="C")
    )
    (folder / f"tmp{descriptor_id}.csv").write_text(
        "Directory,Affordance,Object\nPlacing,Place,bowl\nSitting,Sit,human-sitting\n"
    )
    extra = np.concatenate(rows["x"]).astype(np.int64)
    return HandWrittenLegacy(
        folder=folder,
        descriptor_id=descriptor_id,
        names=[("Place", "bowl"), ("Sit", "human-sitting")],
        centroids=np.concatenate(rows["c"]),
        counts=counts,
        starts=starts,
        points=np.concatenate(rows["p"]),
        vectors=np.concatenate(rows["v"]),
        weights=np.concatenate(rows["d"])[:, 1],
        affordance_ids=extra[:, 0] - 1,
        orientations=extra[:, 1],
        keypoint_ids=extra[:, 2],
    )


@pytest.fixture
def hand_legacy(tmp_path: Path) -> HandWrittenLegacy:
    """The descriptor of :class:`HandWrittenLegacy`, id 992, in ``tmp_path / "legacy"``."""
    return _write_hand_legacy(tmp_path / "legacy")
