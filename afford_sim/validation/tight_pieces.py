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
3. a piece that sticks out is cut in two, and both halves are checked again. The cut is the
   best of a few candidate planes (:func:`_cut_planes`): through the centroid across the
   longest principal axis (a curved tube's sagitta falls 4x per level), and through the
   piece's own vertex planes (coordinates where three or more of its vertices line up) across
   the object's axes and the piece's principal axes. The best cut frees the most volume in
   halves that pass, then leaves the least volume outside ``M+``. A step, such as a book's
   pages recessed 3.5 mm behind its covers, is cut exactly at the step: the book is 4 boxes,
   not 113 slabs (version 3 bisected through centroids only; MuJoCo stepped the book 40x
   slower, one contact per slab touching the table);
4. neighbouring accepted pieces are merged back while the hull of the pair still passes, which
   undoes the bisections that did not help (a mug: 200 pieces -> 46).

When a piece still sticks out at ``min_piece_m`` or the ``max_pieces`` budget, refinement gives
up and the initial pieces are returned with the reason (:attr:`TightPieces.within_tolerance` is
False). Of the 68 library objects, the shipped cache records which
(``envs/collision_cache/index.json``). :func:`measure_excess_m` gives an independent, sampled
measure of how far a set of hulls reaches outside a mesh.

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

_VERSION = (b"afford_sim.tight_pieces/4 best-of-planes(centroid, vertex planes x6 per axis, "
            b"+-10um) merge ball=12 budget=2048 give-up=initial")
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

    def excess(hull) -> float:  # type: ignore[no-untyped-def]
        return float((hull - dilated).volume())

    def sticks_out(hull) -> bool:  # type: ignore[no-untyped-def]
        return excess(hull) > _EMPTY_M3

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
        todo.extend(_best_cut(part, pts, excess))
    if failed:  # give up: the initial pieces, not hundreds of slivers that still stick out
        reason = (
            f"{failed} piece(s) still reach more than {tolerance_m * 1000:g} mm outside the mesh "
            f"at the {max_pieces}-piece budget or the {min_piece_m * 1000:g} mm piece floor; "
            "kept the initial pieces"
        )
        return TightPieces(initial, tolerance_m, False, len(initial), reason)
    return TightPieces(tuple(_merge(accepted, sticks_out)), tolerance_m, True, len(initial))


_PLANES_PER_AXIS = 6
"""Vertex planes tried per axis (those holding the most vertices)."""
_PLANE_BIN_M = 2e-4
"""Vertices within this of each other along an axis share a plane, metres."""
_PLANE_OFFSET_M = 1e-5
"""Vertex-plane cuts are made this far to either side of the plane, metres."""


def _cut_planes(pts: Points3) -> list[tuple[np.ndarray, float]]:
    """Candidate cuts ``(normal, offset)`` of a piece with vertices ``pts``, best guess first.

    The centroid plane across the longest principal axis (version 3's only cut), then, across
    the object's x, y, z axes and any principal axis not along them, up to
    :data:`_PLANES_PER_AXIS` planes holding three or more of the piece's vertices (a face or
    an edge ring of a modelled part: where a concave step lies), each at least 0.5 mm inside
    the piece and tried 10 um to either side of it.
    """
    centre = pts.mean(axis=0)
    axes = np.linalg.svd(pts - centre, full_matrices=False)[2]
    cuts = [(axes[0], float(axes[0] @ centre))]
    for axis in [*np.eye(3), *(a for a in axes if np.abs(a).max() < 0.999)]:
        s = pts @ axis
        bins, counts = np.unique(np.round(s / _PLANE_BIN_M).astype(np.int64), return_counts=True)
        pos = bins * _PLANE_BIN_M
        ok = (counts >= 3) & (pos > s.min() + 5e-4) & (pos < s.max() - 5e-4)
        order = np.argsort(-counts[ok], kind="stable")[:_PLANES_PER_AXIS]
        # just off the plane, on either side: a cut exactly on a face of the mesh (the top of
        # a book's lower cover) leaves that face's outline, a zero-volume flap, on the other
        # half, whose hull then spans the recess again
        cuts += [(axis, float(x) + d) for x in pos[ok][order] for d in (-_PLANE_OFFSET_M,
                                                                         _PLANE_OFFSET_M)]
    return cuts


def _best_cut(part, pts: Points3, excess) -> list:  # type: ignore[no-untyped-def]
    """Split ``part`` by the candidate plane that frees the most volume in passing halves.

    Ties (no half passes) go to the least volume left outside the dilated mesh; a cut whose
    halves both pass ends the search. Falls back to the centroid plane when no candidate
    splits the piece in two.
    """
    best, best_key = None, None
    for normal, offset in _cut_planes(pts):
        halves = [h for h in part.split_by_plane(tuple(float(a) for a in normal), offset)
                  if not h.is_empty() and h.volume() > _EMPTY_M3]  # fmt: skip
        if len(halves) < 2:
            continue
        out = [excess(h.hull()) for h in halves]
        passed = sum(h.volume() for h, e in zip(halves, out, strict=True) if e <= _EMPTY_M3)
        key = (-passed, sum(out))
        if best_key is None or key < best_key:
            best, best_key = halves, key
        if all(e <= _EMPTY_M3 for e in out):
            break
    if best is None:
        normal, offset = _cut_planes(pts)[0]
        return list(part.split_by_plane(tuple(float(a) for a in normal), offset))
    return best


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


def _winding_numbers(points: Points3, tri: np.ndarray) -> np.ndarray:
    """Generalised winding number of a closed triangle mesh at each point (1 inside, 0 outside).

    ``tri`` is (F, 3, 3) triangle corners; the solid angle of each triangle by Van Oosterom and
    Strackee's formula, summed over 4 pi. Works in chunks of about two million point-triangle
    pairs.
    """
    out = np.zeros(len(points))
    step = max(1, 2_000_000 // max(1, len(tri)))
    for k in range(0, len(points), step):
        a, b, c = (tri[None, :, j] - points[k : k + step, None] for j in range(3))
        la, lb, lc = (np.linalg.norm(x, axis=2) for x in (a, b, c))
        num = np.einsum("pfi,pfi->pf", a, np.cross(b, c))
        den = (la * lb * lc + np.einsum("pfi,pfi->pf", a, b) * lc
               + np.einsum("pfi,pfi->pf", b, c) * la + np.einsum("pfi,pfi->pf", c, a) * lb)
        out[k : k + step] = 2.0 * np.arctan2(num, den).sum(axis=1) / (4.0 * np.pi)
    return out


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
    point per ``spacing_m`` squared, at most 4 million). Within two sample spacings of the
    surface the nearest sample's face normal tells outside from inside; farther away the
    mesh's winding number does (a face normal misjudges points inside a concave step). The
    estimate exceeds the true distance by at most about the sample spacing.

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
        # The nearest sample's face normal misjudges points inside the mesh near a concave
        # edge (a book cover's inner face over the recessed pages looks "outside" the pages'
        # side face): beyond two sample spacings the winding number decides.
        far = d > 2.0 * spacing_m
        if far.any():
            outside[far] = _winding_numbers(q[far], tri) < 0.5
        if outside.any():
            worst = max(worst, float(d[outside].max()))
    return worst
