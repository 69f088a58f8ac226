"""MuJoCo models for pose validation: static convex scene pieces plus one free query object.

MuJoCo collides a mesh geom as the convex hull of its vertices, so everything here is convex
pieces: the scene arrives as named convex pieces (the procedural scenes of
:mod:`afford_sim.scenes.rooms.generate` are built that way; see :func:`scene_pieces`), and a concave
query object is split with CoACD (:func:`object_convex_pieces`, cached by content hash). The
object's mass and inertia come from its own closed mesh (density x volume), not from the
overlapping hulls. Scene geoms keep their piece names; object geoms are ``"object/<k>"``.

The free body's frame is the object frame, so the body pose *is* ``T_world_object``. mujoco,
trimesh and coacd are imported inside functions only.
"""

from __future__ import annotations

import hashlib
import logging
from collections.abc import Collection, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from afford_sim._checks import check_points
from afford_sim._typing import Array, Points3, Pose
from afford_sim.errors import ConfigError, DependencyNotInstalled, ShapeError, SimulationError
from afford_sim.geometry.mesh import TriangleMesh
from afford_sim.geometry.rotations import matrix_to_quat, quat_to_matrix
from afford_sim.validation.config import ValidationConfig
from afford_sim.validation.support import SceneHulls

if TYPE_CHECKING:
    from afford_sim.scenes.rooms.generate import Scene

__all__ = [
    "OBJECT_PREFIX",
    "PhysicsScene",
    "build_mjcf",
    "build_physics_scene",
    "mass_properties",
    "object_convex_pieces",
    "scene_pieces",
]

log = logging.getLogger(__name__)

OBJECT_PREFIX = "object/"
"""Name prefix of the query object's geoms."""

_COACD_SETTINGS: dict[str, int] = {"resolution": 1000, "mcts_iterations": 60, "mcts_nodes": 10}
"""CoACD search settings: about 2.5x faster than its defaults (a mug: 2.6 s, 20 pieces) for the
same number of pieces."""
_CACHE_VERSION = b"afford_sim.coacd/2 resolution=1000 mcts_iterations=60 mcts_nodes=10 seed=0"
"""Salt of the decomposition cache key; change it with ``_COACD_SETTINGS``."""


def scene_pieces(scene: Scene) -> dict[str, Points3]:
    """Named convex pieces of a procedural scene, named like its MJCF geoms.

    Parameters
    ----------
    scene : afford_sim.scenes.rooms.generate.Scene
        A generated scene.

    Returns
    -------
    pieces : dict of str to (n, 3) float64
        ``"<part>/<k>"`` -> vertices of the piece in the world frame, metres.
    """
    return {f"{part.name}/{k}": np.asarray(piece, dtype=np.float64)
            for part in scene.parts for k, piece in enumerate(part.pieces)}  # fmt: skip


def mass_properties(mesh: TriangleMesh, density_kg_m3: float) -> tuple[float, Array, Array]:
    """Mass, centre of mass and inertia of a closed mesh of uniform density.

    Parameters
    ----------
    mesh : TriangleMesh
        A closed, outward-oriented mesh in the object frame, metres.
    density_kg_m3 : float
        Density, kg/m^3.

    Returns
    -------
    mass_kg : float
        Mass, kilograms.
    com_object : (3,) float64
        Centre of mass in the object frame, metres.
    inertia : (3, 3) float64
        Inertia tensor about the centre of mass, object axes, kg m^2.

    Raises
    ------
    ShapeError
        If the mesh encloses no positive volume (open, flat or inside out).
    """
    import trimesh

    volume = _signed_volume(mesh) if len(mesh.faces) else 0.0
    extent = float(np.ptp(mesh.vertices, axis=0).max()) if len(mesh.vertices) else 0.0
    if not np.isfinite(volume) or volume <= 0.0 or volume < (extent * 1e-3) ** 3:
        raise ShapeError(
            f"object_mesh: expected a closed mesh enclosing a positive volume, found volume "
            f"{volume:.3g} m^3 over a {extent:.3g} m extent; pass a watertight mesh with "
            "outward (counter-clockwise) faces",
            name="object_mesh",
        )
    tm = trimesh.Trimesh(mesh.vertices, mesh.faces, process=False)
    tm.density = density_kg_m3
    return float(tm.mass), np.asarray(tm.center_mass), np.asarray(tm.moment_inertia)


