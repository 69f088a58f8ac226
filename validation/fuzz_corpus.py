"""Seed corpora of the reader fuzzer, made fresh by afford_sim's own writers on tiny data.

Every seed is written by the project's writer (``write_ply``, ``write_pcd``, ``write_tensor``,
``write_agglomerated``, ``write_legacy``, ``write_detections`` ...) into a temporary folder and
read back as bytes; a few hand-made seeds add what the writers never produce but the readers
accept (big-endian and extra-property PLY, multi-field PCD, OBJ with texture indices and quads,
uncompressed and bare ``.npy`` NPZ; :mod:`fuzz_handmade`). Zip timestamps are zeroed and
training timings cleared, so the corpus, and thus every mutated case, depends on nothing but the
code.

The descriptors follow the recipes of ``tests/io/test_agglomerated_file.py`` and
``tests/io/test_legacy.py`` (a box and a bowl placed on a table slab), at a smaller size.
"""

from __future__ import annotations

import hashlib
import io
import json
import struct
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from fuzz_handmade import CATALOGUE, OBJ_EXTRAS, PLY_EXTRAS, pcd_multi, ply_big_endian
from fuzz_zip import zero_zip_times

LEGACY_ID = 7
"""Descriptor id of the legacy seed folder."""


@dataclass(frozen=True)
class Seed:
    """One seed input: files by name, the format of each mutable file, the file a reader opens.

    Attributes
    ----------
    name : str
        Short label (shown in reproducers).
    files : dict of str to bytes
        File name (inside the case folder) to content.
    formats : dict of str to str
        Mutator format of each file that may be mutated (``fuzz_mutators.MUTATORS`` keys).
    main : str
        The file passed to the reader; ``""`` means the case folder itself (legacy descriptors).
    """

    name: str
    files: dict[str, bytes]
    formats: dict[str, str]
    main: str = ""


@dataclass
class Corpus:
    """Seeds per corpus key, and fixed support files that CLI cases read beside the mutated one."""

    seeds: dict[str, list[Seed]] = field(default_factory=dict)
    support: dict[str, bytes] = field(default_factory=dict)

    def digest(self) -> str:
        """SHA-256 over every seed and support file (names and bytes), in a fixed order."""
        h = hashlib.sha256()
        for key in sorted(self.seeds):
            for s in self.seeds[key]:
                for name in sorted(s.files):
                    h.update(f"{key}/{s.name}/{name}".encode())
                    h.update(s.files[name])
        for name in sorted(self.support):
            h.update(name.encode())
            h.update(self.support[name])
        return h.hexdigest()


def _one(key: str, name: str, data: bytes, fmt: str, suffix: str) -> Seed:
    fname = f"{key}{suffix}"
    return Seed(name, {fname: data}, {fname: fmt}, fname)


def _clear_timings(meta: dict[str, Any]) -> None:
    for k, v in meta.items():
        if isinstance(v, dict):
            _clear_timings(v)
        elif k.endswith("_time_s"):
            meta[k] = 0.0


# --- geometry ----------------------------------------------------------------------------------


def _geometry() -> tuple[Any, Any, Any]:
    from afford_sim.geometry.mesh import PointCloud, TriangleMesh
    from afford_sim.geometry.primitives import box_mesh

    rng = np.random.default_rng(7)
    points = rng.uniform(-0.5, 0.5, size=(12, 3))
    normals = rng.normal(size=(12, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    tetra = TriangleMesh(
        np.array([[0.0, 0.0, 0.0], [0.1234567891, 0.0, 0.0], [0.0, 0.2345678912, 0.0],
                  [0.0, 0.0, 0.3]]),
        np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]]),
    )  # fmt: skip
    box = box_mesh([-0.05, -0.04, 0.0], [0.05, 0.04, 0.06])
    return PointCloud(points, normals), tetra, box


