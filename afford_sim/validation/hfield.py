"""MuJoCo models that collide a free object with a scan's height-field patch.

One model is compiled per object: the object on a free joint, and a mocap body ``"scan"``
holding the patch as a grid of small height fields (``hfield`` geoms ``"scene/<k>"``, each
``tile_cells`` x ``tile_cells`` cells). MuJoCo makes one contact per penetrating triangular
prism of a height field and keeps at most 50 per geom pair, so one large field under a flat
box loses most of its contacts (the box sinks and tips); tiles of 5 x 5 cells (50 prisms)
never lose one. :meth:`ScanPhysics.load_patch` writes a new patch into the compiled model
(the tiles' elevations and the mocap body's position) for each pose, so a model serves every
pose of its object, one at a time.

Measured in mujoco 4.0.1 (``../shared/docs/stack-notes.md``): elevation written to
``model.hfield_data`` after compiling is used as it is, in ``[0, 1]`` times ``size[2]``, and
sample ``[r, c]`` of an ``nrow x ncol`` field lies at ``x = -size[0] + c dx``,
``y = -size[1] + r dy`` (rows along +y), each cell split along its ``[r, c]``-``[r+1, c+1]``
diagonal. A static geom's position is fixed at compile time; a mocap body's follows
``model.body_pos`` through ``mj_resetData``, which every pose check starts with.
"""

from __future__ import annotations

import functools
import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from afford_sim.errors import AffordSimError, ConfigError, SimulationError
from afford_sim.geometry.mesh import TriangleMesh
from afford_sim.validation.config import ValidationConfig
from afford_sim.validation.mujoco_scene import (
    MEMORY_MB,
    OBJECT_PREFIX,
    PhysicsScene,
    check_memory_mb,
    route_mujoco_warnings,
)
from afford_sim.validation.rigid_body import (
    collision_pieces,
    default_cache_dir,
    mass_properties,
    object_symmetry,
)
from afford_sim.validation.scan_patch import HeightPatch, ScanPatchConfig, patch_samples

MODEL_CACHE = "scan-models"
"""Sub-folder of the collision cache that keeps compiled scan-patch models (``<key>.mjb``, and
``<key>.npy`` the collision pieces' vertices).

A scan-patch model depends on its object alone (the patch is written in per pose), so it is
compiled once per object, configuration and MuJoCo version and reloaded from there: 5-8 ms
instead of 117 ms for the hat's 339 pieces (ad hoc, 2026-12-18; the demo compiles one model
per checked object and thread, 24 on learn3, and its physics stage went from 2.5 to 2.0 s).
The key hashes the object mesh, the density, both configurations, the versions of MuJoCo and
afford_sim and the source of the modules that write the model (this one, ``rigid_body``,
``tight_pieces``), so a change to any of them compiles afresh. An unreadable entry is compiled
again and replaced."""
_KEY_SOURCES = ("hfield.py", "rigid_body.py", "tight_pieces.py")

__all__ = ["SCAN_PART", "ScanPhysics", "build_scan_physics", "object_radius"]

_log = logging.getLogger(__name__)

SCAN_PART = "scene"
"""Part name of the scan's collision geometry (geoms ``"scene/<k>"``), as for mesh scenes."""


def object_radius(mesh: TriangleMesh) -> tuple[np.ndarray, float]:
    """Return the centroid of the object's vertices and their largest distance from it.

    Returns
    -------
    centroid_object : (3,) float64
        Mean of the vertices, object frame, metres.
    radius_m : float
        A bound of the object's extent from ``centroid_object`` under any rotation, metres.
    """
    centroid = mesh.vertices.mean(axis=0)
    return centroid, float(np.linalg.norm(mesh.vertices - centroid, axis=1).max())


def _numbers(values: Any) -> str:
    return " ".join(f"{v:.9g}" for v in np.asarray(values, dtype=np.float64).ravel())


@dataclass
class ScanPhysics:
    """A compiled object-on-a-patch model (mutable: :meth:`load_patch` rewrites it).

    Attributes
    ----------
    physics : PhysicsScene
        The model and data; the tiles are the scene geoms, all of them scan surfaces.
    n_samples : int
        Samples per side of the patches this model takes.
    span_m : float
        Height range of the patches above their floor, metres.
    radius_m : float
        The object's radius about ``centroid_object`` (:func:`object_radius`), metres.
    centroid_object : (3,) float64
        Centroid of the object's vertices, object frame, metres (the patch is centred under it).
    tile_cells : int
        Cells per side of each tile.
    """

    physics: PhysicsScene
    n_samples: int
    span_m: float
    radius_m: float
    centroid_object: np.ndarray
    tile_cells: int

    def load_patch(self, patch: HeightPatch) -> None:
        """Write ``patch`` into the model (its elevations and position).

        Raises
        ------
        ConfigError
            If the patch's size or span differs from this model's.
        """
        import mujoco

        model, tc = self.physics.model, self.tile_cells
        if patch.n != self.n_samples or abs(patch.span_m - self.span_m) > 1e-12:
            raise ConfigError(
                f"load_patch: the model takes {self.n_samples} x {self.n_samples} samples over "
                f"{self.span_m} m, found {patch.n} x {patch.n} over {patch.span_m} m; fit the "
                "patch with this model's n_samples and span_m"
            )
        normal = (patch.heights - patch.floor_z) / self.span_m
        tiles = (self.n_samples - 1) // tc
        for i in range(tiles):
            for j in range(tiles):
                k = i * tiles + j
                adr = int(model.hfield_adr[k])
                block = normal[i * tc:(i + 1) * tc + 1, j * tc:(j + 1) * tc + 1]
                model.hfield_data[adr:adr + block.size] = np.clip(block, 0.0, 1.0).ravel()
        body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "scan")
        model.body_pos[body] = [patch.origin_xy[0], patch.origin_xy[1], patch.floor_z]


