"""The built descriptor library: training catalogue entries, reproducibly, and slimming them.

Each catalogue entry (:mod:`afford_sim.descriptors.catalogue`) is trained from its own random
streams, derived from ``(seed, entry name)`` only, so an entry's descriptor never depends on
which other entries are built, in which order, or in how many processes:

==================  ====================================================================
stream              draws
==================  ====================================================================
``object``          the query object's surface sample (``n_object_points``)
``scene``           the scene object's surface sample (``n_scene_points``)
``keypoints``       the keypoint samplers of the interaction tensor
``slim``            which bisector field rows are kept for storage
==================  ====================================================================

Stream ``k`` is ``numpy.random.default_rng([seed, crc32(name), k])`` (:func:`entry_streams`);
:func:`training_clouds` regenerates an entry's exact training clouds from the seed alone.

Storage: a descriptor's whole bisector field is ~170 000 points at the authors' densities (8 MB);
:func:`slim_tensor` keeps every keypoint's own field row and a seeded random subset of the
rest, at most ``FIELD_SUBSAMPLE`` rows, and remaps ``KeypointSet.field_index``. Detection uses
only keypoints, vectors, weights and the free-space voxels, which are kept whole.
"""

from __future__ import annotations

import copy
import hashlib
import time
import zlib
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from afford_sim._typing import Points3
from afford_sim._version import __version__
from afford_sim.descriptors.catalogue import CatalogueEntry
from afford_sim.descriptors.catalogue_placement import entry_pose, scene_source
from afford_sim.descriptors.tensor import (
    FORMAT_VERSION,
    InteractionTensor,
    compute_interaction_tensor,
)
from afford_sim.errors import ConfigError
from afford_sim.geometry.mesh import TriangleMesh
from afford_sim.geometry.sampling import sample_surface

__all__ = [
    "BUILD_VERSION",
    "FIELD_SUBSAMPLE",
    "EntryStreams",
    "entry_streams",
    "is_current",
    "library_key",
    "slim_tensor",
    "train_entry",
    "training_clouds",
]

BUILD_VERSION = 1
"""Version of the build recipe (stream derivation, slimming); part of every library key."""
FIELD_SUBSAMPLE = 8192
"""Most bisector field rows a library descriptor keeps."""


@dataclass(frozen=True)
class EntryStreams:
    """The independent random streams of one entry's build (see the module docstring).

    Attributes
    ----------
    object, scene, keypoints, slim : numpy.random.Generator
        Query sample, scene sample, keypoint samplers, field subsample.
    """

    object: np.random.Generator
    scene: np.random.Generator
    keypoints: np.random.Generator
    slim: np.random.Generator


def entry_streams(seed: int, name: str) -> EntryStreams:
    """Random streams of entry ``name`` for build seed ``seed``.

    Parameters
    ----------
    seed : int
        Build seed, ``>= 0``.
    name : str
        Entry name, e.g. ``"Place-bowl"``.

    Returns
    -------
    streams : EntryStreams
        Fresh generators; stream ``k`` is ``default_rng([seed, crc32(name), k])``.

    Raises
    ------
    ConfigError
        A negative seed.
    """
    if seed < 0:
        raise ConfigError(f"seed: expected an integer >= 0, found {seed}")
    base = [int(seed), zlib.crc32(name.encode("utf-8"))]
    return EntryStreams(*(np.random.default_rng([*base, k]) for k in range(4)))


def _meshes(entry: CatalogueEntry) -> tuple[TriangleMesh, TriangleMesh]:
    from afford_sim.scenes import build_furniture, build_object

    scene_mesh, _ = build_furniture(entry.scene)
    return build_object(entry.object_name), scene_mesh


def _mesh_sha256(mesh: TriangleMesh) -> str:
    h = hashlib.sha256(np.ascontiguousarray(mesh.vertices, dtype="<f8").tobytes())
    h.update(np.ascontiguousarray(mesh.faces, dtype="<i8").tobytes())
    return h.hexdigest()


def training_clouds(entry: CatalogueEntry, seed: int) -> tuple[Points3, Points3]:
    """Regenerate the exact point clouds an entry is trained from.

    Parameters
    ----------
    entry : CatalogueEntry
        The entry.
    seed : int
        Build seed.

    Returns
    -------
    query_points_object : (n_object_points, 3) float64
        Surface sample of the query object, object frame, metres.
    scene_points : (n_scene_points, 3) float64
        Surface sample of the scene object, scene frame, metres.
    """
    object_mesh, scene_mesh = _meshes(entry)
    return _sample(entry, entry_streams(seed, entry.name), object_mesh, scene_mesh)


def _sample(
    entry: CatalogueEntry,
    streams: EntryStreams,
    object_mesh: TriangleMesh,
    scene_mesh: TriangleMesh,
) -> tuple[Points3, Points3]:
    query = sample_surface(object_mesh, entry.n_object_points, streams.object).points
    scene = sample_surface(scene_mesh, entry.n_scene_points, streams.scene).points
    return query, scene