def _hull_volume(points: Points3) -> float:
    from scipy.spatial import ConvexHull

    return float(ConvexHull(points).volume)


def _cache_key(mesh: TriangleMesh, threshold: float, preprocess: str = "auto") -> str:
    h = hashlib.sha256(_CACHE_VERSION)
    h.update(np.ascontiguousarray(mesh.vertices, dtype=np.float64).tobytes())
    h.update(np.ascontiguousarray(mesh.faces, dtype=np.int64).tobytes())
    h.update(np.float64(threshold).tobytes())
    if preprocess != "auto":  # keeps the keys of earlier caches valid
        h.update(f"preprocess={preprocess}".encode("ascii"))
    return h.hexdigest()


def default_cache_dir() -> Path:
    """Return the cache of decompositions and reconstructions (``resources.cache_dir``)."""
    from afford_sim.resources import cache_dir

    return cache_dir()


def object_convex_pieces(
    mesh: TriangleMesh,
    config: ValidationConfig | None = None,
    cache_dir: str | Path | None = None,
    *,
    preprocess: str = "auto",
) -> tuple[Points3, ...]:
    """Convex collision pieces of a query object (or of a closed scene mesh).

    A mesh whose volume is at least ``config.convex_volume_ratio`` of its hull's is one piece (its
    vertices); others are decomposed with CoACD, and the result is cached as ``<sha256>.npz``
    (hash of the vertex and face bytes and the threshold) in ``cache_dir``.

    Parameters
    ----------
    mesh : TriangleMesh
        Closed mesh in the object frame, metres.
    config : ValidationConfig, optional
        Supplies ``convex_volume_ratio`` and ``decomposition_threshold``.
    cache_dir : str or Path, optional
        Folder for cached decompositions; ``<tempdir>/afford_sim_coacd`` by default (never the
        package folder).
    preprocess : {"auto", "on", "off"}
        CoACD's manifold remeshing: ``"auto"`` remeshes a mesh it finds non-manifold (on a
        voxel grid, which thickens thin parts by about half a voxel on each side); ``"off"``
        decomposes the mesh as given (for closed meshes built here, such as
        :func:`~afford_sim.validation.reconstruction.solidify`'s).

    Returns
    -------
    pieces : tuple of (n_i, 3) float64
        Vertices of each convex piece in the object frame, metres.

    Raises
    ------
    DependencyNotInstalled
        If a decomposition is needed and ``coacd`` is missing.
    """
    config = config or ValidationConfig()
    vertices = check_points(mesh.vertices, "object_mesh.vertices", min_count=4)
    volume = abs(_signed_volume(mesh))
    if volume >= config.convex_volume_ratio * _hull_volume(vertices):
        return (vertices,)
    folder = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    if preprocess not in ("auto", "on", "off"):
        raise ConfigError(f"preprocess: expected 'auto', 'on' or 'off', found {preprocess!r}")
    path = folder / f"{_cache_key(mesh, config.decomposition_threshold, preprocess)}.npz"
    if path.is_file():
        with np.load(path) as data:
            return tuple(
                data[k] for k in sorted(data.files, key=lambda s: int(s.rsplit("_", 1)[1]))
            )
    try:
        import coacd  # noqa: F401  (runs in a child process; imported here for this message)
    except ImportError as err:
        raise DependencyNotInstalled(
            "a concave object needs a convex decomposition, but coacd is not installed; "
            'run `pip install "coacd>=1.0.14"`'
        ) from err
    from afford_sim.validation._coacd_runner import run_coacd_isolated

    # CoACD aborts the process on some meshes (the library's hat): isolate it, retry on a crash
    pieces = run_coacd_isolated(
        vertices,
        mesh.faces,
        {"threshold": config.decomposition_threshold, "seed": 0, "preprocess_mode": preprocess,
         **_COACD_SETTINGS},
        label=f"mesh with {len(mesh.faces)} faces",
    )
    folder.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp.npz")
    np.savez(tmp, *pieces)  # arr_0, arr_1, ...
    tmp.replace(path)
    log.debug("decomposed %d faces into %d convex pieces -> %s", len(mesh.faces), len(pieces), path)
    return pieces


def _signed_volume(mesh: TriangleMesh) -> float:
    a, b, c = (mesh.vertices[mesh.faces[:, i]] for i in range(3))
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


def _numbers(values: Array) -> str:
    return " ".join(f"{v:.9g}" for v in np.asarray(values, dtype=np.float64).ravel())