def build_scan_physics(
    object_mesh: TriangleMesh,
    config: ValidationConfig | None = None,
    patch_config: ScanPatchConfig | None = None,
    *,
    density_kg_m3: float | None = None,
    cache_dir: str | Path | None = None,
    memory_mb: int = MEMORY_MB,
) -> ScanPhysics:
    """Compile the patch model of one query object.

    Parameters
    ----------
    object_mesh : TriangleMesh
        Closed query object in its object frame, metres.
    config : ValidationConfig, optional
        Physics settings.
    patch_config : ScanPatchConfig, optional
        Patch size, cells and tiles.
    density_kg_m3 : float, optional
        Object density; ``config.density_kg_m3`` by default.
    cache_dir : str or Path, optional
        Cache of convex decompositions and, in its ``scan-models`` folder, of compiled models
        (:data:`MODEL_CACHE`); :func:`~afford_sim.validation.rigid_body.default_cache_dir`
        when not given.
    memory_mb : int
        MuJoCo's arena for contacts and constraints, MiB (:data:`MEMORY_MB`).

    Returns
    -------
    scan_physics : ScanPhysics
        With a flat patch at z = 0 loaded.

    Raises
    ------
    ShapeError
        An object mesh with no volume.
    ConfigError
        A non-positive density.
    SimulationError
        If MuJoCo cannot compile the model.
    """
    import mujoco

    route_mujoco_warnings()
    config = config or ValidationConfig()
    patch_config = patch_config or ScanPatchConfig()
    density = config.density_kg_m3 if density_kg_m3 is None else float(density_kg_m3)
    if not (np.isfinite(density) and density > 0):
        raise ConfigError(
            f"density_kg_m3: expected a finite density > 0 kg/m^3, found {density_kg_m3!r}; "
            "water is 1000, ceramic about 2400"
        )
    centroid, radius = object_radius(object_mesh)
    tc = patch_config.tile_cells
    n = patch_samples(radius, patch_config)
    tiles = (n - 1) // tc
    span = patch_config.depth_below_m + 2.0 * radius + patch_config.clear_above_m
    folder = (Path(cache_dir) if cache_dir is not None else default_cache_dir()) / MODEL_CACHE
    memory_mb = check_memory_mb(memory_mb)
    mass, com, inertia = mass_properties(object_mesh, density)
    key = _model_key(object_mesh, config, patch_config, density, memory_mb)
    cached = _load_model(folder, key)
    if cached is not None:
        model, points = cached
    else:
        model, points = _compile(object_mesh, config, patch_config, (mass, com, inertia),
                                 cache_dir, tiles, span, memory_mb)  # fmt: skip
        _store_model(folder, key, model, points)
    names = tuple(f"{SCAN_PART}/{k}" for k in range(tiles * tiles))
    physics = PhysicsScene(model, mujoco.MjData(model), names, len(names), mass,
                           points, {}, frozenset(range(len(names))),
                           object_symmetry(object_mesh))  # fmt: skip
    return ScanPhysics(physics, n, span, radius, centroid, tc)