def library_key(entry: CatalogueEntry, seed: int) -> dict[str, Any]:
    """Return what a stored descriptor must match to count as built from ``entry``, ``seed``.

    Parameters
    ----------
    entry : CatalogueEntry
        The entry.
    seed : int
        Build seed.

    Returns
    -------
    key : dict
        ``entry`` (name), ``entry_hash``, ``seed``, ``build_version`` and ``format_version``.
    """
    return {
        "entry": entry.name,
        "entry_hash": entry.content_hash(),
        "seed": int(seed),
        "build_version": BUILD_VERSION,
        "format_version": FORMAT_VERSION,
    }


def is_current(meta: dict[str, Any], entry: CatalogueEntry, seed: int) -> bool:
    """Tell whether a stored descriptor's metadata matches :func:`library_key` of the entry."""
    stored = meta.get("library", {})
    if not isinstance(stored, dict):
        return False
    key = library_key(entry, seed)
    return all(stored.get(k) == v for k, v in key.items())


def slim_tensor(
    tensor: InteractionTensor, max_field_points: int, rng: np.random.Generator
) -> InteractionTensor:
    """Keep at most ``max_field_points`` bisector field rows, every keypoint's among them.

    Parameters
    ----------
    tensor : InteractionTensor
        A trained descriptor.
    max_field_points : int
        Rows to keep (the keypoints' own rows are always kept, even beyond this).
    rng : numpy.random.Generator
        Chooses the other kept rows.

    Returns
    -------
    slim : InteractionTensor
        The same descriptor with a subsampled field (rows in their original order),
        ``field_index`` remapped, and ``meta["library"]`` recording ``field_subsample`` and
        ``field_points_full``.
    """
    k = len(tensor.field_points)
    must = np.unique(np.concatenate([ks.field_index for ks in tensor.keypoints.values()]))
    if k <= max_field_points:
        kept = np.arange(k)
    else:
        rest = np.setdiff1d(np.arange(k), must, assume_unique=True)
        extra = rng.choice(rest, size=max(0, max_field_points - len(must)), replace=False)
        kept = np.sort(np.concatenate([must, extra]))
    keypoints = {
        name: replace(ks, field_index=np.searchsorted(kept, ks.field_index).astype(np.intp))
        for name, ks in tensor.keypoints.items()
    }
    meta = copy.deepcopy(tensor.meta)
    meta.setdefault("library", {}).update(
        {"field_subsample": int(max_field_points), "field_points_full": int(k)}
    )
    return replace(
        tensor,
        field_points=tensor.field_points[kept],
        field_vectors=tensor.field_vectors[kept],
        keypoints=keypoints,
        meta=meta,
    )


def train_entry(
    entry: CatalogueEntry, seed: int, *, field_subsample: int = FIELD_SUBSAMPLE
) -> InteractionTensor:
    """Train one catalogue entry's descriptor for the library.

    Parameters
    ----------
    entry : CatalogueEntry
        The entry.
    seed : int
        Build seed (``>= 0``); with the entry's name it fixes every random draw.
    field_subsample : int
        Most bisector field rows kept (:func:`slim_tensor`).

    Returns
    -------
    tensor : InteractionTensor
        The slimmed descriptor; ``meta`` holds the library key (:func:`library_key`), the
        catalogue entry, source-mesh hashes and timings.

    Raises
    ------
    ConfigError
        The example gives too few bisector points (see
        :func:`~afford_sim.descriptors.tensor.compute_interaction_tensor`).
    """
    t0 = time.perf_counter()
    streams = entry_streams(seed, entry.name)
    object_mesh, scene_mesh = _meshes(entry)
    query, scene = _sample(entry, streams, object_mesh, scene_mesh)
    T_scene_object, anchor = entry_pose(entry)
    full = compute_interaction_tensor(
        query,
        scene,
        T_scene_object,
        anchor,
        affordance=entry.affordance,
        object_name=entry.object_name,
        config=entry.tensor_config(),
        rng=streams.keypoints,
        source=scene_source(entry),
    )
    tensor = slim_tensor(full, field_subsample, streams.slim)
    meta = tensor.meta
    meta["library"].update(library_key(entry, seed))
    meta["catalogue_entry"] = entry.to_dict()
    meta["seed"] = int(seed)
    meta["afford_sim_version"] = __version__
    meta["sources"] = {
        "object": {"name": entry.object_name, "mesh_sha256": _mesh_sha256(object_mesh)},
        "scene": {"name": entry.scene, "mesh_sha256": _mesh_sha256(scene_mesh)},
    }
    meta["placement"] = {
        "kind": entry.placement.kind,
        "anchor": entry.placement.anchor,
        "anchor_requested": [float(x) for x in anchor],
        "T_scene_object": T_scene_object.tolist(),
    }
    meta["params"].update(
        {"n_object_points": entry.n_object_points, "n_scene_points": entry.n_scene_points}
    )
    meta["stats"]["build_time_s"] = time.perf_counter() - t0
    return tensor
