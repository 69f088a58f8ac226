"""Physics on real scans: drop a box and a cup on free table-top points, in MuJoCo and PyBullet.

Scenes: the real table-top sensor captures ``../shared/data/real/sensor/learn*.pcd``
(organized Kinect clouds in the camera frame, NaN pixels dropped by the reader, rotated z-up
with :func:`afford_sim.geometry.gravity.estimate_up` and
:func:`~afford_sim.geometry.gravity.rotation_to_z_up`) and ``../shared/data/real/kitchen5.ply``
(an open scan mesh, z-up; 2M seeded surface samples).

Drop points: random scan points of a *free upward surface*: the scan points within the
object's footprint radius (+1 cm) of the point and within 2 cm of its height fit a plane within
``--max-tilt-deg`` (10) of up with at most 3 mm RMS, cover at least 90 % of the 1 cm cells of
the footprint disc, and at most 3 scan points lie between 1 cm and the object's height + 2 cm
above that plane (free space above). The object is posed with its base on the plane at the
point (a random yaw), as a detector would predict it, and checked with
:class:`afford_sim.validation.scan_check.ScanChecker` (a height-field patch of the scan around
the pose; default :class:`~afford_sim.validation.ValidationConfig` and
:class:`~afford_sim.validation.scan_patch.ScanPatchConfig`) in both engines on the same poses.

Prints per scene and object: the stable fraction in each engine, their agreement, the mean
release lift and the failure reasons; writes ``validation/results/scan_physics.json``.

Usage::

    python validation/scan_physics.py [--drops 30] [--seed 0] [--jobs 2] [--scenes learn3 ...]
"""

from __future__ import annotations

import argparse
import collections
import json
import multiprocessing
import time
from pathlib import Path
from typing import Any

import numpy as np

from afford_sim.geometry.mesh import TriangleMesh
from afford_sim.geometry.primitives import box_mesh

REAL = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "real"
RESULTS = Path(__file__).resolve().parent / "results" / "scan_physics.json"
SCENES = ("learn3", "learn20", "learn28", "learn36", "kitchen5")
OBJECTS = ("box", "cup")
ENGINES = ("mujoco", "bullet")


def object_mesh(name: str) -> TriangleMesh:
    """The box (8 x 8 x 10 cm, 500 kg/m^3) or the library cup (8 cm across, 9.5 cm tall)."""
    if name == "box":
        return box_mesh([-0.04, -0.04, 0.0], [0.04, 0.04, 0.1])
    from afford_sim.scenes import build_object

    return build_object(name)


def object_density(name: str) -> float | None:
    """Catalogue density of a library object (None: the config's default)."""
    if name == "box":
        return None
    from afford_sim.scenes import object_spec

    return object_spec(name).density_kg_m3


def load_scene(name: str, seed: int) -> np.ndarray:
    """Scan points of a scene, world frame z up, metres."""
    from afford_sim.io import read_geometry

    if name == "kitchen5":
        from afford_sim.geometry.sampling import sample_surface

        mesh = read_geometry(REAL / "kitchen5.ply")
        assert isinstance(mesh, TriangleMesh)
        return sample_surface(mesh, 2_000_000, np.random.default_rng(seed)).points
    from afford_sim.geometry.gravity import estimate_up, rotation_to_z_up

    points = read_geometry(REAL / "sensor" / f"{name}.pcd").points
    up = estimate_up(points, rng=np.random.default_rng(seed)).up
    return points @ rotation_to_z_up(up)[:3, :3].T


