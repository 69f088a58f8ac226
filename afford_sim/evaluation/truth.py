"""Ground-truth labels of generated rooms from their annotations and geometry, not from an iT.

For a test point ``p`` and a query object (its :class:`~afford_sim.evaluation.footprint.\
ObjectFootprint`, i.e. where the object sits relative to the descriptor's anchor), the label says
whether putting the anchor on ``p``, at one of the 8 yaw orientations the detector tries, gives a
correct interaction of that kind:

- **Place**: the object's bottom-mid ``q = p + R_z base`` lies on an annotated support polygon
  (any kind: floor, table, counter, shelf, seat, basin) at the support's height (within
  ``height_tol_m``), at least the footprint radius inside its outline and holes, and the
  vertical cylinder of that radius from the surface up to the object's height holds no scene
  solid (the exact convex pieces of the room, not the annotation's coarse ``clear_above_m``).
- **Hang**: ``p`` is within ``hang_reach_m`` of an annotated hook point, and the object placed
  there at some orientation cuts no scene solid except the pieces of the hook's own arm.
- **Fill**: the anchor of every Fill example is the basin floor under the tap outlet; positive
  when the vessel's bottom ``q`` stands in the basin of an annotated tap (within
  ``fill_height_tol_m`` of its floor, the footprint inside its edges), the outlet is above the
  vessel's opening (horizontally within the rim radius, not below the rim), and nothing is in
  the vessel's cylinder below the outlet.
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
from afford_sim.evaluation.regions import on_support
from afford_sim.evaluation.solids import ConvexSolids, cylinder_offsets
from afford_sim.geometry.rotations import yaw_matrices
from afford_sim.scenes.rooms.annotations import SceneAnnotations

if TYPE_CHECKING:
    from afford_sim.scenes.rooms.generate import Scene

__all__ = ["N_ORIENTATIONS", "TruthScene", "affordance_labels"]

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


def _bases(points: Points3, fp: ObjectFootprint) -> list[Points3]:
    """Return the object's bottom-mid for each orientation that places it differently."""
    rot = yaw_matrices(N_ORIENTATIONS)
    if np.linalg.norm(fp.base_anchor[:2]) < _CENTRED_M:
        rot = rot[:1]
    return [points + r @ fp.base_anchor for r in rot]


def _place(
    truth: TruthScene, points: Points3, fp: ObjectFootprint, config: TruthConfig
) -> NDArray[np.bool_]:
    height = max(fp.height_m - config.support_lift_m, 0.0)
    offsets = cylinder_offsets(fp.radius_m, height, config.cylinder_step_m, config.cylinder_angles)
    out = np.zeros(len(points), dtype=bool)
    for q in _bases(points, fp):
        for s in truth.annotations.supports:
            idx = np.flatnonzero(on_support(q, s, fp.radius_m, config.height_tol_m) & ~out)
            if len(idx):
                base = np.column_stack(
                    [q[idx, :2], np.full(len(idx), s.height_m + config.support_lift_m)]
                )
                out[idx[_free(truth.solids, base, offsets, config)]] = True
    return out


def _hang(
    truth: TruthScene, points: Points3, fp: ObjectFootprint, config: TruthConfig
) -> NDArray[np.bool_]:
    out = np.zeros(len(points), dtype=bool)
    rot = yaw_matrices(N_ORIENTATIONS)
    parts = np.array(truth.solids.parts, dtype=object)
    for hook in truth.annotations.hooks:
        near = np.linalg.norm(points - hook.point, axis=1) <= config.hang_reach_m
        arm = (parts == hook.part) & truth.solids.pieces_near(hook.point, config.hang_reach_m)
        for i in np.flatnonzero(near & ~out).tolist():
            for r in rot:
                placed = points[i] + fp.points_anchor @ r.T
                if not truth.solids.inside(placed, config.inside_margin_m, exclude=arm).any():
                    out[i] = True
                    break
    return out


def _fill(
    truth: TruthScene, points: Points3, fp: ObjectFootprint, config: TruthConfig
) -> NDArray[np.bool_]:
    out = np.zeros(len(points), dtype=bool)
    for tap in truth.annotations.taps:
        basin = truth.annotations.support(tap.basin)
        top = min(basin.height_m + fp.height_m, float(tap.point[2]) - config.inside_margin_m)
        height = max(top - basin.height_m - config.support_lift_m, 0.0)
        offsets = cylinder_offsets(
            fp.radius_m, height, config.cylinder_step_m, config.cylinder_angles
        )
        for q in _bases(points, fp):
            ok = on_support(q, basin, fp.radius_m, config.fill_height_tol_m) & ~out
            ok &= np.linalg.norm(q[:, :2] - tap.point[:2], axis=1) <= fp.opening_radius_m
            ok &= tap.point[2] >= q[:, 2] + fp.height_m - config.fill_height_tol_m
            idx = np.flatnonzero(ok)
            if len(idx):
                base = np.column_stack(
                    [q[idx, :2], np.full(len(idx), basin.height_m + config.support_lift_m)]
                )
                out[idx[_free(truth.solids, base, offsets, config)]] = True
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
    return out


_LABELLERS = {"Place": _place, "Hang": _hang, "Fill": _fill, "Sit": _sit}


def affordance_labels(
    truth: TruthScene,
    points: Points3,
    footprint: ObjectFootprint,
    config: TruthConfig | None = None,
) -> NDArray[np.bool_]:
    """Ground-truth label of every test point for one affordance (rules in the module docstring).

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
    labels : (n,) bool
        True where the affordance holds.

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
        return np.zeros(0, dtype=bool)
    return _LABELLERS[footprint.kind](truth, pts, footprint, config)
