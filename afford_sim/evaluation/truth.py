"""Ground-truth labels of generated rooms from their annotations and geometry, not from an iT.

For a test point ``p`` and a query object (its :class:`~afford_sim.evaluation.footprint.\
ObjectFootprint`, i.e. where the object sits relative to the descriptor's anchor), the label says
whether putting the anchor on ``p`` at each of the 8 yaw orientations the detector tries
(:func:`orientation_labels`), or at one of them (:func:`affordance_labels`), gives a correct
interaction of that kind:

- **Place**: the object's bottom-mid ``q = p + R_z base`` lies on an annotated support polygon
  (any kind: floor, table, counter, shelf, seat, basin) at the support's height (within
  ``height_tol_m``), the object's footprint seen from above (the convex hull of its points,
  turned by the yaw: :attr:`~afford_sim.evaluation.footprint.ObjectFootprint.outline_xy`) lies
  on supports of that height (sampled every ``cylinder_step_m`` along its outline, with no
  hole's corner inside it), and the vertical prism over the footprint from the surface up to
  the object's height holds no scene solid (the exact convex pieces of the room, not the
  annotation's coarse ``clear_above_m``). *Deviation from issue 12's wording* ("at least the
  footprint radius from its edges"): until 2026-12-17 the footprint was the disc of the
  object's largest radius, which calls a book or a laptop whose corners are all on a table
  wrong because the disc around them is not; the same for a round object.
- **Hang**: ``p`` is within ``hang_reach_m`` of an annotated hook point, and the object placed
  there cuts no scene solid, the hook's own arm included (deeper than ``hang_inside_margin_m``,
  the physics check's tolerance; or lifted by at most ``hang_lift_m``, as the physics check's
  release lifts it), and
  lowered straight down by at most ``hang_drop_m`` it meets the hook's arm before anything else:
  it is on the hook, or just above it with the arm inside its loop. (Until 2026-12-17 the arm
  was ignored, so an object placed through it counted as hanging.)
- **Fill**: the anchor of every Fill example is the basin floor under the tap outlet; positive
  when the vessel's bottom ``q`` stands in the basin of an annotated tap (within
  ``fill_height_tol_m`` of its floor, the footprint inside its edges), the outlet is above the
  vessel's *opening* (its centre within the opening's radius horizontally, not below the rim;
  a pitcher's opening is not over its bottom-mid), and nothing is in the vessel's cylinder
  below the outlet.
- **Sit**: ``p`` is on a seat support (kind ``"seat"``: chairs, stools, sofas) at least
  ``sit_edge_margin_m`` inside its edges, with a free cylinder of ``sit_clear_radius_m`` x
  ``sit_clear_height_m`` above it.

Limitations: the generated rooms annotate hooks but no clothes rails, so Hang examples trained on
a rail (coat-hanger, umbrella) can only be positive at hooks; Sit ignores the backrest and the
legs' room (the human mesh is not checked for collisions).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from afford_sim._checks import check_points
from afford_sim._typing import Points3
from afford_sim.errors import ConfigError
from afford_sim.evaluation.config import TruthConfig
from afford_sim.evaluation.footprint import ObjectFootprint
from afford_sim.evaluation.regions import boundary_distance, on_support
from afford_sim.evaluation.solids import ConvexSolids, cylinder_offsets
from afford_sim.geometry.convex2d import grid_in_convex, inside_convex, outline_samples
from afford_sim.geometry.rotations import yaw_matrices
from afford_sim.scenes.rooms.annotations import SceneAnnotations, SupportSurface

if TYPE_CHECKING:
    from afford_sim.scenes.rooms.generate import Scene

__all__ = [
    "N_ORIENTATIONS",
    "TruthScene",
    "affordance_labels",
    "orientation_labels",
    "place_failure",
]

N_ORIENTATIONS = 8
"""Yaw orientations the detector tries; a label is positive when one of them works."""
_CENTRED_M = 1e-3
"""A base this close to the anchor's vertical axis makes every orientation put it in one place."""


