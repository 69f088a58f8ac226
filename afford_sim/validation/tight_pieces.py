"""Convex collision pieces that stay within a set distance (1 mm) outside their mesh.

MuJoCo and PyBullet collide a mesh geom as the convex hull of its vertices, so a concave object
is split into convex pieces (CoACD, :func:`~afford_sim.validation.rigid_body.object_convex_pieces`).
CoACD bounds a *relative* concavity, and its hulls of a thin hook or a mug handle stand
millimetres proud of the mesh: a ring hung on a peg with 1 mm clearance starts "penetrating"
and can never be judged (issue 11). :func:`refine_pieces` makes the bound absolute and checks
it:

1. the closed mesh ``M`` is dilated by the tolerance, ``M+ = M (+) B(tol)`` (manifold3d's
   Minkowski sum with a polyhedral ball inscribed in the true one, so the check is stricter
   than ``tol``, never looser);
2. each initial piece is cut back to the mesh, ``P = M ∩ hull(piece)``, and accepted when its
   hull lies inside ``M+`` (``vol(hull(P) - M+) = 0``): every point of the hull is then within
   ``tol`` of the mesh;
3. a piece that sticks out is bisected through its centroid across its longest principal axis,
   and both halves are checked again (a curved tube's sagitta falls 4x per level);
4. neighbouring accepted pieces are merged back while the hull of the pair still passes, which
   undoes the bisections that did not help (a mug: 200 pieces -> 46).

When a piece still sticks out at ``min_piece_m`` or the ``max_pieces`` budget (a step such as a
book's pages recessed 3.5 mm behind its covers needs a cut exactly at the step, which bisection
through centroids does not find), refinement gives up and the initial pieces are returned with
the reason (:attr:`TightPieces.within_tolerance` is False). Of the 68 library objects, the
shipped cache records which (``envs/collision_cache/index.json``). :func:`measure_excess_m`
gives an independent, sampled measure of how far a set of hulls reaches outside a mesh.

manifold3d and scipy are imported inside functions only.
"""

from __future__ import annotations

import hashlib
import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from afford_sim._typing import Points3
from afford_sim.errors import ConfigError
from afford_sim.geometry.mesh import TriangleMesh

__all__ = [
    "TightPieces",
    "measure_excess_m",
    "refine_into_cache",
    "refine_pieces",
    "tight_pieces_cached",
]

log = logging.getLogger(__name__)

_VERSION = b"afford_sim.tight_pieces/3 bisect-longest merge ball=12 budget=2048 give-up=initial"
"""Salt of the cache key; change it with the algorithm."""
_BALL_SEGMENTS = 12
"""Circular segments of the polyhedral ball of the dilation: its inscribed radius is 0.92 of the
tolerance, so an accepted hull lies within 0.92-1.0 tol of the mesh (16 segments: 0.95, at twice
the cost of the dilation)."""
_EMPTY_M3 = 1e-12
"""A hull sticks out of ``M+`` when the difference holds more than this volume, m^3."""


@dataclass(frozen=True)
class TightPieces:
    """Convex pieces refined to a tolerance.

    Attributes
    ----------
    pieces : tuple of (n_i, 3) float64
        Hull vertices of each piece, the mesh's frame, metres.
    tolerance_m : float
        The bound asked for: every hull point within this of the mesh, metres.
    within_tolerance : bool
        Whether every piece passed the check. False when a piece hit ``min_piece_m`` or the
        piece budget, or the mesh was not a closed manifold: ``pieces`` are then the initial
        ones.
    n_initial : int
        Pieces before refinement.
    reason : str
        Why the bound does not hold; empty when it does.
    """

    pieces: tuple[Points3, ...]
    tolerance_m: float
    within_tolerance: bool
    n_initial: int
    reason: str = ""


def _vertices(solid) -> Points3:  # type: ignore[no-untyped-def]
    return np.asarray(solid.to_mesh().vert_properties[:, :3], dtype=np.float64)


