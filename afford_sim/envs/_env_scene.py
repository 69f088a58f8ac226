"""Scenes and descriptors of :class:`~afford_sim.envs.what_can_i_do.WhatCanIDoHereEnv`.

The env's data side, kept apart from its RL glue: the agglomerated descriptor of a chosen set of
library affordances (built once per process, it is deterministic), the scene of an episode (a
procedural room drawn from the episode's generator, or a fixed scene read from a file), its
area-sampled observed points and a sampler of its surface inside the crop ball of an ask
(:mod:`afford_sim.envs._local_surface`). Nothing here imports MuJoCo; the convex pieces
a commit needs are computed on first use (:meth:`EnvScene.physics_pieces`).

This module reads files (the descriptor library, a scene folder or mesh), so it imports the
:mod:`afford_sim.io` edge: the env is where files named by ``gymnasium.make`` keyword arguments
come in.
"""

from __future__ import annotations

import functools
import logging
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from afford_sim._typing import Array, Points3
from afford_sim.descriptors.agglomeration import (
    AgglomeratedDescriptor,
    AgglomerationConfig,
    agglomerate,
)
from afford_sim.envs._local_surface import BallSampler, CloudBall
from afford_sim.errors import ConfigError
from afford_sim.geometry.mesh import PointCloud, TriangleMesh, triangle_normals
from afford_sim.geometry.sampling import sample_surface
from afford_sim.kinds import CHECKABLE_KINDS
from afford_sim.scenes.rooms.annotations import SceneAnnotations
from afford_sim.scenes.rooms.generate import (
    ROOM_SIZE_RANGE_M,
    SCENE_KINDS,
    WALL_THICKNESS_M,
    generate_scene,
)

__all__ = [
    "DEFAULT_AFFORDANCES",
    "EnvScene",
    "FixedScene",
    "affordance_object",
    "check_kind",
    "default_library_dir",
    "generated_bounds",
    "generated_env_scene",
    "load_built_descriptor",
    "load_descriptor",
]

log = logging.getLogger(__name__)

DEFAULT_AFFORDANCES: tuple[str, ...] = (
    "Place-bowl", "Place-mug", "Place-book", "Hang-mug", "Fill-cup",
)  # fmt: skip
"""Library affordances of the default env: Place, Hang and Fill, all with a physics check."""

"""Affordance kinds whose commits MuJoCo can check (:data:`afford_sim.kinds.KINDS`)."""

BOUNDS_MARGIN_M = 0.5
"""Margin added around a scene's bounding box for the observation bounds, metres."""


def default_library_dir() -> Path:
    """Return the shipped descriptor library (see :func:`afford_sim.resources.library_dir`)."""
    from afford_sim.resources import library_dir

    return library_dir()


def affordance_object(name: str) -> tuple[str, str]:
    """Split a library name such as ``"Hang-coat-hanger"`` into ``("Hang", "coat-hanger")``.

    Raises
    ------
    ConfigError
        If the name has no ``"<Kind>-<object>"`` form or its kind has no physics check.
    """
    kind, _, obj = str(name).partition("-")
    if not obj or kind not in CHECKABLE_KINDS:
        raise ConfigError(
            f"affordances: expected '<Kind>-<object>' names with Kind one of {CHECKABLE_KINDS} "
            f"(e.g. 'Place-bowl'), found {name!r}; other kinds have no physics check for a commit"
        )
    return kind, obj


@functools.lru_cache(maxsize=8)
def _cached_descriptor(
    library_dir: str, affordances: tuple[str, ...], cell_m: float
) -> AgglomeratedDescriptor:
    from afford_sim.io.project.tensor import read_tensor

    folder = Path(library_dir)
    tensors = []
    for name in affordances:
        path = folder / f"{name}.npz"
        if not path.is_file():
            known = sorted(p.stem for p in folder.glob("*.npz"))
            close = [k for k in known if k.split("-", 1)[-1] == name.split("-", 1)[-1]]
            raise ConfigError(
                f"affordances: {name!r} has no descriptor {path}; expected one of the "
                f"{len(known)} library files (same object: {close or 'none'}); build it with "
                f"`afford-sim build-descriptors --only {name}`"
            )
        tensor = read_tensor(path)
        kind, obj = affordance_object(name)
        if (tensor.affordance, tensor.object_name) != (kind, obj):
            raise ConfigError(
                f"{path}: expected the descriptor of {kind}-{obj}, found "
                f"{tensor.affordance}-{tensor.object_name}; rebuild the library"
            )
        tensors.append(tensor)
    desc = agglomerate(tensors, AgglomerationConfig(cell_m=cell_m))
    log.debug("agglomerated %d affordances into %d cells", len(tensors), desc.n_cells)
    return desc


