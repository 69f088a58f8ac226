"""MuJoCo models for pose validation: static convex scene pieces plus one free query object.

MuJoCo collides a mesh geom as the convex hull of its vertices, so everything here is convex
pieces: the scene arrives as named convex pieces (the procedural scenes of
:mod:`afford_sim.scenes.rooms.generate` are built that way; see :func:`scene_pieces`), and a concave
query object is split with CoACD and refined until every hull lies within 1 mm of its mesh
(:func:`~afford_sim.validation.rigid_body.collision_pieces`, cached by content hash). The
object's mass and inertia come from its own closed mesh
(:func:`~afford_sim.validation.rigid_body.mass_properties`), not from the overlapping hulls.
Scene geoms keep their piece names; object geoms are ``"object/<k>"``.

The free body's frame is the object frame, so the body pose *is* ``T_world_object``. mujoco is
imported inside functions only.
"""

from __future__ import annotations

import dataclasses
import functools
import logging
import re
from collections.abc import Collection, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from afford_sim._checks import check_points
from afford_sim._typing import Array, Points3, Pose
from afford_sim.errors import ConfigError, SimulationError
from afford_sim.geometry.mesh import TriangleMesh
from afford_sim.geometry.rotations import matrix_to_quat, quat_to_matrix
from afford_sim.validation.config import ValidationConfig
from afford_sim.validation.rigid_body import collision_pieces, mass_properties, object_symmetry
from afford_sim.validation.support import SceneHulls

if TYPE_CHECKING:
    from afford_sim.scenes.rooms.generate import Scene

__all__ = [
    "MAX_MEMORY_MB",
    "MEMORY_MB",
    "OBJECT_PREFIX",
    "PhysicsScene",
    "bigger_arena",
    "build_mjcf",
    "build_physics_scene",
    "check_memory_mb",
    "route_mujoco_warnings",
    "scene_pieces",
]

_MEMORY_RE = re.compile(r'<size memory="\d+M"/>')
MEMORY_MB = 64
"""MuJoCo's arena for contacts and constraints of a validation model, MiB: objects refined to
1 mm have up to a few hundred pieces, and their contacts can outgrow the automatic arena
(13 MB). An object of hundreds of pieces on a rough surface can outgrow 64 MiB too (the hat's
339 pieces made 803 contacts on learn3's scan at full density); a check whose arena overflows
is run again on a model with four times the arena, up to :data:`MAX_MEMORY_MB` (rooms:
:func:`~afford_sim.validation.settle.validate_pose_in`; scans:
:class:`~afford_sim.validation.scan_check.ScanChecker`)."""
MAX_MEMORY_MB = 1024
"""The largest arena a retry asks for, MiB (MuJoCo reserves it per model and thread)."""


def check_memory_mb(memory_mb: object) -> int:
    """Return ``memory_mb`` if it is a whole number of MiB >= 1, else raise ConfigError."""
    if isinstance(memory_mb, bool) or not isinstance(memory_mb, int) or memory_mb < 1:
        raise ConfigError(
            f"memory_mb: expected a whole number of MiB >= 1 for MuJoCo's arena, found "
            f"{memory_mb!r}; leave it at the default ({MEMORY_MB})"
        )
    return memory_mb


def bigger_arena(reason: str, memory_mb: int) -> int | None:
    """Return the arena to check a pose again on, MiB, or None (both check paths' rule).

    A verdict whose ``reason`` says MuJoCo's contact buffers overflowed (``OVERFLOW``: the
    constraints that did not fit were dropped) came from an arena too small for the pose; it
    is checked again on four times ``memory_mb``, up to :data:`MAX_MEMORY_MB`.
    """
    from afford_sim.validation.protocol import OVERFLOW

    if OVERFLOW not in reason or memory_mb >= MAX_MEMORY_MB:
        return None
    return min(4 * memory_mb, MAX_MEMORY_MB)

OBJECT_PREFIX = "object/"
"""Name prefix of the query object's geoms."""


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


def _numbers(values: Array) -> str:
    return " ".join(f"{v:.9g}" for v in np.asarray(values, dtype=np.float64).ravel())


@functools.cache
def route_mujoco_warnings() -> bool:
    """Send MuJoCo's warning messages to ``logging`` instead of stdout and ``MUJOCO_LOG.TXT``.

    MuJoCo's default handler prints each first warning of a kind and appends it to
    ``MUJOCO_LOG.TXT`` in the current folder: a user running ``afford-sim demo`` found the log
    file left where they stood, with arena overflows that the checks had already handled (a
    retry on a bigger arena, or an ``"invalid"`` verdict from the warning counters, which this
    does not change). Installed once per process, and only where nobody has installed a
    handler of their own; the messages go to the ``afford_sim.mujoco`` logger at INFO.

    Returns
    -------
    installed : bool
        Whether this call installed the handler (False: another one was there).
    """
    import mujoco

    if mujoco.get_mju_user_warning() is not None:
        return False
    mujoco.set_mju_user_warning(_log_mujoco_warning)
    return True


def _log_mujoco_warning(message: str) -> None:
    logging.getLogger("afford_sim.mujoco").info("MuJoCo: %s", message.strip())


