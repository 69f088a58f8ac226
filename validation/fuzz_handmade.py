"""Hand-made fuzzing seeds: inputs the readers accept that afford_sim's writers never produce.

A big-endian PLY mesh, an ASCII PLY with colours, an edge element, a quad and ``uint32``
indices, PCD files with extra fields of several types and counts (all three encodings), an OBJ
with texture and normal indices, quads, negative indices and groups, and a three-entry
catalogue. Used by :mod:`fuzz_corpus`.
"""

from __future__ import annotations

import struct
from typing import Any

import numpy as np


def ply_big_endian(mesh: Any) -> bytes:
    v, f = mesh.vertices, mesh.faces
    header = (
        "ply\nformat binary_big_endian 1.0\ncomment hand-made seed\n"
        f"element vertex {len(v)}\nproperty float x\nproperty float y\nproperty float z\n"
        f"element face {len(f)}\nproperty list uchar int vertex_indices\nend_header\n"
    ).encode("ascii")
    records = np.zeros(len(f), dtype=[("n", "u1"), ("v", ">i4", (3,))])
    records["n"], records["v"] = 3, f
    return header + v.astype(">f4").tobytes() + records.tobytes()


PLY_EXTRAS = b"""ply
format ascii 1.0
comment hand-made seed: colours, an edge element, a quad and uint32 indices
obj_info made for the fuzzer
element vertex 5
property double x
property double y
property double z
property uchar red
property uchar green
property uchar blue
element edge 1
property int vertex1
property int vertex2
element face 3
property list uint8 uint32 vertex_indices
end_header
0 0 0 255 0 0
1 0 0 0 255 0
1 1 0 0 0 255
0 1 0 10 10 10
0.5 0.5 1 1 2 3
0 1
4 0 1 2 3
3 0 1 4
3 1 2 4
"""


def pcd_multi(encoding: str, points: np.ndarray) -> bytes:
    """x y z + intensity (U 2) + label (I 4) + normal (F 4 COUNT 3), organised 4 x 3."""
    from afford_sim.io.formats.lzf import lzf_compress

    n = len(points)
    dtype = np.dtype([("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("intensity", "<u2"),
                      ("label", "<i4"), ("normal", "<f4", (3,))])  # fmt: skip
    rec = np.zeros(n, dtype=dtype)
    rec["x"], rec["y"], rec["z"] = points.T
    rec["intensity"] = np.arange(n) * 100
    rec["label"] = np.arange(n) - 3
    rec["normal"] = [0.0, 0.0, 1.0]
    header = (
        "# .PCD v0.7 - hand-made seed\nVERSION 0.7\nFIELDS x y z intensity label normal\n"
        "SIZE 4 4 4 2 4 4\nTYPE F F F U I F\nCOUNT 1 1 1 1 1 3\nWIDTH 4\nHEIGHT 3\n"
        f"VIEWPOINT 0 0 0 1 0 0 0\nPOINTS {n}\nDATA {encoding}\n"
    ).encode("ascii")
    if encoding == "ascii":
        rows = [
            f"{r['x']:.6g} {r['y']:.6g} {r['z']:.6g} {r['intensity']} {r['label']} 0 0 1"
            for r in rec
        ]
        return header + ("\n".join(rows) + "\n").encode("ascii")
    if encoding == "binary":
        return header + rec.tobytes()
    raw = b"".join(np.ascontiguousarray(rec[name]).tobytes() for name in dtype.names)
    stream = lzf_compress(raw)
    return header + struct.pack("<II", len(stream), len(raw)) + stream


OBJ_EXTRAS = b"""# hand-made seed: texture and normal indices, a quad, negative indices, groups
mtllib none.mtl
o thing
v 0 0 0
v 1 0 0
v 1 1 0
v 0 1 0 1.0
v 0.5 0.5 1
vt 0 0
vt 1 0
vn 0 0 1
g top
usemtl red
f 1/1/1 2/2/1 3//1 4
f -5 -4 -1
s off
f 2 3 5
"""


CATALOGUE = """format = 1

[defaults]
n_object_points = 100000
n_scene_points = 300000
clip_scale = 2.0

[[entry]]
name = "Place-bowl"
affordance = "Place"
object = "bowl"
scene = "table_top"
placement = { anchor = "table_top", lift_m = 0.003 }

[[entry]]
name = "Hang-cap"
affordance = "Hang"
object = "cap"
scene = "wall_hook"
note = "crown opening towards the wall, resting on the hook's tip (3.0 mm clear)"
placement = { anchor = "hook", translation_m = [0.04, -0.013, 1.573891034], roll_rad = 1.570796327 }

[[entry]]
name = "Fill-bowl"
affordance = "Fill"
object = "bowl"
scene = "sink_with_tap"
placement = { anchor = "tap_outlet", translation_m = [0.0, -0.02, 0.703] }
"""
"""Three entries of ``descriptors/catalogue.toml`` (one per placement kind and affordance)."""