@dataclass(frozen=True, eq=False)
class TruthScene:
    """What the labels are computed from.

    Attributes
    ----------
    annotations : SceneAnnotations
        Supports, hooks, tap outlets and seats, world frame.
    solids : ConvexSolids
        The scene's convex pieces, world frame.
    """

    annotations: SceneAnnotations
    solids: ConvexSolids

    @classmethod
    def from_scene(cls, scene: Scene) -> TruthScene:
        """Truth of a generated room (its annotations and its exact convex pieces).

        The free floor's holes become the footprints of the pieces that stand on the floor
        (a table's legs, a cabinet's body) instead of the annotation's box around each piece
        of furniture: the floor between a table's legs carries a bowl as well as any, and the
        free prism above it (the table top) decides what fits there.
        """
        pieces = {f"{part.name}/{k}": np.asarray(piece, dtype=np.float64)
                  for part in scene.parts for k, piece in enumerate(part.pieces)}  # fmt: skip
        supports = tuple(_standing_holes(s, pieces.values()) if s.kind == "floor" else s
                         for s in scene.annotations.supports)  # fmt: skip
        annotations = SceneAnnotations(supports, scene.annotations.hooks,
                                       scene.annotations.taps, scene.annotations.seats)  # fmt: skip
        return cls(annotations, ConvexSolids.from_pieces(pieces))


_STANDS_ON_M = 0.01
"""A piece whose bottom is this close to a floor's height (and whose top is higher) stands on it."""


def _standing_holes(floor: SupportSurface, pieces: Iterable[NDArray[np.float64]]) -> SupportSurface:
    """Return the floor with the footprints of the pieces standing on it as its holes."""
    from scipy.spatial import ConvexHull, QhullError

    bare = SupportSurface(floor.name, floor.part, floor.kind, floor.height_m, floor.polygon_xy)
    holes = []
    for piece in pieces:
        lo, hi = float(piece[:, 2].min()), float(piece[:, 2].max())
        if abs(lo - floor.height_m) > _STANDS_ON_M or hi <= floor.height_m + _STANDS_ON_M:
            continue
        xy = piece[:, :2]
        if not bare.contains_xy(xy).any() and not bare.contains_xy(xy.mean(axis=0)[None])[0]:
            continue  # the walls round the room
        try:
            holes.append(xy[ConvexHull(xy).vertices])
        except QhullError:
            continue
    return SupportSurface(floor.name, floor.part, floor.kind, floor.height_m, floor.polygon_xy,
                          tuple(holes), floor.clear_above_m)  # fmt: skip


def _free(
    solids: ConvexSolids, bases: Points3, offsets: Points3, config: TruthConfig
) -> NDArray[np.bool_]:
    """Whether the cylinder ``offsets`` put at each base point holds no solid."""
    free = np.ones(len(bases), dtype=bool)
    for i, b in enumerate(bases):
        free[i] = not solids.inside(b + offsets, config.inside_margin_m).any()
    return free


def _rotations(fp: ObjectFootprint, opening: bool) -> tuple[NDArray[np.float64], bool]:
    """Return the 8 yaws, and whether they put the base (and the opening) alike: centred."""
    rot = yaw_matrices(N_ORIENTATIONS)
    centred = bool(np.linalg.norm(fp.base_anchor[:2]) < _CENTRED_M
                   and (not opening or np.linalg.norm(fp.opening_anchor[:2]) < _CENTRED_M))
    return rot, centred


def _prism_offsets(fp: ObjectFootprint, height_m: float, config: TruthConfig) -> Points3:
    """Points filling the vertical prism over the footprint's outline (yaw 0), from the base."""
    step = config.cylinder_step_m
    disc = np.concatenate([outline_samples(fp.outline_xy, step),
                           grid_in_convex(fp.outline_xy, step), np.zeros((1, 2))])  # fmt: skip
    z = np.linspace(0.0, height_m, max(1, int(np.ceil(height_m / step))) + 1)
    return np.concatenate([np.column_stack([disc, np.full(len(disc), zk)]) for zk in z])