def _geometry_seeds(d: Path, corpus: Corpus) -> None:
    from afford_sim.geometry.mesh import PointCloud
    from afford_sim.io import write_mesh, write_npz, write_obj, write_pcd, write_ply, write_stl
    from afford_sim.io.formats.lzf import lzf_compress

    cloud, tetra, box = _geometry()
    bare = PointCloud(cloud.points)

    def written(name: str, fn: Any, *args: Any, **kwargs: Any) -> bytes:
        path = d / name
        fn(path, *args, **kwargs)
        return path.read_bytes()

    ply = [
        ("cloud-binary-normals", written("a.ply", write_ply, cloud, binary=True)),
        ("cloud-ascii", written("b.ply", write_ply, bare, binary=False)),
        ("mesh-binary", written("c.ply", write_ply, box, binary=True)),
        ("mesh-ascii", written("d.ply", write_ply, tetra, binary=False)),
        ("mesh-binary-double", written("e.ply", write_ply, tetra, precision="float64")),
        ("mesh-big-endian", ply_big_endian(box)),
        ("ascii-extras", PLY_EXTRAS),
    ]
    corpus.seeds["ply"] = [_one("cloud", n, b, "ply", ".ply") for n, b in ply]
    pcd = [
        ("ascii", written("a.pcd", write_pcd, bare, encoding="ascii")),
        ("binary", written("b.pcd", write_pcd, bare, encoding="binary")),
        ("binary-compressed", written("c.pcd", write_pcd, bare, encoding="binary_compressed")),
        *[(f"multi-{e}", pcd_multi(e, cloud.points)) for e in ("ascii", "binary",
                                                                 "binary_compressed")],
    ]  # fmt: skip
    corpus.seeds["pcd"] = [_one("cloud", n, b, "pcd", ".pcd") for n, b in pcd]
    raw_xyz = np.ascontiguousarray(cloud.points.astype("<f4").T).tobytes()
    text = b"vertex 0.1 0.2 0.3\n" * 40
    corpus.seeds["lzf"] = [
        _one("stream", n, struct.pack("<I", len(r)) + lzf_compress(r), "lzf", ".lzf")
        for n, r in (("floats", raw_xyz), ("text", text), ("empty", b""))
    ]
    obj = [
        ("tetra", written("a.obj", write_obj, tetra)),
        ("box", written("b.obj", write_obj, box)),
        ("extras", OBJ_EXTRAS),
        ("cloud", b"".join(b"v %r %r %r\n" % tuple(p) for p in cloud.points.tolist())),
    ]
    corpus.seeds["obj"] = [_one("mesh", n, b, "obj", ".obj") for n, b in obj]
    stl = [
        ("binary-box", written("a.stl", write_stl, box, binary=True)),
        ("ascii-tetra", written("b.stl", write_stl, tetra, binary=False)),
        ("binary-tetra", written("c.stl", write_stl, tetra, binary=True)),
    ]
    corpus.seeds["stl"] = [_one("mesh", n, b, "stl", ".stl") for n, b in stl]
    plain = io.BytesIO()
    np.savez(plain, cloud=cloud.points)  # stored members (method 0), another array name
    npy = io.BytesIO()
    np.save(npy, cloud.points.astype(np.float32))
    npz = [
        ("normals", zero_zip_times(written("a.npz", write_npz, cloud))),
        ("points", zero_zip_times(written("b.npz", write_npz, bare))),
        ("stored-single", zero_zip_times(plain.getvalue())),
        ("bare-npy", npy.getvalue()),
    ]
    corpus.seeds["npz"] = [_one("cloud", n, b, "npz", ".npz") for n, b in npz]
    mesh_seeds = [s for k in ("ply", "obj", "stl") for s in corpus.seeds[k]
                  if "cloud" not in s.name]  # fmt: skip
    corpus.seeds["mesh"] = [*mesh_seeds, corpus.seeds["npz"][0]]
    write_mesh(d / "slab.ply", _slab())
    corpus.support["slab.ply"] = (d / "slab.ply").read_bytes()
    corpus.support["scene.ply"] = _scene_cloud(d)
    corpus.support["box.ply"] = corpus.seeds["ply"][2].files["cloud.ply"]


def _slab() -> Any:
    """A 1 m x 1 m slab, top face at z = 0: the scene of CLI validate cases."""
    from afford_sim.geometry.primitives import box_mesh

    return box_mesh([-0.5, -0.5, -0.1], [0.5, 0.5, 0.0])