def load_built_descriptor(
    affordances: Sequence[str], path: str | Path
) -> tuple[AgglomeratedDescriptor, float]:
    """Read a built multi-affordance descriptor and keep ``affordances``, in that order.

    Parameters
    ----------
    affordances : sequence of str
        Library names (``"Place-bowl"``, ...), distinct, all in the descriptor.
    path : str or Path
        An agglomerated or saliency descriptor (``.npz``).

    Returns
    -------
    descriptor : AgglomeratedDescriptor
        Its entries of those affordances
        (:func:`~afford_sim.descriptors.agglomeration.select_affordances`: their scores are
        those of the whole descriptor).
    threshold : float
        The descriptor's own acceptance threshold (``meta["detection_threshold"]``; 0.7 without).

    Raises
    ------
    InputFileError
        A missing or unreadable file.
    ConfigError
        An affordance the descriptor does not hold.
    """
    from afford_sim.descriptors.agglomeration import select_affordances
    from afford_sim.io.project.agglomerated import read_agglomerated
    from afford_sim.pipeline.detect import descriptor_threshold

    names = [affordance_object(str(a)) for a in affordances]
    whole = read_agglomerated(path)
    try:
        part = select_affordances(whole, names)
    except ConfigError as err:
        raise ConfigError(f"descriptor_path {path}: {err}") from err
    return part, descriptor_threshold(whole, str(path))


def load_descriptor(
    affordances: Sequence[str], library_dir: str | Path | None = None, cell_m: float = 0.01
) -> AgglomeratedDescriptor:
    """Agglomerate library affordances into one descriptor, cached per process.

    Parameters
    ----------
    affordances : sequence of str
        Library names (``"Place-bowl"``, ...), distinct; the descriptor's affordance ids follow
        this order.
    library_dir : str or Path, optional
        Folder of ``<name>.npz`` descriptors; :func:`default_library_dir` by default.
    cell_m : float
        Agglomeration cell size, metres.

    Returns
    -------
    descriptor : AgglomeratedDescriptor
        Shared between callers: treat it as read-only.

    Raises
    ------
    ConfigError
        No affordances, duplicates, a kind without physics check, a missing library folder or file.
    """
    names = tuple(str(a) for a in affordances)
    if not names or len(set(names)) != len(names):
        raise ConfigError(
            f"affordances: expected a non-empty list of distinct library names, found {names!r}; "
            f"e.g. {list(DEFAULT_AFFORDANCES)}"
        )
    for name in names:
        affordance_object(name)
    folder = Path(library_dir) if library_dir is not None else default_library_dir()
    if not folder.is_dir():
        raise ConfigError(
            f"library_dir: expected a folder of descriptors (<Affordance>-<object>.npz), found "
            f"no folder at {folder}; pass library_dir= or build it with "
            "`afford-sim build-descriptors`"
        )
    return _cached_descriptor(str(folder.resolve()), names, float(cell_m))


@dataclass(eq=False)
class EnvScene:
    """The scene of one episode.

    Attributes
    ----------
    label : str
        ``"kitchen"``, ``"living"``, ``"office"`` or the scene file's path.
    mesh : TriangleMesh or None
        Scene surface, world frame, metres (None for a point-cloud scan).
    points : (n_points, 3) float64
        Area-sampled surface points, or points drawn from the scan (the observed ones), world
        frame, metres.
    normals : (n_points, 3) float64
        Unit normal of the triangle each point lies on (outward for the generated rooms; the
        winding of a scene file decides it there), world frame.
    sampler : BallSampler or CloudBall
        Samples the surface inside a ball (the cloud an ask is scored on); for a scan, its own
        points inside the ball.
    annotations : SceneAnnotations or None
        Supports, hooks, taps and seats of a generated scene; ``None`` for a scene file.
    pieces_fn : callable
        Returns the static convex pieces (geom name -> (n, 3) world vertices, metres).
    """

    label: str
    mesh: TriangleMesh | None
    points: Points3
    normals: Points3
    sampler: BallSampler | CloudBall
    annotations: SceneAnnotations | None
    pieces_fn: Callable[[], dict[str, Points3]]
    _pieces: dict[str, Points3] | None = field(default=None, repr=False)

    def extent(self) -> tuple[Array, Array]:
        """(3,) low and high corners of the scene's surface, metres."""
        v = self.mesh.vertices if self.mesh is not None else self.points
        return v.min(axis=0), v.max(axis=0)

    def physics_pieces(self) -> dict[str, Points3]:
        """Return the static convex pieces, computed once (CoACD for a mesh file, cached)."""
        if self._pieces is None:
            self._pieces = self.pieces_fn()
        return self._pieces