def _symmetric(fp: ObjectFootprint, rot: NDArray[np.float64], tol_m: float) -> bool:
    """Whether every yaw puts the footprint's outline in the same place (a round object)."""
    if np.linalg.norm(fp.base_anchor[:2]) >= _CENTRED_M:
        return False
    edge = outline_samples(fp.outline_xy, tol_m)
    turned = edge @ rot[1, :2, :2].T
    radial = np.linalg.norm(edge, axis=1)
    return bool(radial.max() - radial.min() <= tol_m) and bool(
        np.abs(np.linalg.norm(turned, axis=1) - radial).max() <= tol_m)


def _outline_off(
    supports: list[SupportSurface], q: NDArray[np.float64], ring_xy: NDArray[np.float64],
    config: TruthConfig,
    height_m: float,
) -> NDArray[np.float64]:
    """How far each outline sample lies off the supports at ``height_m`` (0 when on one), m.

    ``q``: (n, 3) bases; ``ring_xy``: (k, 2) outline samples already turned by the yaw.
    Returns (n, k) distances: 0 on a support, else the distance to the nearest edge.
    """
    pts = (q[:, None, :2] + ring_xy[None]).reshape(-1, 2)
    same = [s for s in supports if abs(s.height_m - height_m) <= config.height_tol_m]
    on = np.zeros(len(pts), dtype=bool)
    for s in same:
        on |= s.contains_xy(pts)
    off = np.zeros(len(pts))
    idx = np.flatnonzero(~on)
    if len(idx):
        d = np.full(len(idx), np.inf)
        for s in same:
            d = np.minimum(d, boundary_distance(pts[idx], s.polygon_xy, s.holes_xy))
        off[idx] = d
    return off.reshape(len(q), len(ring_xy))


def _holes_inside(
    supports: list[SupportSurface], q: NDArray[np.float64], ring: NDArray[np.float64],
    config: TruthConfig,
    height_m: float,
) -> NDArray[np.bool_]:
    """Whether a hole's corner lies inside the turned outline ``ring`` (k, 2) at each base."""
    corners = [np.asarray(hole, dtype=np.float64).reshape(-1, 2) for s in supports
               if abs(s.height_m - height_m) <= config.height_tol_m for hole in s.holes_xy]
    if not corners or not len(q):
        return np.zeros(len(q), dtype=bool)
    c = np.concatenate(corners)
    rel = (c[None] - q[:, None, :2]).reshape(-1, 2)
    return np.asarray(inside_convex(rel, ring, strict=True).reshape(len(q), len(c)).any(axis=1))


def _place(
    truth: TruthScene, points: Points3, fp: ObjectFootprint, config: TruthConfig
) -> NDArray[np.bool_]:
    height = max(fp.height_m - config.support_lift_m, 0.0)
    prism = _prism_offsets(fp, height, config)
    edge = outline_samples(fp.outline_xy, config.cylinder_step_m)
    rot = yaw_matrices(N_ORIENTATIONS)
    symmetric = _symmetric(fp, rot, config.inside_margin_m)
    supports = list(truth.annotations.supports)
    out = np.zeros((len(points), N_ORIENTATIONS), dtype=bool)
    for o, r in enumerate(rot[:1] if symmetric else rot):
        q = points + r @ fp.base_anchor
        r2 = r[:2, :2]
        ring, turned = edge @ r2.T, fp.outline_xy @ r2.T
        offsets = prism @ r.T
        for s in supports:
            idx = np.flatnonzero(on_support(q, s, 0.0, config.height_tol_m) & ~out[:, o])
            if not len(idx):
                continue
            ok = (_outline_off(supports, q[idx], ring, config, s.height_m) == 0.0).all(axis=1)
            ok &= ~_holes_inside(supports, q[idx], turned, config, s.height_m)
            idx = idx[ok]
            if len(idx):
                base = np.column_stack(
                    [q[idx, :2], np.full(len(idx), s.height_m + config.support_lift_m)]
                )
                out[idx[_free(truth.solids, base, offsets, config)], o] = True
    if symmetric:
        out[:] = out[:, :1]
    return out


