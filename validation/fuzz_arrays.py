"""Fuzzing mutations of descriptor archives at the level of their arrays and metadata.

Loads the archive's arrays, applies semantic edits (orientation counts 0, -3 or 1e12, scaled,
zero or reflected rotations, weights outside [0, 1], indices out of range, voxel edges <= 0,
overflowing voxel coordinates, inconsistent cell counts) or structural ones (dtype, shape,
emptiness), edits the JSON ``meta``, and writes the archive back with :func:`fuzz_zip.build_zip`.
"""

from __future__ import annotations

import io
import json
import math
from typing import Any

import numpy as np
from fuzz_bytes import EXTREME_FLOATS, MutationContext, Rng, choice, pos
from fuzz_trees import json_tree
from fuzz_zip import build_zip, member, npy_bytes, zip_field


def _load_arrays(data: bytes) -> dict[str, np.ndarray] | None:
    try:
        with np.load(io.BytesIO(data), allow_pickle=False) as npz:
            return {k: npz[k] for k in npz.files}
    except Exception:
        return None


def _save_arrays(arrays: dict[str, Any]) -> bytes:
    return build_zip([member(f"{k}.npy", npy_bytes(np.asarray(v))) for k, v in arrays.items()])


_KEY_VALUES: dict[str, tuple[Any, ...]] = {
    "n_orientations": (0, -3, 10**12, 2**62, 1.5, math.nan, 8.0, 1),
    "voxel_m": (0.0, -0.005, 1e-300, 1e300, 5e-324),
    "query_diagonal_m": (0.0, -1.0, 1e300, 1e-300),
    "weights": (-0.5, 2.0, 1e300, -1e300),
    "field_index": (-1, 2**62, -(2**63), 10**6),
    "keypoint_ids": (-1, 2**62, 10**9),
    "affordance_ids": (-1, 1, 2, 2**62, -(2**63)),
    "orientations": (-1, 8, 9, 2**62),
    "counts": (-1, 0, 2**62, 10**9),
    "starts": (-1, 1, 2**62),
    "blocked_voxels": (2**62, -(2**62), 2**31),
    "blocked_voxel_counts": (-1, 2**62, 10**6),
}


def _pose_edit(T: np.ndarray, rng: Rng) -> np.ndarray:
    T = np.array(T, dtype=np.float64)
    r = int(rng.integers(6))
    block = T[..., :3, :3]
    if r == 0:
        block *= choice(rng, (2.0, 1e-300, 1e300, -1.0))
    elif r == 1:
        block[...] = 0.0
    elif r == 2:
        block[..., 0, 1] += 0.5  # not orthonormal
    elif r == 3:
        T[..., 3, :] = 1.0
    elif r == 4:
        T[..., 0, 3] = choice(rng, (math.nan, math.inf, 1e300))
    else:
        block[..., 0, :] *= -1.0  # a reflection
    return T


def _array_edit(key: str, value: np.ndarray, rng: Rng) -> Any:
    """One semantic or structural edit of a descriptor array."""
    arr = np.array(value)
    if key in ("T_anchor_object", "R_world_descriptor") and rng.random() < 0.6:
        if key == "R_world_descriptor":
            T = np.eye(4)
            T[:3, :3] = arr if arr.shape == (3, 3) else np.eye(3)
            return _pose_edit(T, rng)[:3, :3]
        return _pose_edit(arr, rng)
    base = key.split("_", 1)[1] if key.startswith(("uniform_", "weighted_")) else key
    if base in _KEY_VALUES and rng.random() < 0.6:
        v = choice(rng, _KEY_VALUES[base])
        if arr.ndim == 0:
            return np.asarray(v)
        out = arr.astype(np.float64 if isinstance(v, float) else object)
        if out.size:
            flat = out.reshape(-1)
            flat[pos(rng, flat.size)] = v
        try:
            return out.astype(arr.dtype) if out.dtype == object else out
        except OverflowError:
            return out.astype(np.float64)
    r = int(rng.integers(9))
    if r == 0:  # extreme value at one position
        out = arr.astype(np.float64) if arr.dtype.kind in "biuf" else arr
        if out.size and out.dtype.kind == "f":
            out.reshape(-1)[pos(rng, out.size)] = choice(rng, EXTREME_FLOATS)
        return out
    if r == 1:
        return arr.astype(choice(rng, (np.float32, np.int64, np.bool_, np.complex128, np.float16,
                                        "<U8", np.uint8)))  # fmt: skip
    if r == 2:
        return arr.T if arr.ndim == 2 else arr.reshape(1, *arr.shape)
    if r == 3:
        return arr[:0] if arr.ndim else np.zeros(0)
    if r == 4:
        return np.concatenate([arr, arr]) if arr.ndim else np.asarray([arr, arr])
    if r == 5:
        return arr.reshape(-1)[:1].reshape(()) if arr.size else np.asarray(0.0)
    if r == 6 and arr.ndim == 2:
        return arr[:, :-1]
    if r == 7:
        return np.asarray([[1.0, 2.0]], dtype=object) if rng.random() < 0.5 else np.asarray("x")
    return arr[: max(0, len(arr) - 1)] if arr.ndim else arr


def _meta_edit(text: str, rng: Rng, ctx: MutationContext) -> str:
    """Edit a descriptor's JSON metadata (semantic keys first, else a generic JSON edit)."""
    try:
        meta = json.loads(text)
    except (ValueError, RecursionError):
        return text
    if isinstance(meta, dict) and rng.random() < 0.6:
        key = choice(rng, ("n_orientations", "format_version", "kind", "names", "descriptor_meta",
                            "layout", "affordance", "object"))  # fmt: skip
        values = {
            "n_orientations": (0, -3, 10**12, 1e12, "8", 8.0, None, True),
            "format_version": (0, 2, "1", 1.0, None, True),
            "kind": ("agglomerated", "single", "multi", None, 1),
            "names": ([], [["a"]], [[1, 2]], [["a", "b", "c"]], "Place", None, [["x", "y"]] * 50),
            "descriptor_meta": (
                [["layout", "joint"]],
                [1, 2],
                "x",
                None,
                {"layout": "joint"},
                {"layout": "bogus"},
                {"layout": None},
            ),
            "layout": ("joint", "bogus", None),
            "affordance": (None, 12, ["Place"], "A" * 10_000),
            "object": (None, 12, {"a": 1}),
        }[key]
        v = choice(rng, values)
        if key == "layout":
            dm = meta.get("descriptor_meta")
            meta["descriptor_meta"] = {**(dm if isinstance(dm, dict) else {}), "layout": v}
        else:
            meta[key] = v
        return json.dumps(meta)
    return json_tree(text.encode("utf-8"), rng, ctx).decode("utf-8", "replace")


def descriptor_arrays(data: bytes, rng: Rng, ctx: MutationContext) -> bytes:
    """Semantic edits of a descriptor archive: counts, poses, weights, indices, voxels, meta."""
    arrays = _load_arrays(data)
    if arrays is None:
        return zip_field(data, rng, ctx)
    out: dict[str, Any] = dict(arrays)
    for _ in range(1 + int(rng.geometric(0.6))):
        if "meta" in out and rng.random() < 0.3:
            out["meta"] = np.asarray(_meta_edit(str(out["meta"]), rng, ctx))
            continue
        if not out:
            break
        key = choice(rng, sorted(out))
        if rng.random() < 0.05:
            del out[key]
            continue
        try:
            out[key] = _array_edit(key, out[key], rng)
        except (ValueError, TypeError, IndexError, OverflowError):  # e.g. text cast to float
            out[key] = np.asarray("x")
    return _save_arrays(out)