def build_mjcf(
    pieces_world: Mapping[str, Points3],
    object_pieces: Sequence[Points3],
    mass_kg: float,
    com_object: Array,
    inertia: Array,
    config: ValidationConfig | None = None,
    memory_mb: int = MEMORY_MB,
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
    memory_mb : int
        MuJoCo's arena for contacts and constraints, MiB (:data:`MEMORY_MB`).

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
        # objects refined to 1 mm have up to a few hundred pieces; their contacts with a
        # table can outgrow the automatic arena (13 MB), which MuJoCo reports as a warning
        f'  <size memory="{int(memory_mb)}M"/>',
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
    symmetry_axes : (k, 3) float64
        The object's axes of continuous rotational symmetry, object frame
        (:func:`~afford_sim.validation.rigid_body.object_symmetry`; k = 0, 1 or 3).
    xml : str
        The MJCF the model was compiled from (:func:`build_mjcf`); empty for models written
        otherwise (a scan patch's), which :meth:`with_arena` cannot rebuild.
    memory_mb : int
        The model's arena, MiB.
    """

    model: Any
    data: Any
    scene_geom_names: tuple[str, ...]
    n_scene_geoms: int
    mass_kg: float
    points_object: Points3
    pieces_world: Mapping[str, Points3] = field(default_factory=dict)
    surface_geoms: frozenset[int] = frozenset()
    symmetry_axes: Array = field(default_factory=lambda: np.zeros((0, 3)))
    xml: str = field(default="", repr=False)
    memory_mb: int = MEMORY_MB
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
        """Return a view with its own copy of the model and a fresh ``MjData`` (hulls shared).

        Threads may step such views at once: MuJoCo releases the GIL in ``mj_step``, and a
        check writes its own model's solver options while stepping (the no-slip solver is
        switched off for steps with many contacts, ``ValidationConfig.noslip_max_contacts``).
        """
        import copy

        import mujoco

        model = copy.copy(self.model)  # a deep copy (mj_copyModel)
        view = dataclasses.replace(self, model=model, data=mujoco.MjData(model))
        view._hulls = self.hulls
        return view

    def with_arena(self, memory_mb: int) -> PhysicsScene:
        """Return the same model compiled again with an arena of ``memory_mb`` MiB.

        Raises
        ------
        SimulationError
            If the model was not written by :func:`build_mjcf` (no ``xml`` to rebuild from),
            or MuJoCo cannot compile it.
        """
        import mujoco

        memory_mb = check_memory_mb(memory_mb)
        if not self.xml:
            raise SimulationError(
                "with_arena: this model was not written by build_mjcf (no MJCF kept), so it "
                "cannot be rebuilt with another arena; build it with build_physics_scene"
            )
        xml, n = _MEMORY_RE.subn(f'<size memory="{int(memory_mb)}M"/>', self.xml, count=1)
        if n != 1:
            raise SimulationError("with_arena: the kept MJCF has no <size memory=...> element")
        model = _compile_mjcf(xml, f"with a {memory_mb} MiB arena",
                              "ask for a smaller arena (it is reserved per model and thread)")
        view = dataclasses.replace(self, model=model, data=mujoco.MjData(model), xml=xml,
                                   memory_mb=memory_mb)  # fmt: skip
        view._hulls = self._hulls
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


def _compile_mjcf(xml: str, what: str, remedy: str) -> Any:
    """Compile a validation model; SimulationError naming ``what`` and the ``remedy``."""
    import mujoco

    try:
        return mujoco.MjModel.from_xml_string(xml)
    except ValueError as err:
        raise SimulationError(
            f"MuJoCo could not compile the validation model {what}: {err}; {remedy}"
        ) from err


def build_physics_scene(
    pieces_world: Mapping[str, Points3],
    object_mesh: TriangleMesh,
    config: ValidationConfig | None = None,
    *,
    density_kg_m3: float | None = None,
    cache_dir: str | Path | None = None,
    surface_pieces: Collection[str] = (),
    memory_mb: int = MEMORY_MB,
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
        Cache of convex decompositions (see
        :func:`~afford_sim.validation.rigid_body.collision_pieces`).
    surface_pieces : collection of str
        Names of pieces that approximate a scanned surface (no trustworthy inside): a pose
        starting in them is lifted out instead of being ``"penetrating"``.
    memory_mb : int
        MuJoCo's arena for contacts and constraints, MiB (:data:`MEMORY_MB`; a check whose
        arena overflows is run again on a bigger one, see :data:`MEMORY_MB`).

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

    route_mujoco_warnings()
    memory_mb = check_memory_mb(memory_mb)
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
    object_pieces = collision_pieces(object_mesh, config, cache_dir)
    xml = build_mjcf(pieces, object_pieces, mass, com, inertia, config, memory_mb)
    model = _compile_mjcf(xml, f"({len(pieces)} scene pieces, {len(object_pieces)} object pieces)",
                          "check that every piece spans a volume (no flat or repeated-point "
                          "pieces)")  # fmt: skip
    data = mujoco.MjData(model)
    points = np.concatenate(object_pieces)
    names = tuple(pieces)
    surface = frozenset(k for k, name in enumerate(names) if name in set(surface_pieces))
    return PhysicsScene(model, data, names, len(pieces), mass, points, pieces, surface,
                        object_symmetry(object_mesh), xml, memory_mb)