def _compile(object_mesh: TriangleMesh, config: ValidationConfig, patch_config: ScanPatchConfig,
             inertial: tuple[float, Any, Any], cache_dir: str | Path | None, tiles: int,
             span: float, memory_mb: int) -> tuple[Any, np.ndarray]:  # fmt: skip
    """Compile the model; return it and the object's collision-piece vertices (object frame).

    ``inertial`` is :func:`~afford_sim.validation.rigid_body.mass_properties`' (mass, centre of
    mass, inertia) of the object.
    """
    import mujoco

    mass, com, inertia = inertial
    pieces = collision_pieces(object_mesh, config, cache_dir)
    tc, cell = patch_config.tile_cells, patch_config.cell_m
    half = 0.5 * tc * cell
    cone = "elliptic" if config.elliptic_cones else "pyramidal"
    i = np.asarray(inertia, dtype=np.float64)
    full = [i[0, 0], i[1, 1], i[2, 2], i[0, 1], i[0, 2], i[1, 2]]
    lines = [
        '<mujoco model="afford_sim_scan_patch">',
        '  <compiler angle="radian"/>',
        f'  <size memory="{int(memory_mb)}M"/>',
        f'  <option timestep="{config.timestep_s!r}" cone="{cone}" '
        f'noslip_iterations="{patch_config.noslip_iterations}" '
        f'impratio="{patch_config.impratio!r}" gravity="0 0 -9.81"/>',
        f'  <default><geom condim="6" friction="{_numbers(config.friction)}"/></default>',
        "  <asset>",
    ]
    for k in range(tiles * tiles):
        lines.append(f'    <hfield name="tile{k}" nrow="{tc + 1}" ncol="{tc + 1}" '
                     f'size="{half!r} {half!r} {span!r} {patch_config.base_m!r}"/>')  # fmt: skip
    for k, piece in enumerate(pieces):
        lines.append(f'    <mesh name="o:{k}" vertex="{_numbers(piece)}"/>')
    lines += ["  </asset>", "  <worldbody>", '    <body name="scan" mocap="true">']
    for a in range(tiles):
        for b in range(tiles):
            pos = ((b + 0.5) * tc * cell, (a + 0.5) * tc * cell, 0.0)
            lines.append(f'      <geom name="{SCAN_PART}/{a * tiles + b}" type="hfield" '
                         f'hfield="tile{a * tiles + b}" pos="{_numbers(pos)}"/>')  # fmt: skip
    lines += [
        "    </body>",
        '    <body name="object">',
        '      <freejoint name="object"/>',
        f'      <inertial pos="{_numbers(com)}" mass="{mass!r}" fullinertia="{_numbers(full)}"/>',
    ]
    for k in range(len(pieces)):
        lines.append(f'      <geom name="{OBJECT_PREFIX}{k}" type="mesh" mesh="o:{k}"/>')
    lines += ["    </body>", "  </worldbody>", "</mujoco>", ""]
    try:
        model = mujoco.MjModel.from_xml_string("\n".join(lines))
    except ValueError as err:
        raise SimulationError(
            f"MuJoCo could not compile the scan-patch model ({tiles * tiles} tiles, "
            f"{len(pieces)} object pieces): {err}; check the object mesh"
        ) from err
    return model, np.concatenate(pieces)


def _model_key(object_mesh: TriangleMesh, config: ValidationConfig,
               patch_config: ScanPatchConfig, density: float, memory_mb: int) -> str:  # fmt: skip
    """Content key of a scan-patch model (see :data:`MODEL_CACHE`)."""
    import hashlib

    import mujoco

    from afford_sim._version import __version__

    h = hashlib.sha256(f"scan-patch/{mujoco.__version__}/{__version__}/".encode())
    h.update(_code_digest())
    h.update(f"{config!r}/{patch_config!r}/{float(density)!r}/{memory_mb}".encode())
    for array, dtype in ((object_mesh.vertices, np.float64), (object_mesh.faces, np.int64)):
        a = np.ascontiguousarray(array, dtype=dtype)
        h.update(repr(a.shape).encode())
        h.update(a.tobytes())
    return h.hexdigest()[:40]


@functools.cache
def _code_digest() -> bytes:
    """Digest of the modules that write a scan-patch model (read once per process)."""
    import hashlib

    h = hashlib.sha256()
    for name in _KEY_SOURCES:
        h.update((Path(__file__).parent / name).read_bytes())
    return h.digest()


def _load_model(folder: Path, key: str) -> tuple[Any, np.ndarray] | None:
    """Return the cached model and piece vertices of ``key``; None if absent or unreadable."""
    import mujoco

    mjb, npy = folder / f"{key}.mjb", folder / f"{key}.npy"
    if not (mjb.is_file() and npy.is_file()):
        return None
    try:  # from the file's path: 5 ms for 4.7 MB, against 20 ms from bytes
        points = np.load(npy, allow_pickle=False)
        model = mujoco.MjModel.from_binary_path(str(mjb))
    except (OSError, ValueError, EOFError) as err:  # a torn or foreign file
        _log.info("scan model cache: %s unreadable (%s); compiling afresh", mjb, err)
        return None
    if points.dtype != np.float64 or points.ndim != 2 or points.shape[1] != 3:
        return None
    return model, points


def _store_model(folder: Path, key: str, model: Any, points: np.ndarray) -> None:
    """Keep a compiled model for :func:`_load_model` (atomically; a failure only logs).

    The vertices go first and the model last: a model file vouches for its vertices (both are
    content-addressed by ``key``, so a pair never mixes two versions).
    """
    import io

    import mujoco

    from afford_sim.io.atomic import atomic_open

    blob = np.zeros(mujoco.mj_sizeModel(model), dtype=np.uint8)
    mujoco.mj_saveModel(model, None, blob)
    buf = io.BytesIO()
    np.save(buf, np.ascontiguousarray(points, dtype=np.float64), allow_pickle=False)
    try:
        folder.mkdir(parents=True, exist_ok=True)
        for path, data in ((folder / f"{key}.npy", buf.getvalue()),
                           (folder / f"{key}.mjb", blob.tobytes())):  # fmt: skip
            with atomic_open(path) as fh:
                fh.write(data)
    except (OSError, AffordSimError) as err:  # a read-only cache: compile every time
        _log.info("scan model cache: cannot write %s (%s)", folder, err)
