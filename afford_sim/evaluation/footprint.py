"""What the ground truth needs to know of a query object: its footprint relative to the anchor.

A descriptor detects an affordance by putting its training *anchor* on a test point; the query
object then sits where it sat relative to the anchor in the example (``T_anchor_object``). For
Place the anchor is the object's bottom-mid, for Fill the basin floor under the tap outlet, for
Hang the hook's saddle inside the object's loop, for Sit the seat contact point. The labels of
:mod:`afford_sim.evaluation.truth` judge that placement, so they need the object's points in
the anchor frame (z up, the anchor at the origin), taken from the catalogue's example pose and
the object mesh of :mod:`afford_sim.scenes`, never from an iT.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from afford_sim._checks import check_points
from afford_sim._typing import Array, Points3, Vector3
from afford_sim.descriptors.catalogue import CatalogueEntry
from afford_sim.descriptors.catalogue_placement import entry_pose
from afford_sim.geometry.sampling import sample_surface
from afford_sim.geometry.transforms import transform_points

__all__ = ["ObjectFootprint", "footprint_from_entry", "footprint_from_points"]

_RIM_BAND_M = 0.01
"""Points within this of the object's top form its rim (the opening of a vessel), metres."""


@dataclass(frozen=True, eq=False)
class ObjectFootprint:
    """A query object as the ground truth sees it, in the anchor frame.

    Attributes
    ----------
    name : str
        Affordance name, e.g. ``"Place-bowl"``.
    kind : str
        ``"Place"``, ``"Hang"``, ``"Fill"`` or ``"Sit"``.
    points_anchor : (n, 3) float64
        Surface points of the placed object, anchor frame (anchor at the origin, z up), metres.
    base_anchor : (3,) float64
        Bottom-mid of the object (centre of its bounding box's bottom face), anchor frame,
        metres: the point that stands on a support.
    radius_m : float
        Largest horizontal distance of an object point from the vertical axis through
        ``base_anchor``, metres.
    height_m : float
        Vertical extent of the object, metres.
    opening_radius_m : float
        Radius of the opening (a vessel's rim), metres: the object's ``cavity`` part where the
        object has one, else the largest horizontal distance of the points within 1 cm of the
        top from ``opening_anchor``.
    opening_anchor : (3,) float64
        Centre of the opening, anchor frame, metres (the ``cavity`` part's centre, else the
        centre of the top points' bounding box at the top): a tap must be above this, which for
        a pitcher is not above its bottom-mid (the handle widens the bounding box).
    outline_xy : (k, 2) float64
        The object seen from above: the convex hull of its points' xy, counter-clockwise,
        relative to ``base_anchor``, metres (at yaw 0; a Place label turns it with the yaw).
    """

    name: str
    kind: str
    points_anchor: Points3
    base_anchor: Vector3
    radius_m: float
    height_m: float
    opening_radius_m: float
    opening_anchor: Vector3
    outline_xy: Array


def footprint_from_points(
    name: str,
    points_anchor: Points3,
    opening: tuple[Vector3, float] | None = None,
) -> ObjectFootprint:
    """Build a footprint from object points already in the anchor frame.

    Parameters
    ----------
    name : str
        ``"<Affordance>-<object>"``; the affordance kind is the part before the first ``-``.
    points_anchor : (n, 3) float64
        Object surface points, anchor frame, metres; ``n >= 1``.
    opening : ((3,) float64, float), optional
        Centre (anchor frame, metres) and radius (metres) of the opening, when the object
        says where it is (its ``cavity`` part); estimated from the top points otherwise.

    Returns
    -------
    footprint : ObjectFootprint

    Raises
    ------
    ShapeError
        If the points are not a non-empty finite ``(n, 3)`` array.
    """
    pts = check_points(points_anchor, "points_anchor", min_count=1)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    base = np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, lo[2]])
    radial = np.linalg.norm(pts[:, :2] - base[:2], axis=1)
    if opening is None:
        rim = pts[pts[:, 2] >= hi[2] - _RIM_BAND_M]
        centre = np.array([*(rim[:, :2].min(axis=0) + rim[:, :2].max(axis=0)) / 2.0, hi[2]])
        radius = float(np.linalg.norm(rim[:, :2] - centre[:2], axis=1).max())
    else:
        centre, radius = np.asarray(opening[0], dtype=np.float64).reshape(3), float(opening[1])
    rel = pts[:, :2] - base[:2]
    try:
        outline = rel[ConvexHull(rel).vertices]
    except QhullError:  # a flat or one-point view from above: its bounding box's extremes
        outline = np.array([rel.min(axis=0), rel.max(axis=0)])
    return ObjectFootprint(
        name=name,
        kind=name.split("-", 1)[0],
        points_anchor=pts,
        base_anchor=base,
        radius_m=float(radial.max()),
        height_m=float(hi[2] - lo[2]),
        opening_radius_m=radius,
        opening_anchor=centre,
        outline_xy=outline,
    )


def footprint_from_entry(
    entry: CatalogueEntry, n_points: int | None = None, rng: np.random.Generator | None = None
) -> ObjectFootprint:
    """Footprint of a catalogue entry's query object at its example pose.

    Parameters
    ----------
    entry : CatalogueEntry
        The example interaction (object name, scene object, placement).
    n_points : int, optional
        Surface samples of the object (its vertices are added to them); 2,000 by default,
        8,000 for a Hang (its thin straps and handles are where a hook's arm cuts in, and the
        truth sees only its samples).
    rng : numpy.random.Generator, optional
        Source of the surface samples; ``None`` means ``default_rng(0)`` (labels must not
        change between runs).

    Returns
    -------
    footprint : ObjectFootprint
    """
    from afford_sim.scenes import build_object, object_spec

    rng = np.random.default_rng(0) if rng is None else rng
    if n_points is None:
        n_points = 8000 if entry.name.startswith("Hang") else 2000
    mesh = build_object(entry.object_name)
    T_scene_object, anchor = entry_pose(entry)
    pts_object = np.concatenate([mesh.vertices, sample_surface(mesh, n_points, rng).points])
    cavity = object_spec(entry.object_name).parts.get("cavity")
    opening = None
    if cavity is not None:
        centre = transform_points(T_scene_object, np.asarray(cavity.center, float)[None])[0]
        opening = (centre - anchor, float(cavity.radius))
    return footprint_from_points(entry.name, transform_points(T_scene_object, pts_object) - anchor,
                                 opening)  # fmt: skip
