"""Physics-validated precision of the iT detector's top detections against the paper's ICP baseline.

Our counterpart of the paper's human study (87 % preference of iT over ICP): instead of asking
people, every top-ranked placement is dropped in MuJoCo (the objects' catalogue densities)
(:func:`afford_sim.validation.validate_pose_in`, default
:class:`~afford_sim.validation.ValidationConfig`) and counts as correct when its verdict is
``"stable"``. Precision@k = stable / validated among a method's ``k`` best-ranked placements.

For every (scene, affordance):

1. *Candidates* (shared by both methods, so they rank the same points): ``--uniform`` seeded points
   drawn uniformly from the scene's dense surface samples plus, on generated scenes, ``--targeted``
   points near the annotated targets of the affordance's kind (Place: support surfaces; Hang:
   within 10 cm of a hook; Fill: within 6 cm of a tap outlet, the Fill examples' anchor). Uniform
   points alone rarely land on a hook, so without the targeted half Hang would measure the
   proposal, not the method. On kitchen5 (no annotations) candidates
   are uniform mesh vertices, as the authors test.
2. *iT detector*: the single-affordance descriptor of the library
   (:func:`~afford_sim.descriptors.detection.detect_affordance`, threshold 0 so that every candidate
   is ranked, free-space and surface-normal checks on, normals from the scene mesh); its
   detections sorted by score, best orientation per point, pose from the descriptor.
3. *ICP baseline* (:mod:`afford_sim.descriptors.icp_baseline`): the example (training scene crop in
   the anchor frame) aligned onto each candidate's crop from 8 yaw starts; rank = best inlier
   fraction; pose = the best alignment composed with the example's ``T_anchor_object``.
4. The ``--k`` best of each method are validated in MuJoCo in the scene's collision geometry:
   generated scenes: their exact convex pieces, Fill under their annotated tap outlets;
   kitchen5 (a scan): a height-field patch of its dense samples around each pose
   (:class:`~afford_sim.validation.scan_check.ScanChecker`; convex pieces of a whole room are
   centimetres coarse), Fill "not_checkable" (no tap is known in a scan). Fill openings are the
   objects' ``cavity`` parts.

Usage::

    python validation/physics_precision.py [--k 8] [--uniform 32] [--targeted 32] [--seed 0]
        [--affordances Place-bowl Place-book Place-mug Hang-mug Fill-cup] [--no-kitchen5]

Writes ``validation/results/physics_precision.json``, prints a table and ends with one JSON line.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

import numpy as np

from afford_sim.descriptors.detection import DetectionConfig, detect_affordance
from afford_sim.descriptors.icp_baseline import IcpConfig, icp_align, icp_scores
from afford_sim.descriptors.library_build import training_clouds
from afford_sim.descriptors.tensor import InteractionTensor
from afford_sim.geometry.mesh import TriangleMesh, triangle_normals, vertex_normals
from afford_sim.geometry.neighbours import SceneIndex
from afford_sim.geometry.rotations import yaw_matrix
from afford_sim.geometry.sampling import sample_surface
from afford_sim.geometry.transforms import compose, make_pose
from afford_sim.io import read_geometry
from afford_sim.io.atomic import atomic_open
from afford_sim.io.project.catalogue import default_catalogue_path, read_catalogue
from afford_sim.io.project.tensor import read_tensor
from afford_sim.scenes import build_object, object_spec
from afford_sim.scenes.rooms.generate import Scene, generate_scene
from afford_sim.validation import (
    ValidationConfig,
    build_physics_scene,
    scene_pieces,
    validate_pose_in,
)
from afford_sim.validation.criteria import FillOpening
from afford_sim.validation.scan_check import ScanChecker, ScanCloud

_ROOT = Path(__file__).resolve().parents[1]
_KITCHEN5 = _ROOT.parent / "shared" / "data" / "real" / "kitchen5.ply"
_SCENES = (("kitchen", 0), ("living", 1), ("office", 2))
_DEFAULT_AFFORDANCES = ("Place-bowl", "Place-book", "Place-mug", "Hang-mug", "Fill-cup")


def _targets(scene: Scene, kind: str, points: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """Mask of dense points near the annotated targets of an affordance kind."""
    a = scene.annotations
    mask = np.zeros(len(points), dtype=bool)
    if kind == "Place":
        up = normals[:, 2] > 0.9
        for s in a.supports:
            if s.kind in ("basin", "floor"):
                continue
            mask |= up & (np.abs(points[:, 2] - s.height_m) < 0.005) & s.contains_xy(points)
    elif kind == "Hang":
        for h in a.hooks:
            mask |= np.linalg.norm(points - h.point, axis=1) < 0.10
    elif kind == "Fill":  # the Fill examples' anchor is the tap outlet, the cup below it
        for t in a.taps:
            mask |= np.linalg.norm(points - t.point, axis=1) < 0.06
    return mask


def _example_anchor(name: str, tensor: InteractionTensor, seed: int) -> np.ndarray:
    """The training scene crop around the anchor, anchor frame (what ICP aligns)."""
    entry = next(e for e in read_catalogue(default_catalogue_path()).entries if e.name == name)
    _, scene_points = training_clouds(entry, seed)
    # T_anchor_object = translation(-a) @ T_scene_object: a = t(T_scene_object) - t(T_anchor_object)
    T_so = np.asarray(tensor.meta["placement"]["T_scene_object"], dtype=np.float64)
    a = T_so[:3, 3] - tensor.T_anchor_object[:3, 3]
    local = scene_points - a
    return local[np.linalg.norm(local, axis=1) <= tensor.crop_radius_m]


def _validate(physics: Any, poses: list[np.ndarray], affordance: str, sources: Any,
              opening: Any) -> list[dict[str, Any]]:  # fmt: skip
    if isinstance(physics, ScanChecker):
        return [physics.check(T, affordance, sources_world=sources,
                              fill_opening=opening).to_dict() for T in poses]  # fmt: skip
    return [validate_pose_in(physics, T, affordance, sources_world=sources,
                             fill_opening=opening).to_dict() for T in poses]  # fmt: skip


def _rank_icp(
    index: SceneIndex, cands: np.ndarray, example: np.ndarray, tensor: InteractionTensor,
    k: int, config: IcpConfig, rng: np.random.Generator,
) -> tuple[list[np.ndarray], list[float]]:  # fmt: skip
    scores = icp_scores(index, cands, example, tensor.crop_radius_m, config, rng)
    best_o = scores.argmax(axis=1)
    best = scores.max(axis=1)
    order = np.argsort(-best, kind="stable")[:k]
    poses, values = [], []
    for i in order.tolist():
        p = cands[i]
        crop = index.points[index.crop_indices(p, tensor.crop_radius_m)]
        T0 = make_pose(yaw_matrix(best_o[i] * 2.0 * np.pi / config.n_orientations), p)
        T, _, _ = icp_align(example, crop, T0, config, start_distance_m=tensor.crop_radius_m)
        poses.append(compose(T, tensor.T_anchor_object))
        values.append(float(best[i]))
    return poses, values


def _precision(verdicts: list[dict[str, Any]]) -> float | None:
    if not verdicts:
        return None
    return sum(v["verdict"] == "stable" for v in verdicts) / len(verdicts)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--affordances", nargs="+", default=list(_DEFAULT_AFFORDANCES))
    ap.add_argument("--k", type=int, default=8)
    ap.add_argument("--uniform", type=int, default=32)
    ap.add_argument("--targeted", type=int, default=32)
    ap.add_argument("--dense-points", type=int, default=1_000_000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--no-kitchen5", action="store_true")
    ap.add_argument("--out", type=Path, default=_ROOT / "validation" / "results")
    args = ap.parse_args()
    t_start = time.perf_counter()
    vconfig = ValidationConfig()
    icp_config = IcpConfig(max_points=1500)
    tensors = {a: read_tensor(_ROOT / "descriptors" / "library" / f"{a}.npz")
               for a in args.affordances}  # fmt: skip
    examples = {a: _example_anchor(a, t, 0) for a, t in tensors.items()}

    scenes: list[tuple[str, Any]] = []
    for kind, seed in _SCENES:
        scenes.append((f"{kind} seed {seed}", generate_scene(kind, np.random.default_rng(seed))))
    if not args.no_kitchen5 and _KITCHEN5.exists():
        scenes.append(("kitchen5", read_geometry(_KITCHEN5)))

    rows: list[dict[str, Any]] = []
    for label, scene in scenes:
        rng = np.random.default_rng([args.seed, len(rows)])
        real = not isinstance(scene, Scene)
        mesh: TriangleMesh = scene if real else scene.mesh
        sample = sample_surface(mesh, args.dense_points, rng)
        dense = sample.points
        index = SceneIndex(dense)
        if real:
            # a whole scanned room cut into convex pieces is centimetres coarse (CoACD's threshold
            # is relative to the mesh's size): every placement starts "penetrating" in MuJoCo.
            # A scan is checked on height-field patches of its samples instead.
            pieces, taps = {}, None
            cloud = ScanCloud(dense)
            vnormals = vertex_normals(mesh.vertices, mesh.faces)
        else:
            pieces = scene_pieces(scene)
            taps = np.array([t.point for t in scene.annotations.taps]).reshape(-1, 3)
            dense_normals = triangle_normals(mesh.vertices, mesh.faces)[sample.face_index]
        for aff in args.affordances:
            t0 = time.perf_counter()
            kind = aff.split("-", 1)[0]
            tensor = tensors[aff]
            if real:
                pick = rng.choice(len(mesh.vertices), size=args.uniform + args.targeted,
                                  replace=False)  # fmt: skip
                cands, normals = mesh.vertices[pick], vnormals[pick]
            else:
                target = np.flatnonzero(_targets(scene, kind, dense, dense_normals))
                uni = rng.choice(len(dense), size=args.uniform, replace=False)
                tgt = rng.choice(target, size=min(args.targeted, len(target)), replace=False)
                pick = np.concatenate([uni, tgt])
                cands, normals = dense[pick], dense_normals[pick]
            result = detect_affordance(index, cands, tensor, DetectionConfig(threshold=0.0),
                                       test_normals=normals)  # fmt: skip
            top = result.detections[: args.k]
            object_mesh = build_object(tensor.object_name)
            spec = object_spec(tensor.object_name)
            density = spec.density_kg_m3
            cavity = spec.parts.get("cavity")
            opening = None if cavity is None else FillOpening(np.asarray(cavity.center),
                                                              cavity.radius)  # fmt: skip
            physics = (ScanChecker(cloud, object_mesh, vconfig, density_kg_m3=density) if real
                       else build_physics_scene(pieces, object_mesh, vconfig,
                                                density_kg_m3=density))  # fmt: skip
            it_verdicts = _validate(physics, [d.T_world_object for d in top], aff, taps, opening)
            icp_poses, icp_values = _rank_icp(index, cands, examples[aff], tensor, args.k,
                                              icp_config, rng)  # fmt: skip
            icp_verdicts = _validate(physics, icp_poses, aff, taps, opening)
            row = {
                "scene": label,
                "affordance": aff,
                "n_candidates": len(cands),
                "n_it_above_threshold": sum(d.score >= 0.5 for d in result.detections),
                "it_scores": [d.score for d in top],
                "icp_scores": icp_values,
                "it_precision": _precision(it_verdicts),
                "icp_precision": _precision(icp_verdicts),
                "it_verdicts": [v["verdict"] for v in it_verdicts],
                "icp_verdicts": [v["verdict"] for v in icp_verdicts],
                "it_reasons": [v["reason"] for v in it_verdicts],
                "icp_reasons": [v["reason"] for v in icp_verdicts],
                "time_s": time.perf_counter() - t0,
            }
            rows.append(row)
            print(f"{label:16s} {aff:12s} iT {row['it_precision']} ICP {row['icp_precision']} "
                  f"({row['time_s']:.0f} s)", flush=True)  # fmt: skip

    summary = _summarise(rows)
    doc = {
        "config": {
            **vars(args),
            "out": str(args.out),
            "validation": "ValidationConfig()",
            "icp": "IcpConfig(max_points=1500)",
        },
        "rows": rows,
        "summary": summary,
        "time_s": time.perf_counter() - t_start,
    }
    args.out.mkdir(parents=True, exist_ok=True)
    with atomic_open(args.out / "physics_precision.json") as fh:
        fh.write(json.dumps(doc, indent=1).encode("utf-8"))
    print("\nprecision@k of physically valid placements (stable / validated)")
    print(f"{'kind':8s} {'iT':>8s} {'ICP':>8s} {'n':>5s}")
    for kind, s in summary.items():
        print(f"{kind:8s} {s['it']:8.3f} {s['icp']:8.3f} {s['n_it']:5d}")
    print(json.dumps({"summary": summary, "time_s": doc["time_s"]}))


def _summarise(rows: list[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    out: dict[str, dict[str, Any]] = {}
    for kind in ("Place", "Hang", "Fill", "all"):
        sel = [r for r in rows if kind == "all" or r["affordance"].startswith(kind + "-")]
        it = [v for r in sel for v in r["it_verdicts"]]
        icp = [v for r in sel for v in r["icp_verdicts"]]
        if not sel:
            continue
        out[kind] = {
            "it": sum(v == "stable" for v in it) / max(len(it), 1),
            "icp": sum(v == "stable" for v in icp) / max(len(icp), 1),
            "n_it": len(it),
            "n_icp": len(icp),
        }
    return out


if __name__ == "__main__":
    main()