def _observed_points(
    mesh: TriangleMesh, n_points: int, rng: np.random.Generator
) -> tuple[Points3, Points3]:
    """(n, 3) area samples of ``mesh`` and the (n, 3) unit normals of their triangles."""
    sample = sample_surface(mesh, n_points, rng)
    normals = triangle_normals(mesh.vertices, mesh.faces)[sample.face_index]
    return sample.points, np.asarray(normals, dtype=np.float64)


def generated_bounds() -> tuple[Array, Array]:
    """(3,) low and high corners that hold every generated room, with a margin, metres."""
    t = WALL_THICKNESS_M
    hi = np.array([r[1] for r in ROOM_SIZE_RANGE_M]) + np.array([t, t, 0.0])
    return np.full(3, -t) - BOUNDS_MARGIN_M, hi + BOUNDS_MARGIN_M


def generated_env_scene(kind: str, rng: np.random.Generator, n_points: int) -> EnvScene:
    """Draw a procedural room and its observed points from ``rng``.

    Parameters
    ----------
    kind : str
        One of :data:`~afford_sim.scenes.rooms.generate.SCENE_KINDS`.
    rng : numpy.random.Generator
        Source of the room and of the surface samples.
    n_points : int
        Observed surface samples.

    Returns
    -------
    scene : EnvScene
        The room; its pieces are the room's own convex parts.
    """
    from afford_sim.validation.mujoco_scene import scene_pieces

    room = generate_scene(kind, rng)
    points, normals = _observed_points(room.mesh, n_points, rng)
    return EnvScene(kind, room.mesh, points, normals, BallSampler.from_mesh(room.mesh),
                    room.annotations, lambda: scene_pieces(room))  # fmt: skip


@dataclass(frozen=True, eq=False)
class FixedScene:
    """A scene read from a file once, resampled every episode.

    Attributes
    ----------
    label : str
        The path it came from.
    mesh : TriangleMesh
        Scene surface, world frame, metres.
    pieces_fn : callable
        Returns the static convex pieces (computed on the first commit, then cached).
    cloud : PointCloud or None
        A point-cloud scene (``mesh`` is then ``None``).
    sources : (k, 3) float64 or None
        Tap outlets (Fill sources) of a generated scene folder, world frame, metres.
    sampler : BallSampler
        Samples the surface inside a ball.
    """

    label: str
    mesh: TriangleMesh | None
    pieces_fn: Callable[[], dict[str, Points3]]
    cloud: PointCloud | None = None
    sources: Points3 | None = None
    sampler: BallSampler | CloudBall = field(init=False)

    def __post_init__(self) -> None:
        sampler = (BallSampler.from_mesh(self.mesh) if self.mesh is not None
                   else CloudBall.from_cloud(self._cloud()))  # fmt: skip
        object.__setattr__(self, "sampler", sampler)

    def _cloud(self) -> PointCloud:
        assert self.cloud is not None
        return self.cloud

    def bounds(self) -> tuple[Array, Array]:
        """(3,) low and high corners of the scene with a margin, metres."""
        v = self.mesh.vertices if self.mesh is not None else self._cloud().points
        return v.min(axis=0) - BOUNDS_MARGIN_M, v.max(axis=0) + BOUNDS_MARGIN_M

    def episode(self, rng: np.random.Generator, n_points: int) -> EnvScene:
        """Resample the observed points from ``rng`` (pieces are shared between episodes)."""
        if self.mesh is not None:
            points, normals = _observed_points(self.mesh, n_points, rng)
        else:
            assert isinstance(self.sampler, CloudBall)
            points, normals = self.sampler.observe(n_points, rng)
        return EnvScene(self.label, self.mesh, points, normals, self.sampler, None, self.pieces_fn)


def check_kind(kind: str | None) -> str | None:
    """Return ``kind`` if it is ``None`` or a known room kind, else raise ConfigError."""
    if kind is not None and kind not in SCENE_KINDS:
        raise ConfigError(
            f"kind: expected one of {SCENE_KINDS} or None (drawn per episode), found {kind!r}"
        )
    return kind
