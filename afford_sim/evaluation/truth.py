"""Ground-truth labels of generated rooms from their annotations and geometry, not from an iT.

For a test point ``p`` and a query object (its :class:`~afford_sim.evaluation.footprint.\
ObjectFootprint`, i.e. where the object sits relative to the descriptor's anchor), the label says
whether putting the anchor on ``p`` at each of the 8 yaw orientations the detector tries
(:func:`orientation_labels`), or at one of them (:func:`affordance_labels`), gives a correct
interaction of that kind:

- **Place**: the object's bottom-mid ``q = p + R_z base`` lies on an annotated support polygon
  (any kind: floor, table, counter, shelf, seat, basin) at the support's height (within
  ``height_tol_m``), at least the footprint radius inside its outline and holes, and the
  vertical cylinder of that radius from the surface up to the object's height holds no scene
  solid (the exact convex pieces of the room, not the annotation's coarse ``clear_above_m``).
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
from afford_sim.geometry.rotations import yaw_matrices
from afford_sim.scenes.rooms.annotations import SceneAnnotations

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
        """Truth of a generated room (its annotations and its exact convex pieces)."""
        pieces = {f"{part.name}/{k}": np.asarray(piece, dtype=np.float64)
                  for part in scene.parts for k, piece in enumerate(part.pieces)}  # fmt: skip
        return cls(scene.annotations, ConvexSolids.from_pieces(pieces))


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


def _place(
    truth: TruthScene, points: Points3, fp: ObjectFootprint, config: TruthConfig
) -> NDArray[np.bool_]:
    height = max(fp.height_m - config.support_lift_m, 0.0)
    offsets = cylinder_offsets(fp.radius_m, height, config.cylinder_step_m, config.cylinder_angles)
    rot, centred = _rotations(fp, opening=False)
    out = np.zeros((len(points), N_ORIENTATIONS), dtype=bool)
    for o, r in enumerate(rot[:1] if centred else rot):
        q = points + r @ fp.base_anchor
        for s in truth.annotations.supports:
            idx = np.flatnonzero(on_support(q, s, fp.radius_m, config.height_tol_m) & ~out[:, o])
            if len(idx):
                base = np.column_stack(
                    [q[idx, :2], np.full(len(idx), s.height_m + config.support_lift_m)]
                )
                out[idx[_free(truth.solids, base, offsets, config)], o] = True
    if centred:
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
    no annotated support at the base's height under the base's centre; the footprint reaches
    past the support's edge or into a hole (and by how much); something solid in the cylinder
    above it.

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
    q = check_points(np.asarray(point, dtype=np.float64).reshape(1, 3), "point") + \
        r @ footprint.base_anchor  # fmt: skip
    under = [s for s in truth.annotations.supports if on_support(q, s, 0.0, config.height_tol_m)[0]]
    if not under:
        return "no support under the base"
    short = []
    for s in under:
        if on_support(q, s, footprint.radius_m, config.height_tol_m)[0]:
            if _place(truth, q - r @ footprint.base_anchor, footprint, config)[0, orientation]:
                return ""
            return f"something in the free cylinder above {s.name}"
        edge = float(boundary_distance(q, s.polygon_xy, s.holes_xy)[0])
        past = (footprint.radius_m - edge) * 100
        short.append(f"the footprint ({footprint.radius_m * 100:.1f} cm) reaches {past:.1f} cm "
                     f"past {s.name}'s edge")  # fmt: skip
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