def build_mjcf(
    pieces_world: Mapping[str, Points3],
    object_pieces: Sequence[Points3],
    mass_kg: float,
    com_object: Array,
    inertia: Array,
    config: ValidationConfig | None = None,
) -> str:
    """Write the validation model as MJCF.

    Parameters
    ----------
    pieces_world : mapping of str to (n, 3) float64
        Static convex scene pieces by geom name, world frame, metres.
    object_pieces : sequence of (n_i, 3) float64
        Convex pieces of the free object, object frame, metres.
    mass_kg : float
        Object mass, kilograms.
    com_object : (3,) float64
        Centre of mass, object frame, metres.
    inertia : (3, 3) float64
        Inertia about the centre of mass, object axes, kg m^2.
    config : ValidationConfig, optional
        Timestep, cones, no-slip iterations and friction.

    Returns
    -------
    xml : str
        An MJCF document with one body ``"object"`` on a free joint ``"object"``.
    """
    from xml.sax.saxutils import quoteattr

    config = config or ValidationConfig()
    cone = "elliptic" if config.elliptic_cones else "pyramidal"
    i = np.asarray(inertia, dtype=np.float64)
    full = [i[0, 0], i[1, 1], i[2, 2], i[0, 1], i[0, 2], i[1, 2]]
    lines = [
        '<mujoco model="afford_sim_validation">',
        '  <compiler angle="radian"/>',
        f'  <option timestep="{config.timestep_s!r}" cone="{cone}" '
        f'noslip_iterations="{config.noslip_iterations}" gravity="0 0 -9.81"/>',
        f'  <default><geom condim="6" friction="{_numbers(np.array(config.friction))}"/></default>',
        "  <asset>",
    ]
    for name, piece in pieces_world.items():
        lines.append(f'    <mesh name={quoteattr("s:" + name)} vertex="{_numbers(piece)}"/>')
    for k, piece in enumerate(object_pieces):
        lines.append(f'    <mesh name="o:{k}" vertex="{_numbers(piece)}"/>')
    lines += ["  </asset>", "  <worldbody>"]
    for name in pieces_world:
        lines.append(f"    <geom name={quoteattr(name)} type=\"mesh\" "
                     f"mesh={quoteattr('s:' + name)}/>")  # fmt: skip
    lines += [
        '    <body name="object">',
        '      <freejoint name="object"/>',
        f'      <inertial pos="{_numbers(com_object)}" mass="{mass_kg!r}" '
        f'fullinertia="{_numbers(np.array(full))}"/>',
    ]
    for k in range(len(object_pieces)):
        lines.append(f'      <geom name="{OBJECT_PREFIX}{k}" type="mesh" mesh="o:{k}"/>')
    lines += ["    </body>", "  </worldbody>", "</mujoco>", ""]
    return "\n".join(lines)