def _scene_cloud(d: Path) -> bytes:
    """A 300-point table-top cloud: the scene of CLI detect cases."""
    from afford_sim.geometry.mesh import PointCloud
    from afford_sim.geometry.primitives import box_mesh
    from afford_sim.geometry.sampling import sample_surface
    from afford_sim.io import write_ply

    rng = np.random.default_rng(3)
    table = sample_surface(box_mesh([-0.3, -0.3, -0.04], [0.3, 0.3, 0.0]), 300, rng)
    write_ply(d / "scene.ply", PointCloud(table.points), binary=True)
    return (d / "scene.ply").read_bytes()


# --- descriptors -------------------------------------------------------------------------------


def _train(query: Any, n_query: int, obj: str, seed: int) -> Any:
    from afford_sim.descriptors.tensor import (
        TensorConfig,
        compute_interaction_tensor,
        place_on_anchor,
    )
    from afford_sim.geometry.primitives import box_mesh
    from afford_sim.geometry.sampling import sample_surface

    rng = np.random.default_rng(seed)
    q = sample_surface(query, n_query, rng).points
    s = sample_surface(box_mesh([-0.3, -0.3, -0.04], [0.3, 0.3, 0.0]), 2_000, rng).points
    a = np.zeros(3)
    tensor = compute_interaction_tensor(
        q, s, place_on_anchor(q, a), a, affordance="Place", object_name=obj,
        config=TensorConfig(n_keypoints=16), rng=rng,
    )  # fmt: skip
    _clear_timings(tensor.meta)
    return tensor


def _descriptor_seeds(d: Path, corpus: Corpus) -> None:
    from afford_sim.descriptors.agglomeration import AgglomerationConfig, agglomerate
    from afford_sim.geometry.primitives import bowl_mesh, box_mesh
    from afford_sim.io.legacy.descriptor import legacy_paths, write_legacy
    from afford_sim.io.project.agglomerated import write_agglomerated
    from afford_sim.io.project.tensor import write_tensor

    tensors = [
        _train(box_mesh([-0.04, -0.03, 0.0], [0.04, 0.03, 0.05]), 500, "box", 2),
        _train(bowl_mesh(), 600, "bowl", 1),
    ]
    corpus.seeds["tensor"] = []
    for t in tensors:
        write_tensor(d / "t.npz", t)
        data = zero_zip_times((d / "t.npz").read_bytes())
        corpus.seeds["tensor"].append(_one("desc", t.object_name, data, "descriptor", ".npz"))
    corpus.support["tensor.npz"] = corpus.seeds["tensor"][0].files["desc.npz"]
    write_tensor(d / "t.npz", _train(box_mesh([-0.02, -0.02, 0.0], [0.02, 0.02, 0.1]), 400,
                                      "post", 4))  # fmt: skip
    corpus.support["other.npz"] = zero_zip_times((d / "t.npz").read_bytes())
    blocks = agglomerate(tensors, AgglomerationConfig(cell_m=0.02))
    joint = agglomerate(tensors, AgglomerationConfig(cell_m=0.02, layout="joint"))
    corpus.seeds["agglomerated"] = []
    for name, desc in (("blocks", blocks), ("joint", joint)):
        write_agglomerated(d / "m.npz", desc)
        data = zero_zip_times((d / "m.npz").read_bytes())
        corpus.seeds["agglomerated"].append(_one("multi", name, data, "descriptor", ".npz"))
    corpus.support["multi.npz"] = corpus.seeds["agglomerated"][0].files["multi.npz"]
    folder = d / "legacy"
    folder.mkdir()
    write_legacy(folder, LEGACY_ID, blocks)
    paths = legacy_paths(folder, LEGACY_ID)
    files = {p.name: p.read_bytes() for p in paths.all()}
    fmt = {p.name: _legacy_format(p.name) for p in paths.all()}
    without = {k: v for k, v in files.items() if k != paths.sidecar.name}
    corpus.seeds["legacy"] = [
        Seed("with-sidecar", files, fmt, ""),
        Seed("authors", without, {k: fmt[k] for k in without}, ""),
    ]


