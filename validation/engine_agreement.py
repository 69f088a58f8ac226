"""Agreement of the MuJoCo and PyBullet pose checks on the same Place poses.

Generates a few rooms (``afford_sim.scenes.rooms.generate.generate_scene`` with fixed seeds) and,
for each
(scene, object) pair of a few convex library objects (no CoACD time), compiles one MuJoCo model
(:func:`afford_sim.validation.build_physics_scene`) and one PyBullet world
(:func:`afford_sim.validation.bullet.build_bullet_scene`) and validates the same Place poses in
both (:func:`~afford_sim.validation.validate_pose_in`,
:func:`~afford_sim.validation.bullet.validate_pose_bullet_in`, default
:class:`~afford_sim.validation.ValidationConfig`). The poses lie on the scene's annotated support
surfaces (floor and basins left out), random yaw, of four kinds:

- ``good``: the whole footprint over the surface, base 2 mm above it (expected ``stable``);
- ``lifted``: as ``good`` but 5 cm above the surface (expected ``unstable``: it falls 5 cm);
- ``edge``: centre within about half the footprint of a boundary edge of the surface, inside or
  outside, base 2 mm above it (``stable``, ``unstable`` or, against a wall or panel,
  ``penetrating``);
- ``sunk``: as ``good`` but the base 1 cm below the surface (expected ``penetrating``).

Prints the counts per verdict for each engine, the agreement overall and per pose kind, the
confusion matrix (rows MuJoCo, columns PyBullet), every disagreement with both engines' verdict,
reason, translation and rotation, and ends with one JSON line of the figures.

Usage::

    python validation/engine_agreement.py [--scale 1.0] [--seed 0]
"""

from __future__ import annotations

import argparse
import collections
import json
import math
import os
import platform
import time
from collections.abc import Mapping, Sequence

import numpy as np

from afford_sim.geometry.rotations import yaw_matrix
from afford_sim.geometry.transforms import make_pose
from afford_sim.scenes import build_object
from afford_sim.scenes.rooms.generate import generate_scene
from afford_sim.validation import (
    PoseValidation,
    ValidationConfig,
    build_physics_scene,
    scene_pieces,
    validate_pose_in,
)
from afford_sim.validation.bullet import build_bullet_scene, validate_pose_bullet_in
from afford_sim.validation.result import VERDICTS

SCENES: tuple[tuple[str, int], ...] = (("kitchen", 0), ("living", 1), ("office", 2))
"""Rooms of the experiment: (kind, seed of ``generate_scene``)."""

OBJECTS: tuple[str, ...] = ("brick", "crackers-box", "spam-can", "book")
"""Convex library objects placed (each collides as its one convex hull)."""

POSE_KINDS: tuple[str, ...] = ("good", "lifted", "edge", "sunk")
"""Kinds of drawn pose, in report order."""

COUNTS: dict[str, int] = {"good": 6, "lifted": 5, "edge": 9, "sunk": 4}
"""Poses of each kind per (scene, object) pair: 24 per pair, 288 over 3 scenes x 4 objects."""

GOOD_GAP_M = 0.002
LIFT_GAP_M = 0.05
SUNK_GAP_M = -0.01
EDGE_OFFSET_FRACTION = 0.6
"""An edge pose's centre lies within this fraction of the footprint's half-extent (along the
edge's outward normal) of the edge, inside or outside."""

_MAX_TRIES = 2000