def free_surface(points: np.ndarray, tree: Any, p: np.ndarray, radius: float, height: float,
                 max_tilt_deg: float = 10.0) -> float | None:  # fmt: skip
    """Height of the free upward plane under a footprint at ``p``, or None (module docstring).

    ``points`` (n, 3) scan points (world, z up, m); ``tree`` a cKDTree of their xy; ``p`` (3,)
    the footprint's centre and the height near which the surface is looked for (m); ``radius``
    and ``height`` the object's footprint radius and height (m).
    """
    nb = points[tree.query_ball_point(p[:2], radius + 0.01)]
    near = nb[np.abs(nb[:, 2] - p[2]) < 0.02]
    if len(near) < 50:
        return None
    c = near.mean(axis=0)
    _, s, vt = np.linalg.svd(near - c, full_matrices=False)
    normal = vt[2] if vt[2, 2] > 0 else -vt[2]
    if normal[2] < np.cos(np.radians(max_tilt_deg)) or s[2] / np.sqrt(len(near)) > 0.003:
        return None
    z_plane = c[2] - (normal[:2] @ (p[:2] - c[:2])) / normal[2]
    d = nb[:, :2] - p[:2]
    rel = nb[:, 2] - (c[2] - (d + p[:2] - c[:2]) @ normal[:2] / normal[2])
    cells = {tuple(x) for x in np.floor(d[np.abs(rel) < 0.01] / 0.01).astype(int)}
    k = np.floor(np.arange(-radius, radius, 0.01) / 0.01).astype(int)
    disc = [(i, j) for i in k for j in k
            if (i + 0.5) ** 2 + (j + 0.5) ** 2 <= (radius / 0.01) ** 2]  # fmt: skip
    if sum(cell in cells for cell in disc) < 0.9 * len(disc):
        return None
    if np.count_nonzero((rel > 0.01) & (rel < height + 0.02)) > 3:
        return None
    return float(z_plane)


def drop_poses(points: np.ndarray, mesh: TriangleMesh, n: int, rng: np.random.Generator,
               max_tilt_deg: float = 10.0, tries: int = 20_000) -> list[np.ndarray]:  # fmt: skip
    """Poses of ``mesh`` on random free upward surface points (see the module docstring)."""
    from scipy.spatial import cKDTree

    from afford_sim.geometry.rotations import yaw_matrix
    from afford_sim.geometry.transforms import make_pose

    v = mesh.vertices
    centre_xy = 0.5 * (v[:, :2].min(axis=0) + v[:, :2].max(axis=0))
    radius = float(np.linalg.norm(v[:, :2] - centre_xy, axis=1).max())
    height = float(np.ptp(v[:, 2]))
    tree = cKDTree(points[:, :2])
    poses: list[np.ndarray] = []
    for _ in range(tries):
        if len(poses) >= n:
            break
        p = points[rng.integers(len(points))]
        z_plane = free_surface(points, tree, p, radius, height, max_tilt_deg)
        if z_plane is None:
            continue
        T = make_pose(yaw_matrix(rng.uniform(0.0, 2.0 * np.pi)), np.r_[p[:2], z_plane])
        T[:2, 3] -= T[:2, :2] @ centre_xy  # footprint centre on the point
        poses.append(T)
    return poses


def run_job(job: tuple[str, str, int, int]) -> dict[str, Any]:
    """Drop one object on one scene in both engines; the verdict dicts and timings."""
    from afford_sim.validation.scan_check import ScanChecker

    scene, obj, n, seed = job
    t0 = time.perf_counter()
    points = load_scene(scene, seed)
    t_load = time.perf_counter() - t0
    mesh = object_mesh(obj)
    rng = np.random.default_rng([seed, SCENES.index(scene), OBJECTS.index(obj)])
    poses = drop_poses(points, mesh, n, rng)
    out: dict[str, Any] = {"scene": scene, "object": obj, "n": len(poses), "n_points": len(points),
                           "load_s": round(t_load, 2), "verdicts": {}, "check_s": {}}  # fmt: skip
    for engine in ENGINES:
        t0 = time.perf_counter()
        with ScanChecker(points, mesh, engine=engine, density_kg_m3=object_density(obj)) as ch:
            t_patch = 0.0
            for T in poses[:3]:
                t1 = time.perf_counter()
                ch.patch_for(T)
                t_patch += time.perf_counter() - t1
            out.setdefault("patch_s", round(t_patch / max(1, min(3, len(poses))), 4))
            out["verdicts"][engine] = [ch.check(T, "Place").to_dict() for T in poses]
        out["check_s"][engine] = round((time.perf_counter() - t0) / max(1, len(poses)), 3)
    return out