@dataclass
class PhysicsScene:
    """A compiled validation model and its data (mutable: stepping changes ``data``).

    Attributes
    ----------
    model : mujoco.MjModel
        The compiled model.
    data : mujoco.MjData
        Its simulation state.
    scene_geom_names : tuple of str
        Name of each scene geom, indexed by geom id (object geoms come after them).
    n_scene_geoms : int
        Geoms ``0 .. n_scene_geoms - 1`` are the scene; the rest are the object.
    mass_kg : float
        Object mass, kilograms.
    points_object : (n, 3) float64
        Vertices of the object's collision pieces, object frame, metres.
    pieces_world : mapping of str to (n, 3) float64
        The static scene pieces the model was built from (world frame, metres); support
        inference reads their hulls (:attr:`hulls`).
    surface_geoms : frozenset of int
        Ids of the scene geoms that are scanned surfaces rather than closed solids (a pose
        starting in them is lifted out, see :mod:`afford_sim.validation.protocol`).
    """

    model: Any
    data: Any
    scene_geom_names: tuple[str, ...]
    n_scene_geoms: int
    mass_kg: float
    points_object: Points3
    pieces_world: Mapping[str, Points3] = field(default_factory=dict)
    surface_geoms: frozenset[int] = frozenset()
    _hulls: SceneHulls | None = field(default=None, init=False, repr=False)

    @property
    def com_object(self) -> Array:
        """Centre of mass of the object, object frame (the free body's frame), metres."""
        import mujoco

        body = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, "object")
        return np.asarray(self.model.body_ipos[body], dtype=np.float64)

    @property
    def hulls(self) -> SceneHulls:
        """Face planes of the scene pieces (built on first use)."""
        if self._hulls is None:
            self._hulls = SceneHulls.from_pieces(self.pieces_world)
        return self._hulls

    def with_new_data(self) -> PhysicsScene:
        """Return a view sharing this model (and hulls) with its own fresh ``MjData``.

        Threads may step such views at once: MuJoCo releases the GIL in ``mj_step``, and the
        model is only read while stepping.
        """
        import mujoco

        view = PhysicsScene(self.model, mujoco.MjData(self.model), self.scene_geom_names,
                            self.n_scene_geoms, self.mass_kg, self.points_object,
                            self.pieces_world, self.surface_geoms)  # fmt: skip
        view._hulls = self.hulls
        return view

    def set_pose(self, T_world_object: Pose) -> None:
        """Put the object at ``T_world_object`` at rest and clear the time and warnings."""
        import mujoco

        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[:3] = T_world_object[:3, 3]
        self.data.qpos[3:7] = matrix_to_quat(T_world_object[:3, :3])

    def object_pose(self) -> Pose:
        """Return ``T_world_object`` of the current state, (4, 4) float64."""
        pose = np.eye(4)
        quat = np.asarray(self.data.qpos[3:7], dtype=np.float64)
        norm = float(np.linalg.norm(quat))
        pose[:3, :3] = quat_to_matrix(quat / norm) if norm > 0 else np.full((3, 3), np.nan)
        pose[:3, 3] = self.data.qpos[:3]
        return pose


def build_physics_scene(
    pieces_world: Mapping[str, Points3],
    object_mesh: TriangleMesh,
    config: ValidationConfig | None = None,
    *,
    density_kg_m3: float | None = None,
    cache_dir: str | Path | None = None,
    surface_pieces: Collection[str] = (),
) -> PhysicsScene:
    """Compile the validation model of a scene and a query object.

    Parameters
    ----------
    pieces_world : mapping of str to (n, 3) float64
        Static convex scene pieces by geom name, world frame, metres (at least 4 points each).
    object_mesh : TriangleMesh
        Closed query object in its object frame, metres.
    config : ValidationConfig, optional
        Physics settings.
    density_kg_m3 : float, optional
        Object density; ``config.density_kg_m3`` by default.
    cache_dir : str or Path, optional
        Cache of convex decompositions (see :func:`object_convex_pieces`).
    surface_pieces : collection of str
        Names of pieces that approximate a scanned surface (no trustworthy inside): a pose
        starting in them is lifted out instead of being ``"penetrating"``.

    Returns
    -------
    physics : PhysicsScene
        The compiled model with the object at the origin.

    Raises
    ------
    ShapeError
        If a piece is not an (n >= 4, 3) finite array, or the object has no volume.
    ConfigError
        If the density is not a finite positive number.
    SimulationError
        If MuJoCo cannot compile the model (e.g. a flat piece).
    """
    import mujoco

    config = config or ValidationConfig()
    pieces = {str(n): check_points(p, f"pieces_world[{n!r}]", min_count=4)
              for n, p in pieces_world.items()}  # fmt: skip
    density = config.density_kg_m3 if density_kg_m3 is None else float(density_kg_m3)
    if not (np.isfinite(density) and density > 0):
        raise ConfigError(
            f"density_kg_m3: expected a finite density > 0 kg/m^3, found {density_kg_m3!r}; "
            "water is 1000, ceramic about 2400"
        )
    mass, com, inertia = mass_properties(object_mesh, density)
    object_pieces = object_convex_pieces(object_mesh, config, cache_dir)
    xml = build_mjcf(pieces, object_pieces, mass, com, inertia, config)
    try:
        model = mujoco.MjModel.from_xml_string(xml)
    except ValueError as err:
        raise SimulationError(
            f"MuJoCo could not compile the validation model ({len(pieces)} scene pieces, "
            f"{len(object_pieces)} object pieces): {err}; check that every piece spans a "
            "volume (no flat or repeated-point pieces)"
        ) from err
    data = mujoco.MjData(model)
    points = np.concatenate(object_pieces)
    names = tuple(pieces)
    surface = frozenset(k for k, name in enumerate(names) if name in set(surface_pieces))
    return PhysicsScene(model, data, names, len(pieces), mass, points, pieces, surface)