def _footprint(mesh_xy: np.ndarray, yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return mesh_xy @ np.array([[c, s], [-s, c]])


def _supports(scene: object, height_m: float) -> list[object]:
    """Support surfaces that can take the object lifted by 5 cm (no floor, no basin)."""
    return [s for s in scene.annotations.supports  # type: ignore[attr-defined]
            if s.kind not in ("floor", "basin") and s.area_m2 > 0.02
            and s.clear_above_m > height_m + LIFT_GAP_M + 0.01]  # fmt: skip


def draw_poses(
    scene: object, mesh: object, counts: Mapping[str, int], rng: np.random.Generator
) -> list[dict[str, object]]:
    """Draw Place poses of ``mesh`` on ``scene``'s support surfaces.

    Parameters
    ----------
    scene : afford_sim.scenes.rooms.generate.Scene
        A generated room.
    mesh : TriangleMesh
        The object, base at ``z = 0``.
    counts : mapping of str to int
        Poses per kind (keys among :data:`POSE_KINDS`).
    rng : numpy.random.Generator
        Source of every random choice.

    Returns
    -------
    poses : list of dict
        ``kind``, ``support`` (part name), ``surface`` (annotation name) and ``T`` ((4, 4));
        edge poses add ``edge_offset_m`` (centre beyond the edge line, > 0 outside) and
        ``half_extent_m`` (footprint half-extent along the edge's outward normal).
    """
    verts = np.asarray(mesh.vertices)  # type: ignore[attr-defined]
    xy, height = verts[:, :2], float(verts[:, 2].max())
    supports = _supports(scene, height)
    if not supports:
        raise ValueError("no support surface can take the object")
    weights = np.array([s.area_m2 for s in supports])
    out: list[dict[str, object]] = []
    for kind in POSE_KINDS:
        n = int(counts.get(kind, 0))
        for _ in range(n):
            for _try in range(_MAX_TRIES):
                s = supports[rng.choice(len(supports), p=weights / weights.sum())]
                yaw = float(rng.uniform(0.0, 2.0 * np.pi))
                foot = _footprint(xy, yaw)
                if kind == "edge":
                    poly = s.polygon_xy
                    lengths = np.linalg.norm(np.roll(poly, -1, axis=0) - poly, axis=1)
                    k = rng.choice(len(poly), p=lengths / lengths.sum())
                    a, b = poly[k], poly[(k + 1) % len(poly)]
                    d = (b - a) / lengths[k]
                    normal = np.array([d[1], -d[0]])  # outward for a counter-clockwise polygon
                    half = float(np.max(foot @ normal))
                    offset = rng.uniform(-EDGE_OFFSET_FRACTION, EDGE_OFFSET_FRACTION) * half
                    centre = a + rng.uniform(0.1, 0.9) * (b - a) + offset * normal
                    gap = GOOD_GAP_M
                    extra = {"edge_offset_m": round(float(offset), 4),
                             "half_extent_m": round(half, 4)}  # fmt: skip
                else:
                    lo, hi = s.polygon_xy.min(axis=0), s.polygon_xy.max(axis=0)
                    centre = rng.uniform(lo, hi)
                    if not s.contains_xy(foot + centre).all():
                        continue
                    gap = {"good": GOOD_GAP_M, "lifted": LIFT_GAP_M, "sunk": SUNK_GAP_M}[kind]
                    extra = {}
                T = make_pose(yaw_matrix(yaw), np.r_[centre, s.height_m + gap])
                out.append({"kind": kind, "support": s.part, "surface": s.name, "T": T, **extra})
                break
            else:
                raise ValueError(f"could not draw a {kind!r} pose in {_MAX_TRIES} tries")
    return out


def _summary(v: PoseValidation) -> dict[str, object]:
    t, r = v.translation_m, v.rotation_deg
    return {"verdict": v.verdict, "reason": v.reason,
            "translation_m": t if math.isfinite(t) else None,
            "rotation_deg": r if math.isfinite(r) else None}  # fmt: skip


def run_agreement(
    scenes: Sequence[tuple[str, int]] = SCENES,
    objects: Sequence[str] = OBJECTS,
    counts: Mapping[str, int] | None = None,
    *,
    seed: int = 0,
    config: ValidationConfig | None = None,
) -> dict[str, object]:
    """Validate the same drawn Place poses in MuJoCo and PyBullet.

    Parameters
    ----------
    scenes : sequence of (str, int)
        Rooms as (kind, seed).
    objects : sequence of str
        Library object names.
    counts : mapping of str to int, optional
        Poses per kind per (scene, object) pair; :data:`COUNTS` by default.
    seed : int
        Seed of the pose draws (pair ``i`` uses ``seed + i``).
    config : ValidationConfig, optional
        Shared settings of both engines.

    Returns
    -------
    result : dict
        ``placements``: one dict per pose (``scene``, ``object``, ``support``, ``surface``,
        ``kind``, ``xyz_m``, ``yaw_deg``, ``mujoco`` and ``bullet`` summaries with ``verdict``,
        ``reason``, ``translation_m``, ``rotation_deg``; ``agree``); ``figures``: see
        :func:`figures`; ``timing``: compile and check seconds per engine.
    """
    counts = dict(COUNTS if counts is None else counts)
    config = config or ValidationConfig()
    placements: list[dict[str, object]] = []
    timing = collections.Counter[str]()
    pair = 0
    for kind, scene_seed in scenes:
        scene = generate_scene(kind, np.random.default_rng(scene_seed))
        pieces = scene_pieces(scene)
        for name in objects:
            mesh = build_object(name)
            poses = draw_poses(scene, mesh, counts, np.random.default_rng(seed + pair))
            pair += 1
            t0 = time.perf_counter()
            physics = build_physics_scene(pieces, mesh, config)
            t1 = time.perf_counter()
            world = build_bullet_scene(pieces, mesh, config)
            t2 = time.perf_counter()
            timing["mujoco_compile_s"] += t1 - t0
            timing["bullet_compile_s"] += t2 - t1
            try:
                for pose in poses:
                    T = pose["T"]
                    t0 = time.perf_counter()
                    mj = validate_pose_in(physics, T, "Place", config, support=pose["support"])
                    t1 = time.perf_counter()
                    bt = validate_pose_bullet_in(world, T, "Place", config,
                                                 support=pose["support"])  # fmt: skip
                    t2 = time.perf_counter()
                    timing["mujoco_check_s"] += t1 - t0
                    timing["bullet_check_s"] += t2 - t1
                    placements.append({
                        "scene": f"{kind}:{scene_seed}", "object": name,
                        "support": pose["support"], "surface": pose["surface"],
                        "kind": pose["kind"],
                        "xyz_m": [round(float(x), 4) for x in T[:3, 3]],
                        "yaw_deg": round(math.degrees(math.atan2(T[1, 0], T[0, 0])), 1),
                        **{k: pose[k] for k in ("edge_offset_m", "half_extent_m") if k in pose},
                        "mujoco": _summary(mj), "bullet": _summary(bt),
                        "agree": mj.verdict == bt.verdict,
                    })  # fmt: skip
            finally:
                world.close()
    return {"placements": placements, "figures": figures(placements),
            "timing": {k: round(v, 3) for k, v in timing.items()}}  # fmt: skip


def figures(placements: Sequence[Mapping[str, object]]) -> dict[str, object]:
    """Counts, agreement rates and confusion matrix of a list of placements.

    Returns
    -------
    figures : dict
        ``n``, ``counts`` (engine -> verdict -> n), ``agreement`` (fraction), ``agreement_by_kind``
        (kind -> fraction), ``n_by_kind``, ``confusion`` (MuJoCo verdict -> PyBullet verdict -> n)
        and ``n_disagreements``.
    """
    n = len(placements)
    counts = {e: {v: sum(1 for p in placements if p[e]["verdict"] == v) for v in VERDICTS}  # type: ignore[index]
              for e in ("mujoco", "bullet")}  # fmt: skip
    confusion = {a: {b: sum(1 for p in placements if p["mujoco"]["verdict"] == a  # type: ignore[index]
                            and p["bullet"]["verdict"] == b) for b in VERDICTS}  # type: ignore[index]
                 for a in VERDICTS}  # fmt: skip
    by_kind: dict[str, float | None] = {}
    n_by_kind: dict[str, int] = {}
    for kind in POSE_KINDS:
        sel = [p for p in placements if p["kind"] == kind]
        n_by_kind[kind] = len(sel)
        by_kind[kind] = round(sum(p["agree"] for p in sel) / len(sel), 4) if sel else None
    n_agree = sum(bool(p["agree"]) for p in placements)
    return {"n": n, "counts": counts, "agreement": round(n_agree / n, 4) if n else None,
            "agreement_by_kind": by_kind, "n_by_kind": n_by_kind, "confusion": confusion,
            "n_disagreements": n - n_agree}  # fmt: skip


def _fmt(s: Mapping[str, object]) -> str:
    t, r = s["translation_m"], s["rotation_deg"]
    ts = "nan" if t is None else f"{t * 1e3:.1f} mm"  # type: ignore[operator]
    rs = "nan" if r is None else f"{r:.1f} deg"
    return f"{s['verdict']:<11} ({ts}, {rs}) {s['reason']}"


def report(result: Mapping[str, object]) -> str:
    """Format the tables and the disagreement list of :func:`run_agreement`'s result."""
    fig = result["figures"]
    placements = result["placements"]
    lines = [f"{fig['n']} placements", "", "verdict counts:",  # type: ignore[index]
             f"  {'engine':<8}" + "".join(f"{v:>13}" for v in VERDICTS)]  # fmt: skip
    for e in ("mujoco", "bullet"):
        lines.append(f"  {e:<8}" + "".join(f"{fig['counts'][e][v]:>13}" for v in VERDICTS))  # type: ignore[index]
    lines += ["", f"agreement: {fig['agreement']:.1%} ({fig['n'] - fig['n_disagreements']}"  # type: ignore[index]
              f"/{fig['n']})"]  # type: ignore[index]  # fmt: skip
    for kind in POSE_KINDS:
        rate = fig["agreement_by_kind"][kind]  # type: ignore[index]
        if rate is not None:
            lines.append(f"  {kind:<7} {rate:.1%} of {fig['n_by_kind'][kind]}")  # type: ignore[index]
    lines += ["", "confusion (rows MuJoCo, columns PyBullet):",
              f"  {'':<12}" + "".join(f"{v:>13}" for v in VERDICTS)]  # fmt: skip
    for a in VERDICTS:
        lines.append(f"  {a:<12}" + "".join(f"{fig['confusion'][a][b]:>13}" for b in VERDICTS))  # type: ignore[index]
    bad = [p for p in placements if not p["agree"]]  # type: ignore[union-attr]
    lines += ["", f"disagreements ({len(bad)}):"]
    for i, p in enumerate(bad, 1):
        where = ""
        if "edge_offset_m" in p:
            where = (f", centre {p['edge_offset_m'] * 1e3:+.0f} mm past the edge (half-extent "
                     f"{p['half_extent_m'] * 1e3:.0f} mm)")  # fmt: skip
        lines.append(f"  [{i}] {p['scene']} {p['object']} on {p['surface']} ({p['kind']}), "
                     f"xyz {p['xyz_m']} m, yaw {p['yaw_deg']} deg{where}")  # fmt: skip
        lines.append(f"      mujoco: {_fmt(p['mujoco'])}")
        lines.append(f"      bullet: {_fmt(p['bullet'])}")
    return "\n".join(lines)


def main() -> None:
    """Run the experiment and print its report."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--scale", type=float, default=1.0,
                        help="multiply the poses per kind per pair (24 per pair)")  # fmt: skip
    args = parser.parse_args()
    counts = {k: max(1, round(v * args.scale)) for k, v in COUNTS.items()}
    t0 = time.perf_counter()
    result = run_agreement(SCENES, OBJECTS, counts, seed=args.seed)
    wall = time.perf_counter() - t0
    print(f"scenes {[f'{k}:{s}' for k, s in SCENES]}, objects {list(OBJECTS)}, "
          f"poses per pair {counts}")  # fmt: skip
    print(report(result))
    print(f"\nwall {wall:.1f} s; {result['timing']}")
    print(json.dumps({
        "experiment": "engine_agreement", "machine": platform.machine(), "cpus": os.cpu_count(),
        "scenes": [f"{k}:{s}" for k, s in SCENES], "objects": list(OBJECTS),
        **result["figures"], "timing": result["timing"], "wall_s": round(wall, 2),
    }))  # fmt: skip


if __name__ == "__main__":
    main()