def refine_pieces(
    mesh: TriangleMesh,
    pieces: tuple[Points3, ...] | list[Points3],
    tolerance_m: float = 0.001,
    *,
    max_pieces: int = 2048,
    min_piece_m: float = 0.002,
) -> TightPieces:
    """Refine convex pieces of a closed mesh until each hull is within ``tolerance_m`` of it.

    Parameters
    ----------
    mesh : TriangleMesh
        Closed, outward-oriented mesh, its own frame, metres.
    pieces : sequence of (n_i, 3) float64
        Initial convex pieces (hull vertices) covering the mesh, e.g. CoACD's, metres.
    tolerance_m : float
        Largest distance a hull point may lie outside the mesh, metres (> 0).
    max_pieces : int
        Piece budget during refinement.
    min_piece_m : float
        Pieces whose largest extent is below this are not split further, metres.

    Returns
    -------
    tight : TightPieces
        The refined pieces and whether the bound holds.

    Raises
    ------
    ConfigError
        A non-positive tolerance or budget.
    """
    if not tolerance_m > 0:
        raise ConfigError(f"tolerance_m: expected > 0 metres, found {tolerance_m}")
    if max_pieces < 1:
        raise ConfigError(f"max_pieces: expected >= 1, found {max_pieces}")
    import manifold3d as m3

    from afford_sim.errors import ShapeError
    from afford_sim.scenes.modelling.overlap import to_solid

    initial = tuple(np.asarray(p, dtype=np.float64).reshape(-1, 3) for p in pieces)
    try:
        solid = to_solid(mesh)  # both manifold3d 3.x (a status) and 4.x (an exception)
    except ShapeError as err:
        reason = f"the mesh is not a closed manifold ({err}); pieces left unrefined"
        log.warning("tight pieces: %s", reason)
        return TightPieces(initial, tolerance_m, False, len(initial), reason)
    dilated = solid.minkowski_sum(m3.Manifold.sphere(tolerance_m, _BALL_SEGMENTS))

    def sticks_out(hull) -> bool:  # type: ignore[no-untyped-def]
        return bool((hull - dilated).volume() > _EMPTY_M3)

    todo = []
    for p in initial:
        if len(p) >= 4:
            part = solid ^ m3.Manifold.hull_points(p)
            if not part.is_empty():
                todo.append(part)
    accepted: list[Points3] = []
    failed = 0
    while todo:
        part = todo.pop()
        if part.is_empty() or part.volume() <= _EMPTY_M3:
            continue
        hull = part.hull()
        pts = _vertices(part)
        if not sticks_out(hull):
            accepted.append(_vertices(hull))
            continue
        if np.ptp(pts, axis=0).max() < min_piece_m or len(accepted) + len(todo) + 2 > max_pieces:
            accepted.append(_vertices(hull))
            failed += 1
            continue
        centre = pts.mean(axis=0)
        axis = np.linalg.svd(pts - centre, full_matrices=False)[2][0]
        todo.extend(part.split_by_plane(tuple(float(a) for a in axis), float(axis @ centre)))
    if failed:  # give up: the initial pieces, not hundreds of slivers that still stick out
        reason = (
            f"{failed} piece(s) still reach more than {tolerance_m * 1000:g} mm outside the mesh "
            f"at the {max_pieces}-piece budget or the {min_piece_m * 1000:g} mm piece floor; "
            "kept the initial pieces"
        )
        return TightPieces(initial, tolerance_m, False, len(initial), reason)
    return TightPieces(tuple(_merge(accepted, sticks_out)), tolerance_m, True, len(initial))


def _merge(pieces: list[Points3], sticks_out, gap_m: float = 0.002) -> list[Points3]:  # type: ignore[no-untyped-def]
    """Merge touching pieces while the hull of the pair still passes ``sticks_out``."""
    import manifold3d as m3

    out = list(pieces)
    lo = [p.min(axis=0) for p in out]
    hi = [p.max(axis=0) for p in out]
    changed = True
    while changed:
        changed = False
        i = 0
        while i < len(out):
            j = i + 1
            while j < len(out):
                if np.all(lo[i] <= hi[j] + gap_m) and np.all(lo[j] <= hi[i] + gap_m):
                    hull = m3.Manifold.hull_points(np.concatenate([out[i], out[j]]))
                    if not sticks_out(hull):
                        out[i] = _vertices(hull)
                        lo[i], hi[i] = out[i].min(axis=0), out[i].max(axis=0)
                        del out[j], lo[j], hi[j]
                        changed = True
                        continue
                j += 1
            i += 1
    return out


def _key(mesh: TriangleMesh, pieces: tuple[Points3, ...], tolerance_m: float) -> str:
    h = hashlib.sha256(_VERSION)
    h.update(np.ascontiguousarray(mesh.vertices, dtype=np.float64).tobytes())
    h.update(np.ascontiguousarray(mesh.faces, dtype=np.int64).tobytes())
    for p in pieces:
        h.update(np.ascontiguousarray(p, dtype=np.float64).tobytes())
    h.update(np.float64(tolerance_m).tobytes())
    return h.hexdigest()