def _legacy_format(name: str) -> str:
    if name.endswith(".json"):
        return "json"
    if name.endswith(".csv"):
        return "csv"
    if name.endswith(".dat"):
        return "text"
    return "table"


# --- JSON and TOML -----------------------------------------------------------------------------


def _pose(x: float, y: float, z: float) -> list[list[float]]:
    T = np.eye(4)
    T[:3, 3] = (x, y, z)
    return T.tolist()


def _json_seeds(d: Path, corpus: Corpus) -> None:
    from afford_sim.descriptors.detection import Detection
    from afford_sim.io.atomic import atomic_open
    from afford_sim.io.project.detections import write_detections
    from afford_sim.io.project.verdicts import SCHEMA
    from afford_sim.pipeline.verify import summarise

    dets = [
        Detection("Place", "brick", np.array([0.0, 0.0, 0.0]), 0, 0.0, 0.93,
                  np.array(_pose(0, 0, 0.002))),
        Detection("Place", "brick", np.array([0.2, 0.1, 0.0]), 3, 2.356194490, 0.71,
                  np.array(_pose(0.2, 0.1, 0.002))),
    ]  # fmt: skip
    meta = {"afford_sim_version": "fuzz", "seed": 0, "units": "m",
            "params": {"threshold": 0.5, "score": "code"}}  # fmt: skip
    write_detections(d / "det.json", dets, meta)
    det = (d / "det.json").read_bytes()
    mesh_det = {"detections": [{"affordance": "Place", "object_mesh": "cube.ply",
                                "density_kg_m3": 700.0, "pose": _pose(0.0, 0.0, 0.002)}],
                "meta": {}}  # fmt: skip
    cube = corpus.seeds["ply"][2].files["cloud.ply"]
    corpus.seeds["detections"] = [
        _one("det", "detect-output", det, "json", ".json"),
        Seed("object-mesh", {"det.json": json.dumps(mesh_det).encode(), "cube.ply": cube},
             {"det.json": "json", "cube.ply": "ply"}, "det.json"),
    ]  # fmt: skip
    verdicts = [{"index": i, "affordance": "Place", "object": "brick", "stable": True,
                 "verdict": "stable", "reason": "place: at rest and held as predicted",
                 "translation_m": 0.002, "rotation_deg": 0.0, "settle_time_s": 0.23,
                 "contacts": ["scene/0"], "max_penetration_m": 0.0, "support": "scene"}
                for i in range(2)]  # fmt: skip
    doc = {"schema": SCHEMA, "complete": True, "engine": "mujoco", "detections": "det.json",
           "scene": "slab.ply", "seed": 0, "n_detections": 2, "verdicts": verdicts,
           "summary": summarise(verdicts), "timings_s": {"scene": 0.0, "total": 0.0}}  # fmt: skip
    with atomic_open(d / "verdicts.json") as fh:  # as afford-sim validate writes it
        fh.write((json.dumps(doc, indent=1, allow_nan=False) + "\n").encode("utf-8"))
    corpus.seeds["verdicts"] = [
        _one("verdicts", "validate-output", (d / "verdicts.json").read_bytes(), "json", ".json")
    ]
    poses = [{"T_scene_object": _pose(0.0, 0.0, 0.003)}, _pose(0.01, 0.0, 0.003),
             {"pose": _pose(0.0, 0.02, 0.003), "note": "x"}]  # fmt: skip
    corpus.seeds["pose"] = [
        _one("pose", f"pose-{i}", json.dumps(p).encode(), "json", ".json")
        for i, p in enumerate(poses)
    ]


def build_corpus() -> Corpus:
    """Write every seed with afford_sim's writers in a temporary folder and collect the bytes."""
    corpus = Corpus()
    with tempfile.TemporaryDirectory(prefix="afford-fuzz-corpus-") as tmp:
        d = Path(tmp)
        _geometry_seeds(d, corpus)
        _descriptor_seeds(d, corpus)
        _json_seeds(d, corpus)
    corpus.seeds["catalogue"] = [
        _one("catalogue", "three-entries", CATALOGUE.encode("utf-8"), "toml", ".toml")
    ]
    return corpus
