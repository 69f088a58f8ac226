"""Engine-neutral rigid-body model of a closed mesh: convex collision pieces and mass properties.

Physics engines collide a mesh geom as the convex hull of its vertices, so a concave query
object (or a closed scene mesh) is split into convex pieces with CoACD
(:func:`object_convex_pieces`), cached as ``<sha256>.npz`` by content hash (``_cache_key``: the
shipped collision cache in ``envs/collision_cache`` is named by it, so its hashing must not
change). The object's mass and inertia come from its own closed mesh (density x volume,
:func:`mass_properties`), not from the overlapping hulls. The MuJoCo model
(:mod:`afford_sim.validation.mujoco_scene`), the height-field one
(:mod:`afford_sim.validation.hfield`) and the PyBullet one
(:mod:`afford_sim.validation.bullet_scene`) are all built from these.

trimesh, scipy and coacd are imported inside functions only.
"""

from __future__ import annotations

import hashlib
import logging
from pathlib import Path

import numpy as np

from afford_sim._checks import check_points
from afford_sim._typing import Array, Points3
from afford_sim.errors import ConfigError, DependencyNotInstalled, ShapeError
from afford_sim.geometry.mesh import TriangleMesh
from afford_sim.validation.config import ValidationConfig

__all__ = ["collision_pieces", "default_cache_dir", "mass_properties", "object_convex_pieces"]

log = logging.getLogger(__name__)

_COACD_SETTINGS: dict[str, int] = {"resolution": 1000, "mcts_iterations": 60, "mcts_nodes": 10}
"""CoACD search settings: about 2.5x faster than its defaults (a mug: 2.6 s, 20 pieces) for the
same number of pieces."""
_CACHE_VERSION = b"afford_sim.coacd/2 resolution=1000 mcts_iterations=60 mcts_nodes=10 seed=0"
"""Salt of the decomposition cache key; change it with ``_COACD_SETTINGS``."""


def _signed_volume(mesh: TriangleMesh) -> float:
    a, b, c = (mesh.vertices[mesh.faces[:, i]] for i in range(3))
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


def _hull_volume(points: Points3) -> float:
    from scipy.spatial import ConvexHull

    return float(ConvexHull(points).volume)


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
    volume = _signed_volume(mesh) if len(mesh.faces) else 0.0
    extent = float(np.ptp(mesh.vertices, axis=0).max()) if len(mesh.vertices) else 0.0
    if not np.isfinite(volume) or volume <= 0.0 or volume < (extent * 1e-3) ** 3:
        raise ShapeError(
            f"object_mesh: expected a closed mesh enclosing a positive volume, found volume "
            f"{volume:.3g} m^3 over a {extent:.3g} m extent; pass a watertight mesh with "
            "outward (counter-clockwise) faces",
            name="object_mesh",
        )
    return _polyhedral_mass(mesh.vertices[mesh.faces], density_kg_m3)