def tight_pieces_cached(
    mesh: TriangleMesh,
    pieces: tuple[Points3, ...],
    tolerance_m: float,
    cache_dir: str | Path,
) -> tuple[Points3, ...]:
    """:func:`refine_pieces`, cached as ``tight-<sha256>.npz`` in ``cache_dir``.

    Parameters
    ----------
    mesh : TriangleMesh
        Closed mesh, its own frame, metres.
    pieces : tuple of (n_i, 3) float64
        Initial convex pieces, metres.
    tolerance_m : float
        Bound on the hulls' reach outside the mesh, metres.
    cache_dir : str or Path
        Folder of the cache (written atomically).

    Returns
    -------
    pieces : tuple of (n_i, 3) float64
        The refined pieces (the initial ones, with a logged warning, when the bound cannot be
        met; see :class:`TightPieces`).
    """
    from afford_sim.validation.rigid_body import _read_cached_pieces

    path = _cache_path(mesh, pieces, tolerance_m, cache_dir)
    if path.is_file():
        return _read_cached_pieces(path)
    return refine_into_cache(mesh, pieces, tolerance_m, cache_dir).pieces


def _cache_path(
    mesh: TriangleMesh, pieces: tuple[Points3, ...], tolerance_m: float, cache_dir: str | Path
) -> Path:
    return Path(cache_dir) / f"tight-{_key(mesh, pieces, tolerance_m)}.npz"


def refine_into_cache(
    mesh: TriangleMesh,
    pieces: tuple[Points3, ...],
    tolerance_m: float,
    cache_dir: str | Path,
) -> TightPieces:
    """Run :func:`refine_pieces` and write its pieces where :func:`tight_pieces_cached` reads them.

    ``envs/build_collision_cache.py`` uses it to record ``within_tolerance``. Parameters and the
    warning as :func:`tight_pieces_cached`; returns the whole :class:`TightPieces`.
    """
    from afford_sim.validation.rigid_body import _write_cached_pieces

    tight = refine_pieces(mesh, pieces, tolerance_m)
    if not tight.within_tolerance:
        log.warning("collision pieces of a %d-face mesh: %s", len(mesh.faces), tight.reason)
    _write_cached_pieces(_cache_path(mesh, pieces, tolerance_m, cache_dir), tight.pieces)
    log.debug("refined %d -> %d pieces within %g m", tight.n_initial, len(tight.pieces),
              tolerance_m)  # fmt: skip
    return tight


def measure_excess_m(
    pieces: tuple[Points3, ...] | list[Points3],
    mesh: TriangleMesh,
    *,
    spacing_m: float = 0.0002,
    hull_step_m: float = 0.0005,
    rng: np.random.Generator | None = None,
) -> float:
    """Measure, by sampling, how far the hulls of ``pieces`` reach outside ``mesh`` (metres).

    Independent of :func:`refine_pieces`: points are drawn on every hull's surface (about one
    per ``hull_step_m`` squared) and measured against a dense sample of the mesh surface (one
    point per ``spacing_m`` squared, at most 4 million) whose face normals tell outside from
    inside. The estimate exceeds the true distance by at most about the sample spacing.

    Parameters
    ----------
    pieces : sequence of (n_i, 3) float64
        Hull vertices, the mesh's frame, metres.
    mesh : TriangleMesh
        Closed mesh, metres.
    spacing_m, hull_step_m : float
        Sample spacings of the mesh and of the hulls, metres.
    rng : numpy.random.Generator, optional
        Source of the samples.

    Returns
    -------
    excess_m : float
        Largest distance from the mesh of a hull point outside it (0 when none is), metres.
    """
    from scipy.spatial import ConvexHull, cKDTree

    from afford_sim.geometry.sampling import sample_surface

    rng = np.random.default_rng(0) if rng is None else rng
    tri = mesh.vertices[mesh.faces]
    normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area = float(np.linalg.norm(normals, axis=1).sum() / 2.0)
    normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-30)
    sample = sample_surface(mesh, int(min(4e6, max(1e4, area / spacing_m**2))), rng)
    tree = cKDTree(sample.points)
    worst = 0.0
    for p in pieces:
        hull = ConvexHull(np.asarray(p, dtype=np.float64))
        faces = hull.points[hull.simplices]
        areas = np.linalg.norm(np.cross(faces[:, 1] - faces[:, 0], faces[:, 2] - faces[:, 0]),
                               axis=1) / 2.0  # fmt: skip
        n = int(min(200_000, max(200, areas.sum() / hull_step_m**2)))
        face = np.minimum(np.searchsorted(np.cumsum(areas) / areas.sum(), rng.random(n)),
                          len(areas) - 1)  # fmt: skip
        r1, r2 = np.sqrt(rng.random(n))[:, None], rng.random(n)[:, None]
        t = faces[face]
        q = (1 - r1) * t[:, 0] + r1 * (1 - r2) * t[:, 1] + r1 * r2 * t[:, 2]
        d, i = tree.query(q)
        outside = np.einsum("ij,ij->i", q - sample.points[i], normals[sample.face_index[i]]) > 0
        if outside.any():
            worst = max(worst, float(d[outside].max()))
    return worst
