"""``afford-sim demo``: the embedded example end to end, with files written into ``--out``.

Trains Place-bowl on the built-in table top, detects it in the built-in room and reports how
the detections fall on the room's known regions. Messages and progress go through callbacks;
:mod:`afford_sim.cli` prints them.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from afford_sim._version import __version__
from afford_sim.errors import InputFileError

__all__ = ["DEMO_FILES", "run_demo"]

DEMO_FILES = ("place_bowl.npz", "room.ply", "detections.json", "summary.json")
"""Files the demo writes into its output folder."""
_MARKER = ".afford-sim-demo"


def _prepare_out(out: Path, force: bool) -> None:
    if out.exists() and not out.is_dir():
        raise InputFileError(
            f"{out}: --out must be a folder, found a file; choose another --out", path=str(out)
        )
    out.mkdir(parents=True, exist_ok=True)
    if (out / _MARKER).exists() or force:
        return
    foreign = [name for name in DEMO_FILES if (out / name).exists()]
    if foreign:
        raise InputFileError(
            f"{out}: holds {', '.join(foreign)} that the demo did not write; pass --force to "
            "overwrite them or choose another --out",
            path=str(out),
        )


ProgressFactory = Callable[[int, str], tuple[Callable[[int], None], Callable[[], None]]]


def _no_progress(total: int, desc: str) -> tuple[Callable[[int], None], Callable[[], None]]:
    return (lambda n: None), (lambda: None)


def run_demo(
    out: Path,
    *,
    seed: int = 0,
    force: bool = False,
    say: Callable[[str], None] = lambda text: None,
    progress: ProgressFactory = _no_progress,
) -> dict[str, Any]:
    """Run the demo and write its files into ``out``.

    Parameters
    ----------
    out : pathlib.Path
        Output folder (created if missing).
    seed : int
        Seed of every random draw.
    force : bool
        Overwrite files of the same names that the demo did not write.
    say : callable
        Receives one line per stage.
    progress : callable
        ``progress(total, desc) -> (update, close)`` for the detection progress bar.

    Returns
    -------
    summary : dict
        The content of ``summary.json``.
    """
    from afford_sim.demo import demo_query_object, demo_room, demo_training_table
    from afford_sim.descriptors.detection import (
        DetectionConfig,
        detect_affordance,
        select_test_points,
    )
    from afford_sim.descriptors.tensor import compute_interaction_tensor, place_on_anchor
    from afford_sim.geometry.mesh import triangle_normals
    from afford_sim.geometry.neighbours import SceneIndex
    from afford_sim.geometry.sampling import sample_surface
    from afford_sim.io import write_mesh
    from afford_sim.io.detections_file import write_detections
    from afford_sim.io.tensor_file import write_tensor

    _prepare_out(out, force)
    (out / _MARKER).write_text("written by afford-sim demo\n", encoding="utf-8")
    rng = np.random.default_rng(seed)

    t0 = time.perf_counter()
    say("[1/3] training Place-bowl on a 1.2 x 0.8 m table top (100k + 300k points)")
    query = sample_surface(demo_query_object(), 100_000, rng).points
    table = sample_surface(demo_training_table(), 300_000, rng).points
    anchor = np.zeros(3)
    tensor = compute_interaction_tensor(
        query, table, place_on_anchor(query, anchor), anchor,
        affordance="Place", object_name="bowl", rng=rng,
    )  # fmt: skip
    tensor.meta.update({"seed": seed, "afford_sim_version": __version__, "source": "demo"})
    write_tensor(out / "place_bowl.npz", tensor)
    t_train = time.perf_counter() - t0

    say("[2/3] sampling the room (2M points) and choosing 1,500 test points")
    room = demo_room()
    write_mesh(out / "room.ply", room.mesh)
    t1 = time.perf_counter()
    sample = sample_surface(room.mesh, 2_000_000, rng)
    dense = sample.points
    scene = SceneIndex(dense)
    chosen = select_test_points(len(dense), count=1500, rng=rng)
    test_points = dense[chosen]
    test_normals = triangle_normals(room.mesh.vertices, room.mesh.faces)[sample.face_index[chosen]]
    t_prep = time.perf_counter() - t1

    say("[3/3] detecting")
    update, close = progress(len(test_points), "Place-bowl")
    try:
        result = detect_affordance(
            scene, test_points, tensor, DetectionConfig(), test_normals=test_normals,
            progress=update,
        )  # fmt: skip
    finally:
        close()
    regions = _regions(room, result.test_points)
    accepted = np.zeros(len(result.test_points), dtype=bool)
    index = {tuple(p): i for i, p in enumerate(result.test_points)}
    for d in result.detections:
        accepted[index[tuple(d.point)]] = True
    summary = {
        "afford_sim_version": __version__,
        "seed": seed,
        "out": str(out),
        "files": list(DEMO_FILES),
        "n_test_points": len(test_points),
        "n_detections": len(result.detections),
        "timings_s": {
            "train": t_train,
            "prepare_scene": t_prep,
            "detect": result.stats["score_time_s"],
        },
        "test_points_per_s": result.stats["test_points_per_s"],
        "regions": {
            name: {"test_points": int(mask.sum()), "detected": int((mask & accepted).sum())}
            for name, mask in regions.items()
        },
    }
    write_detections(
        out / "detections.json",
        result.detections,
        {"scene": "built-in demo room", "descriptor": "place_bowl.npz", "seed": seed,
         "units": "m", "pose_convention": "T_world_object, 4x4 row-major, column vectors"},
    )  # fmt: skip
    from afford_sim.io.atomic import atomic_open

    with atomic_open(out / "summary.json") as fh:
        fh.write(json.dumps(summary, indent=1).encode("utf-8"))
    return summary


def _regions(room: object, points: np.ndarray) -> dict[str, np.ndarray]:
    """Ground-truth region of each test point of the demo room."""
    from afford_sim.demo import DemoRoom

    assert isinstance(room, DemoRoom)
    z = points[:, 2]
    under = np.all((points >= room.overhang_lo_m) & (points <= room.overhang_hi_m), axis=1)
    wall = np.abs(points[:, 0] - room.wall_x_m) < 1e-6
    flat = np.zeros(len(points), dtype=bool)
    for h in room.free_surface_heights_m:
        flat |= np.abs(z - h) < 1e-6
    flat &= ~under & ~wall
    return {
        "free horizontal surfaces": flat,
        "wall": wall & (z > 0.05),
        "under the overhang": under,
    }