def _polyhedral_mass(triangles: Array, density: float) -> tuple[float, Array, Array]:
    """Mass, centre of mass and inertia about it of a closed triangle surface.

    Eberly's polyhedral mass properties (geometrictools.com, PolyhedralMassProperties.pdf), in
    the arithmetic of ``trimesh.triangles.mass_properties`` (trimesh 4.x/5.x, which the tests
    compare against): the same offset to a local origin, the edge cross products taken before
    the offset, the same sums. Written here so that a physics check does not import trimesh
    (0.7 s per process, a cProfile of the learn3 demo's checks).
    """
    tri = np.asarray(triangles, dtype=np.float64)
    vectors = tri[:, 1:, :] - tri[:, :2, :]
    crosses = np.cross(vectors[:, 0], vectors[:, 1])
    sample = tri[:: len(tri) // 10 + 1].reshape((-1, 3))
    offset = (sample.min(axis=0) + sample.max(axis=0)) / 2.0
    tri = tri - offset
    f1 = tri[:, 0, :] + tri[:, 1, :] + tri[:, 2, :]
    squares = tri[:, 0, :] ** 2 + tri[:, 1, :] ** 2
    f2 = squares + tri[:, 0, :] * tri[:, 1, :] + tri[:, 2, :] * f1
    f3 = (tri[:, 0, :] + tri[:, 1, :]) * squares + tri[:, 2, :] * f2
    g0 = f2 + (tri[:, 0, :] + f1) * tri[:, 0, :]
    g1 = f2 + (tri[:, 1, :] + f1) * tri[:, 1, :]
    g2 = f2 + (tri[:, 2, :] + f1) * tri[:, 2, :]
    integral = np.zeros((10, len(f1)))
    integral[0] = crosses[:, 0] * f1[:, 0]
    integral[1:4] = (crosses * f2).T
    integral[4:7] = (crosses * f3).T
    for i in range(3):
        j = (i + 1) % 3
        integral[i + 7] = crosses[:, i] * (
            tri[:, 0, j] * g0[:, i] + tri[:, 1, j] * g1[:, i] + tri[:, 2, j] * g2[:, i]
        )
    integrated = integral.sum(axis=1) / np.array(
        [6, 24, 24, 24, 60, 60, 60, 120, 120, 120], dtype=np.float64
    )
    volume = integrated[0]
    com = integrated[1:4] / volume
    inertia = np.zeros((3, 3))
    inertia[0, 0] = integrated[5] + integrated[6] - volume * (com[[1, 2]] ** 2).sum()
    inertia[1, 1] = integrated[4] + integrated[6] - volume * (com[[0, 2]] ** 2).sum()
    inertia[2, 2] = integrated[4] + integrated[5] - volume * (com[[0, 1]] ** 2).sum()
    inertia[0, 1] = -(integrated[7] - volume * np.prod(com[[0, 1]]))
    inertia[1, 2] = -(integrated[8] - volume * np.prod(com[[1, 2]]))
    inertia[0, 2] = -(integrated[9] - volume * np.prod(com[[0, 2]]))
    inertia[2, 0] = inertia[0, 2]
    inertia[2, 1] = inertia[1, 2]
    inertia[1, 0] = inertia[0, 1]
    return float(density * volume), com + offset, inertia * density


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


def _read_cached_pieces(path: Path) -> tuple[Points3, ...]:
    """Pieces of a cached decomposition, in the order they were saved (``arr_0, arr_1, ...``)."""
    with np.load(path) as data:
        return tuple(data[k] for k in sorted(data.files, key=lambda s: int(s.rsplit("_", 1)[1])))


def _write_cached_pieces(path: Path, pieces: tuple[Points3, ...]) -> None:
    """Save a decomposition atomically (a temporary file of its own, replaced into place).

    The temporary name is unique per writer: two threads (the threaded physics stage) or
    processes computing the same entry at once each finish with a whole file, the last one
    standing (a shared ``.tmp.npz`` name made the second writer's rename fail).
    """
    from afford_sim.io.atomic import atomic_open

    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_open(path) as fh:
        np.savez(fh, *pieces)  # arr_0, arr_1, ...


def _decompose(
    vertices: Points3, mesh: TriangleMesh, threshold: float, preprocess: str
) -> tuple[Points3, ...]:
    """Run CoACD on the mesh in a child process; raise if coacd is not installed."""
    try:
        import coacd  # noqa: F401  (runs in a child process; imported here for this message)
    except ImportError as err:
        raise DependencyNotInstalled(
            "a concave object needs a convex decomposition, but coacd is not installed; "
            'run `pip install "coacd>=1.0.14"`'
        ) from err
    from afford_sim.validation._coacd_runner import run_coacd_isolated

    # CoACD aborts the process on some meshes (the library's hat): isolate it, retry on a crash
    return run_coacd_isolated(
        vertices,
        mesh.faces,
        {"threshold": threshold, "seed": 0, "preprocess_mode": preprocess, **_COACD_SETTINGS},
        label=f"mesh with {len(mesh.faces)} faces",
    )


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
        return _read_cached_pieces(path)
    pieces = _decompose(vertices, mesh, config.decomposition_threshold, preprocess)
    _write_cached_pieces(path, pieces)
    log.debug("decomposed %d faces into %d convex pieces -> %s", len(mesh.faces), len(pieces), path)
    return pieces


def collision_pieces(
    mesh: TriangleMesh,
    config: ValidationConfig | None = None,
    cache_dir: str | Path | None = None,
    *,
    preprocess: str = "auto",
) -> tuple[Points3, ...]:
    """Convex pieces a query object collides as: CoACD's, refined to an absolute tolerance.

    :func:`object_convex_pieces`, then, when ``config.collision_tolerance_m > 0`` (1 mm by
    default), :func:`~afford_sim.validation.tight_pieces.refine_pieces`: every hull is cut back
    and split until it lies within the tolerance of the mesh, so a handle on a hook or a ring on
    a peg collides like the mesh (issue 11). Both steps are cached by content in ``cache_dir``.

    Parameters
    ----------
    mesh : TriangleMesh
        Closed mesh in the object frame, metres.
    config : ValidationConfig, optional
        Supplies the decomposition settings and ``collision_tolerance_m``.
    cache_dir : str or Path, optional
        Cache folder (:func:`default_cache_dir` by default).
    preprocess : {"auto", "on", "off"}
        CoACD's remeshing, as in :func:`object_convex_pieces` (``"off"`` for the closed
        furniture meshes built here).

    Returns
    -------
    pieces : tuple of (n_i, 3) float64
        Vertices of each convex piece in the object frame, metres.
    """
    config = config or ValidationConfig()
    pieces = object_convex_pieces(mesh, config, cache_dir, preprocess=preprocess)
    if config.collision_tolerance_m <= 0:
        return pieces
    from afford_sim.validation.tight_pieces import tight_pieces_cached

    folder = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    return tight_pieces_cached(mesh, pieces, config.collision_tolerance_m, folder)


_SYMMETRY_SAMPLES = 20_000
"""Surface samples of the symmetry test (:func:`object_symmetry`)."""
_SYMMETRY_TOL_M = 0.001
"""Tolerance of the symmetry test, metres (:func:`~afford_sim.geometry.symmetry.symmetry_axes`)."""
_SYMMETRY_QUERIES = 2000
"""Points turned by the symmetry test."""
_SYMMETRY_CACHE: dict[str, Array] = {}


def object_symmetry(mesh: TriangleMesh, cache_dir: Path | None = None) -> Array:
    """Axes of continuous rotational symmetry of an object mesh (object frame; cached).

    :func:`afford_sim.geometry.symmetry.symmetry_axes` on 20,000 area-weighted surface samples
    (seeded: the same mesh always gives the same axes), about 30 ms once per mesh. A settled
    pose is judged against the predicted one modulo these axes: a nail that rolled 6 deg about
    its shank on a scan's slope lies where it was predicted.

    The axes are kept in memory and in ``cache_dir`` (default :func:`default_cache_dir`, beside
    the decompositions) as ``symmetry-<key>.npy``, keyed by the mesh and the test's settings,
    so a later run skips the test: the learn3 demo's 24 objects took 0.85 s of its checks
    (cProfile). An unreadable cache file is computed again and replaced.

    Returns
    -------
    axes : (k, 3) float64
        k = 0 (no symmetry), 1 (a body of revolution) or 3 (a sphere).
    """
    from afford_sim.geometry.sampling import sample_surface
    from afford_sim.geometry.symmetry import SYMMETRY_ANGLES_DEG, symmetry_axes

    digest = hashlib.sha1(np.ascontiguousarray(mesh.vertices, dtype=np.float64).tobytes())
    digest.update(np.ascontiguousarray(mesh.faces, dtype=np.int64).tobytes())
    settings = (_SYMMETRY_SAMPLES, SYMMETRY_ANGLES_DEG, _SYMMETRY_TOL_M, _SYMMETRY_QUERIES, 0)
    digest.update(repr(settings).encode("ascii"))
    key = digest.hexdigest()
    if key in _SYMMETRY_CACHE:
        return _SYMMETRY_CACHE[key].copy()
    path = (default_cache_dir() if cache_dir is None else Path(cache_dir)) / f"symmetry-{key}.npy"
    axes = None
    if path.is_file():
        try:
            loaded = np.load(path, allow_pickle=False)
            if loaded.ndim == 2 and loaded.shape[1] == 3 and np.isfinite(loaded).all():
                axes = np.asarray(loaded, dtype=np.float64)
        except (OSError, ValueError):
            axes = None
    if axes is None:
        samples = sample_surface(mesh, _SYMMETRY_SAMPLES, np.random.default_rng(0)).points
        axes = symmetry_axes(samples, _SYMMETRY_TOL_M, n_queries=_SYMMETRY_QUERIES)
        try:
            from afford_sim.io.atomic import atomic_open

            path.parent.mkdir(parents=True, exist_ok=True)
            with atomic_open(path) as fh:
                np.save(fh, axes)
        except OSError:  # a read-only cache: the axes still hold for this process
            pass
    _SYMMETRY_CACHE[key] = axes
    return axes.copy()
