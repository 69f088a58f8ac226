"""One evaluation scene as one resumable job unit (``validation/eval_detection.py --runner``).

A unit builds one scene (a generated room: generated, scanned, labelled; or a labelled real
capture), scores every variant at its test points, drops the top detections in physics, and
returns plain files: ``scores.npz`` (per variant the best score over orientations, (m, A, 1),
and the labels) and ``scene.json`` (name, kind, split, timings, verdicts). Each scene draws its
test points and random baseline from its own stream, seeded by the run seed and the scene's
identity, so a scene's result does not depend on which others run, in what order, or where.
"""

from __future__ import annotations

import io
import json
import struct
import time
import zipfile
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from afford_sim.errors import FileFormatError
from afford_sim.evaluation.config import TruthConfig
from afford_sim.evaluation.detectors import DetectorSet, score_variants, top_k_verdicts

__all__ = ["EvalShared", "SceneResult", "evaluate_scene", "read_labelled_pcd", "scene_result"]


@dataclass(frozen=True)
class EvalShared:
    """What every unit of an evaluation reads (sent once per worker)."""

    detectors: DetectorSet
    variants: tuple[str, ...]
    physics_k: int
    truth: TruthConfig


@dataclass(frozen=True)
class SceneResult:
    """One scene's figures, read back from its unit's files."""

    name: str
    kind: str
    split: str
    n_test_points: int
    labels: dict[str, NDArray[np.bool_]]
    scores: dict[str, NDArray[np.float64]]
    verdicts: dict[str, dict[str, list[str]]]
    row: dict[str, Any]

    @property
    def test_points(self) -> range:
        """Stands in for the test points where only their number is used."""
        return range(self.n_test_points)


def read_labelled_pcd(path: Path) -> tuple[np.ndarray, np.ndarray | None]:
    """Points and ``label`` field of a PCD capture, NaN pixels dropped.

    A small workaround, removable once :func:`afford_sim.io.read_pcd` returns extra fields:
    the reader keeps only ``x y z`` (and refused NaN pixels before the change that drops them),
    so the label field is decoded here from the same header parser and LZF decoder.
    """
    from afford_sim.io.formats._pcd_header import parse_header
    from afford_sim.io.formats.lzf import lzf_decompress

    data = path.read_bytes()
    h = parse_header(data, path)
    if h.data == "binary_compressed":
        size, raw_size = struct.unpack_from("<II", data, h.body_offset)
        raw = lzf_decompress(data[h.body_offset + 8 : h.body_offset + 8 + size], raw_size)
        starts = np.cumsum([0] + [h.points * s * c for s, c in zip(h.sizes, h.counts, strict=True)])
        col = {
            f: np.frombuffer(raw, h.dtype(i), h.points, int(starts[i]))
            for i, f in enumerate(h.fields)
            if h.counts[i] == 1
        }
    elif h.data == "binary":
        dtype = np.dtype([(f"f{i}", h.dtype(i), (c,)) for i, c in enumerate(h.counts)])
        rec = np.frombuffer(data, dtype, h.points, h.body_offset)
        col = {f: rec[f"f{i}"][:, 0] for i, f in enumerate(h.fields)}
    else:
        raise FileFormatError(
            f"{path}: DATA {h.data}: expected a binary or binary_compressed capture with a label "
            "field; convert it with pcl_convert_pcd_ascii_binary",
            path=str(path),
        )
    xyz = np.stack([col[a] for a in "xyz"], axis=1).astype(np.float64)
    ok = np.isfinite(xyz).all(axis=1)
    labels = col["label"][ok].astype(np.int64) if "label" in col else None
    return xyz[ok], labels


def _scene(params: Mapping[str, Any], shared: EvalShared) -> Any:
    from afford_sim.evaluation.scenes import capture_scene, room_scene

    rng = np.random.default_rng([int(x) for x in params["rng"]])
    counts = dict(params["counts"])
    if params["type"] == "room":
        scene = room_scene(str(params["kind"]), int(params["seed"]), str(params["split"]),
                           int(params["views"]), counts, shared.detectors, rng,
                           shared.truth)  # fmt: skip
    else:
        points, labels = read_labelled_pcd(Path(str(params["path"])))
        assert labels is not None
        scene = capture_scene(str(params["name"]), points, labels, counts, shared.detectors, rng,
                              shared.truth)  # fmt: skip
    return scene, rng


def evaluate_scene(params: Mapping[str, Any], shared: EvalShared, group: Any) -> dict[str, bytes]:
    """Build, score and physics-check one scene; return its two files (a job unit's work)."""
    t0 = time.perf_counter()
    scene, rng = _scene(params, shared)
    t1 = time.perf_counter()
    poses: dict[str, np.ndarray] = {}
    scores, dt = score_variants(scene, shared.detectors, list(shared.variants), rng, poses=poses)
    t2 = time.perf_counter()
    verdicts = top_k_verdicts(scene, scores, shared.detectors, shared.physics_k, poses=poses)
    arrays = {f"score/{v}": s.max(axis=2, keepdims=True) for v, s in scores.items()}
    arrays.update({f"label/{n}": lab for n, lab in scene.labels.items()})
    pos = {n: int(lab.sum()) for n, lab in scene.labels.items()}
    row = {"scene": scene.name, "kind": scene.kind, "split": scene.split,
           "n_points": len(scene.cloud), "n_test_points": len(scene.test_points),
           "positives": pos, "build_s": t1 - t0, "score_s": t2 - t1,
           "physics_s": time.perf_counter() - t2, "variant_s": dt}  # fmt: skip
    doc = {"row": row, "verdicts": verdicts}
    return {"scores.npz": _npz_bytes(arrays),
            "scene.json": (json.dumps(doc, indent=1) + "\n").encode("utf-8")}  # fmt: skip


def _npz_bytes(arrays: Mapping[str, np.ndarray]) -> bytes:
    """Return an ``.npz`` with fixed entry times, so equal arrays give equal bytes."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as zf:
        for name in sorted(arrays):
            item = io.BytesIO()
            np.save(item, np.ascontiguousarray(arrays[name]), allow_pickle=False)
            zf.writestr(zipfile.ZipInfo(f"{name}.npy", date_time=(1980, 1, 1, 0, 0, 0)),
                        item.getvalue(), compress_type=zipfile.ZIP_DEFLATED)  # fmt: skip
    return buf.getvalue()


def scene_result(scores_npz: bytes, scene_json: bytes) -> SceneResult:
    """Read one unit's files back (files this job wrote itself: no pickles are allowed)."""
    doc = json.loads(scene_json)
    row = doc["row"]
    with np.load(io.BytesIO(scores_npz), allow_pickle=False) as data:
        scores = {k.split("/", 1)[1]: data[k] for k in data.files if k.startswith("score/")}
        labels = {k.split("/", 1)[1]: data[k].astype(bool) for k in data.files
                  if k.startswith("label/")}  # fmt: skip
    return SceneResult(row["scene"], row["kind"], row["split"], int(row["n_test_points"]), labels,
                       scores, doc["verdicts"], row)  # fmt: skip

