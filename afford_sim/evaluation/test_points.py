"""Test points of an evaluation scene: uniform scan points plus points near annotated targets.

Uniform points alone rarely land on a hook, in a basin under a tap or on a seat, so the kinds
other than Place would have almost no positive. Each scene's test points are therefore drawn,
without repetition, from the scan cloud in groups (the *tags*):

- ``uniform``: uniformly from the whole cloud;
- ``support``: points within ``height_tol`` of a furniture support's height and over its polygon
  (tables, counters, shelves, seats, basins; the floor is already common among uniform points);
- ``hook``: points within ``hook_radius_m`` of an annotated hook point;
- ``tap``: points of a basin's floor within ``tap_radius_m`` (horizontally) of the spot under a
  tap outlet, where the anchor of the Fill examples sits (the container rests there);
- ``seat``: points on a seat's surface within ``seat_radius_m`` of its centre.

Targeted points hold positives and the hard negatives next to them (a shelf's edge, the far side
of a hook, a basin's corner); the labels decide which is which, never the tag.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from afford_sim._typing import Points3
from afford_sim.scenes.rooms.annotations import SceneAnnotations

__all__ = ["TAGS", "TargetRadii", "sample_from_masks", "sample_test_points"]

TAGS = ("uniform", "support", "hook", "tap", "seat")
"""Groups of test points, in the order they are drawn."""


@dataclass(frozen=True)
class TargetRadii:
    """How near a target a targeted test point lies (metres).

    Attributes
    ----------
    height_tol_m : float
        Height tolerance of a ``support`` or ``seat`` point, metres.
    hook_radius_m : float
        Ball around a hook point, metres.
    tap_radius_m : float
        Horizontal radius around the spot of a basin's floor under a tap outlet (points within
        ``height_tol_m`` of the floor's height), metres.
    seat_radius_m : float
        Horizontal radius around a seat centre (points within ``height_tol_m`` of the seat's
        height), metres.
    """

    height_tol_m: float = 0.01
    hook_radius_m: float = 0.05
    tap_radius_m: float = 0.06
    seat_radius_m: float = 0.12


def _target_masks(
    cloud: Points3, annotations: SceneAnnotations, radii: TargetRadii
) -> dict[str, NDArray[np.bool_]]:
    masks = {t: np.zeros(len(cloud), dtype=bool) for t in TAGS[1:]}
    for s in annotations.supports:
        if s.kind == "floor":
            continue
        band = np.flatnonzero(np.abs(cloud[:, 2] - s.height_m) <= radii.height_tol_m)
        masks["support"][band[s.contains_xy(cloud[band])]] = True
    for p in (h.point for h in annotations.hooks):
        masks["hook"] |= np.linalg.norm(cloud - p, axis=1) <= radii.hook_radius_m
    for tap in annotations.taps:
        floor_z = annotations.support(tap.basin).height_m
        near = np.linalg.norm(cloud[:, :2] - tap.point[:2], axis=1) <= radii.tap_radius_m
        masks["tap"] |= near & (np.abs(cloud[:, 2] - floor_z) <= radii.height_tol_m)
    for seat in annotations.seats:
        near = np.linalg.norm(cloud[:, :2] - seat.point[:2], axis=1) <= radii.seat_radius_m
        masks["seat"] |= near & (np.abs(cloud[:, 2] - seat.height_m) <= radii.height_tol_m)
    return masks


def sample_test_points(
    cloud: Points3,
    annotations: SceneAnnotations | None,
    counts: Mapping[str, int],
    rng: np.random.Generator,
    radii: TargetRadii | None = None,
) -> tuple[NDArray[np.int64], list[str]]:
    """Draw test points from a scene cloud, uniform and near the annotated targets.

    Parameters
    ----------
    cloud : (n, 3) float64
        Scene cloud, world frame, metres.
    annotations : SceneAnnotations or None
        The scene's annotations; ``None`` draws only uniform points.
    counts : mapping of str to int
        Points wanted per tag (see :data:`TAGS`); a tag with fewer candidates gets them all,
        and what it lacks is drawn uniformly instead.
    rng : numpy.random.Generator
        Source of the draws.
    radii : TargetRadii, optional
        Target neighbourhoods.

    Returns
    -------
    indices : (m,) int64
        Distinct indices into ``cloud``.
    tags : list of str
        Tag of each index.
    """
    radii = TargetRadii() if radii is None else radii
    masks = {} if annotations is None else _target_masks(cloud, annotations, radii)
    return sample_from_masks(len(cloud), masks, counts, rng)


def sample_from_masks(
    n: int,
    masks: Mapping[str, NDArray[np.bool_]],
    counts: Mapping[str, int],
    rng: np.random.Generator,
) -> tuple[NDArray[np.int64], list[str]]:
    """Draw distinct indices per tag from candidate masks, then the rest uniformly.

    Parameters
    ----------
    n : int
        Number of points to draw from.
    masks : mapping of str to (n,) bool
        Candidates of each targeted tag (drawn in the mapping's order).
    counts : mapping of str to int
        Points wanted per tag; ``"uniform"`` is drawn last from every point not yet taken, and
        gets what the targeted tags lacked.
    rng : numpy.random.Generator
        Source of the draws.

    Returns
    -------
    indices : (m,) int64
        Distinct indices.
    tags : list of str
        Tag of each index.
    """
    taken = np.zeros(n, dtype=bool)
    indices: list[int] = []
    tags: list[str] = []
    missing = 0
    for tag in [*(t for t in masks if t != "uniform"), "uniform"]:
        if tag == "uniform":
            want, pool = int(counts.get(tag, 0)) + missing, np.flatnonzero(~taken)
        else:
            want, pool = int(counts.get(tag, 0)), np.flatnonzero(masks[tag] & ~taken)
        k = min(want, len(pool))
        missing += want - k
        pick = rng.choice(pool, size=k, replace=False) if k else np.zeros(0, dtype=np.int64)
        taken[pick] = True
        indices.extend(int(i) for i in pick)
        tags.extend([tag] * k)
    return np.asarray(indices, dtype=np.int64), tags