def place_failure(
    truth: TruthScene,
    point: Points3,
    footprint: ObjectFootprint,
    orientation: int,
    config: TruthConfig | None = None,
) -> str:
    """Why a Place label is False at one test point and orientation ('' when it is True).

    For reading disagreements (``validation/room_physics.py``), in the order the rule tests:
    no annotated support at the base's height under the base's centre; the footprint (the
    object seen from above, turned by the yaw) reaches past the support's edge or into a hole
    (and by how much); something solid in the prism above it.

    Parameters
    ----------
    truth : TruthScene
        Annotations and solids of the scene.
    point : (3,) float64
        The test point, world frame, metres.
    footprint : ObjectFootprint
        A Place footprint.
    orientation : int
        The yaw orientation, 0-7.
    config : TruthConfig, optional
        Tolerances.
    """
    config = TruthConfig() if config is None else config
    r = yaw_matrices(N_ORIENTATIONS)[orientation]
    p = check_points(np.asarray(point, dtype=np.float64).reshape(1, 3), "point")
    q = p + r @ footprint.base_anchor
    supports = list(truth.annotations.supports)
    under = [s for s in supports if on_support(q, s, 0.0, config.height_tol_m)[0]]
    if not under:
        return "no support under the base"
    if _place(truth, p, footprint, config)[0, orientation]:
        return ""
    ring = outline_samples(footprint.outline_xy, config.cylinder_step_m) @ r[:2, :2].T
    short = []
    for s in under:
        past = float(_outline_off(supports, q, ring, config, s.height_m).max())
        if past > 0.0:
            short.append(f"the footprint reaches {past * 100:.1f} cm past {s.name}'s edge")
        elif _holes_inside(supports, q, footprint.outline_xy @ r[:2, :2].T, config,
                           s.height_m)[0]:  # fmt: skip
            short.append(f"a hole of {s.name} lies under the footprint")
        else:
            short.append(f"something in the free prism above {s.name}")
    return "; ".join(short)


def _lands_on_arm(
    solids: ConvexSolids, placed: Points3, arm: NDArray[np.bool_], config: TruthConfig
) -> bool:
    """Return whether it is free (lifted by at most ``hang_lift_m``) and then meets the arm first.

    Lowered by at most ``hang_drop_m`` from where it is free, the first solid it cuts must be
    the hook's arm.
    """
    margin = config.hang_inside_margin_m
    step = config.hang_drop_step_m
    for k in range(int(np.floor(config.hang_lift_m / step + 1e-9)) + 1):
        lifted = placed + np.array([0.0, 0.0, k * step])
        if not solids.inside(lifted, margin).any():
            placed = lifted
            break
    else:
        return False  # it cuts something, the hook's arm included, and a lift does not help
    n = max(1, int(np.ceil(config.hang_drop_m / step)))
    for k in range(1, n + 1):
        lowered = placed - np.array([0.0, 0.0, k * config.hang_drop_step_m])
        if solids.inside(lowered, margin, exclude=arm).any():
            return False  # something else stops it first
        if solids.inside(lowered, margin, exclude=~arm).any():
            return True
    return False  # it would fall past the hook


def _hang(
    truth: TruthScene, points: Points3, fp: ObjectFootprint, config: TruthConfig
) -> NDArray[np.bool_]:
    out = np.zeros((len(points), N_ORIENTATIONS), dtype=bool)
    rot = yaw_matrices(N_ORIENTATIONS)
    parts = np.array(truth.solids.parts, dtype=object)
    for hook in truth.annotations.hooks:
        near = np.linalg.norm(points - hook.point, axis=1) <= config.hang_reach_m
        arm = (parts == hook.part) & truth.solids.pieces_near(hook.point, config.hang_reach_m)
        for i in np.flatnonzero(near).tolist():
            for o, r in enumerate(rot):
                if not out[i, o]:
                    out[i, o] = _lands_on_arm(truth.solids, points[i] + fp.points_anchor @ r.T,
                                              arm, config)  # fmt: skip
    return out