def figures(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Stable fractions, agreement and failure reasons, per row and over all rows."""
    table = []
    totals = collections.Counter()
    for r in rows:
        mj, bt = r["verdicts"]["mujoco"], r["verdicts"]["bullet"]
        n = len(mj)
        stable = {e: sum(v["stable"] for v in r["verdicts"][e]) for e in ENGINES}
        agree = sum(a["verdict"] == b["verdict"] for a, b in zip(mj, bt, strict=True))
        reasons = collections.Counter(
            f"{e}: {v['reason'].split(' (')[0][:70]}" for e in ENGINES for v in r["verdicts"][e]
            if not v["stable"]
        )  # fmt: skip
        lifts = [v["release_lift_m"] or 0.0 for v in mj]
        table.append({"scene": r["scene"], "object": r["object"], "n": n,
                      "stable_mujoco": stable["mujoco"], "stable_bullet": stable["bullet"],
                      "agree": agree,
                      "mean_lift_mm": round(1e3 * float(np.mean(lifts)), 2) if n else 0.0,
                      "patch_s": r.get("patch_s"), "check_s": r["check_s"],
                      "reasons": dict(reasons.most_common(6))})  # fmt: skip
        totals.update(n=n, stable_mujoco=stable["mujoco"], stable_bullet=stable["bullet"],
                      agree=agree)  # fmt: skip
    n = max(1, totals["n"])
    return {"rows": table, "n": totals["n"],
            "stable_fraction_mujoco": totals["stable_mujoco"] / n,
            "stable_fraction_bullet": totals["stable_bullet"] / n,
            "agreement": totals["agree"] / n}  # fmt: skip


def report(fig: dict[str, Any]) -> str:
    """The figures as a text table."""
    lines = [f"{'scene':<10}{'object':<8}{'n':>4}{'MuJoCo':>9}{'PyBullet':>10}{'agree':>8}"
             f"{'lift mm':>9}{'patch s':>9}  check s (mj/bt)"]  # fmt: skip
    for r in fig["rows"]:
        n = max(1, r["n"])
        lines.append(
            f"{r['scene']:<10}{r['object']:<8}{r['n']:>4}{r['stable_mujoco'] / n:>9.0%}"
            f"{r['stable_bullet'] / n:>10.0%}{r['agree'] / n:>8.0%}{r['mean_lift_mm']:>9.2f}"
            f"{r['patch_s']:>9.3f}  {r['check_s']['mujoco']:.2f}/{r['check_s']['bullet']:.2f}"
        )
        for reason, count in r["reasons"].items():
            lines.append(f"      {count:>3} x {reason}")
    lines.append(f"all: {fig['n']} drops, stable {fig['stable_fraction_mujoco']:.1%} (MuJoCo), "
                 f"{fig['stable_fraction_bullet']:.1%} (PyBullet), agreement "
                 f"{fig['agreement']:.1%}")  # fmt: skip
    return "\n".join(lines)


def main() -> None:
    """Run the drops and print and save the figures."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--drops", type=int, default=30, help="drops per scene and object")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--jobs", type=int, default=2, help="processes")
    parser.add_argument("--scenes", nargs="+", default=list(SCENES), choices=SCENES)
    parser.add_argument("--objects", nargs="+", default=list(OBJECTS), choices=OBJECTS)
    parser.add_argument("-o", "--output", default=str(RESULTS))
    args = parser.parse_args()
    jobs = [(s, o, args.drops, args.seed) for s in args.scenes for o in args.objects]
    t0 = time.perf_counter()
    if args.jobs > 1:
        with multiprocessing.get_context("spawn").Pool(args.jobs) as pool:
            rows = pool.map(run_job, jobs, chunksize=1)
    else:
        rows = [run_job(j) for j in jobs]
    fig = figures(rows)
    print(report(fig))
    print(f"time {time.perf_counter() - t0:.0f} s")
    out = Path(args.output)
    out.parent.mkdir(parents=True, exist_ok=True)
    doc = {"command": "python validation/scan_physics.py " + " ".join(
        f"--{k} {v}" for k, v in (("drops", args.drops), ("seed", args.seed))),
        "figures": fig, "rows": rows}  # fmt: skip
    out.write_text(json.dumps(doc, indent=1) + "\n", encoding="utf-8")


if __name__ == "__main__":
    main()