def _fill(
    truth: TruthScene, points: Points3, fp: ObjectFootprint, config: TruthConfig
) -> NDArray[np.bool_]:
    out = np.zeros((len(points), N_ORIENTATIONS), dtype=bool)
    rot, centred = _rotations(fp, opening=True)
    for tap in truth.annotations.taps:
        basin = truth.annotations.support(tap.basin)
        top = min(basin.height_m + fp.height_m, float(tap.point[2]) - config.inside_margin_m)
        height = max(top - basin.height_m - config.support_lift_m, 0.0)
        offsets = cylinder_offsets(
            fp.radius_m, height, config.cylinder_step_m, config.cylinder_angles
        )
        for o, r in enumerate(rot[:1] if centred else rot):
            q = points + r @ fp.base_anchor
            opening = points + r @ fp.opening_anchor
            ok = on_support(q, basin, fp.radius_m, config.fill_height_tol_m) & ~out[:, o]
            ok &= np.linalg.norm(opening[:, :2] - tap.point[:2], axis=1) <= fp.opening_radius_m
            ok &= tap.point[2] >= q[:, 2] + fp.height_m - config.fill_height_tol_m
            idx = np.flatnonzero(ok)
            if len(idx):
                base = np.column_stack(
                    [q[idx, :2], np.full(len(idx), basin.height_m + config.support_lift_m)]
                )
                out[idx[_free(truth.solids, base, offsets, config)], o] = True
    if centred:
        out[:] = out[:, :1]
    return out


def _sit(
    truth: TruthScene, points: Points3, fp: ObjectFootprint, config: TruthConfig
) -> NDArray[np.bool_]:
    offsets = cylinder_offsets(config.sit_clear_radius_m, config.sit_clear_height_m,
                               config.cylinder_step_m, config.cylinder_angles)  # fmt: skip
    out = np.zeros(len(points), dtype=bool)
    for s in truth.annotations.supports:
        if s.kind != "seat":
            continue
        idx = np.flatnonzero(
            on_support(points, s, config.sit_edge_margin_m, config.sit_height_tol_m) & ~out
        )
        if len(idx):
            base = np.column_stack(
                [points[idx, :2], np.full(len(idx), s.height_m + config.support_lift_m)]
            )
            out[idx[_free(truth.solids, base, offsets, config)]] = True
    return np.repeat(out[:, None], N_ORIENTATIONS, axis=1)  # the seat does not care


_LABELLERS = {"Place": _place, "Hang": _hang, "Fill": _fill, "Sit": _sit}


def orientation_labels(
    truth: TruthScene,
    points: Points3,
    footprint: ObjectFootprint,
    config: TruthConfig | None = None,
) -> NDArray[np.bool_]:
    """Ground-truth label of every test point and yaw orientation for one affordance.

    Parameters
    ----------
    truth : TruthScene
        Annotations and solids of the scene.
    points : (n, 3) float64
        Test points (where the descriptor's anchor goes), world frame, metres.
    footprint : ObjectFootprint
        The query object relative to the anchor; its ``kind`` picks the rule.
    config : TruthConfig, optional
        Tolerances.

    Returns
    -------
    labels : (n, 8) bool
        True where the affordance holds with the object turned by orientation ``o``
        (``o * 45`` degrees about z, as the detector's orientations): what a detection at that
        orientation is judged by.

    Raises
    ------
    ShapeError
        If ``points`` is not a finite ``(n, 3)`` array.
    ConfigError
        If the footprint's kind is not Place, Hang, Fill or Sit.
    """
    config = TruthConfig() if config is None else config
    pts = check_points(points, "points")
    if footprint.kind not in _LABELLERS:
        raise ConfigError(
            f"{footprint.name}: expected an affordance of kind {', '.join(_LABELLERS)}, found "
            f"{footprint.kind!r}; name footprints '<Kind>-<object>'"
        )
    if len(pts) == 0:
        return np.zeros((0, N_ORIENTATIONS), dtype=bool)
    return _LABELLERS[footprint.kind](truth, pts, footprint, config)


def affordance_labels(
    truth: TruthScene,
    points: Points3,
    footprint: ObjectFootprint,
    config: TruthConfig | None = None,
) -> NDArray[np.bool_]:
    """Ground-truth label of every test point for one affordance: right at some orientation.

    :func:`orientation_labels` reduced over the 8 orientations (the rules are in the module
    docstring); same parameters and errors.

    Returns
    -------
    labels : (n,) bool
        True where the affordance holds at one orientation at least.
    """
    return np.asarray(orientation_labels(truth, points, footprint, config).any(axis=1), bool)
