"""Free-space check of a detection: the placed query object must not cut through the scene.

This is **our addition** to the interaction tensor, not part of the authors' method. The iT
score is dominated by the dense keypoints next to the contact (under a bowl, say), so a bowl
under a shelf board lower than the bowl still scores about 0.5, like a free table. Users asking
"can I put the bowl here?" expect such a spot to be rejected, so detection (by default) also
checks that no scene point lies where the object's surface would be.

At training time the object's surface is voxelised in the anchor frame (cell ``voxel_m``); cells
that the training scene object also occupies (the example's contact, e.g. the table under the
bowl or the hook through a handle), dilated by ``contact_dilation`` cells, are allowed. The rest
are *blocked*. A detection at test point ``p`` and orientation ``o`` is rejected when at least
``free_space_min_points`` scene points (:data:`FREE_SPACE_MIN_POINTS`, 5) fall into blocked cells
of the object placed there. Scores are not changed; only the accepted set is.
``DetectionConfig(free_space=False)`` (CLI ``--no-free-space``) reproduces the authors' acceptance
exactly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from afford_sim._typing import Points3, Rotation, Vector3
from afford_sim.errors import ConfigError

__all__ = [
    "FREE_SPACE_MIN_POINTS",
    "FreeSpaceConfig",
    "blocked_reach_m",
    "blocked_voxels",
    "count_blocking_points",
    "voxel_keys",
]

FREE_SPACE_MIN_POINTS = 5
"""Scene points inside an object's blocked voxels that reject a placement, single and multi.

Ours: the authors' code has no free-space check (``it-method.md`` §2.4 accepts on the score
alone), so neither it nor the spec gives a number. 3 was the first choice; with the 2-voxel
contact band, 5 keeps placements on flat but uneven kitchen5 counter tops (a few scan points
1.0-1.5 cm above the test point) while the overhang of the demo room is still rejected.
"""

_OFFSET = 1 << 20
_SPAN = 1 << 21


@dataclass(frozen=True)
class FreeSpaceConfig:
    """Parameters of the free-space voxels built at training time.

    Attributes
    ----------
    voxel_m : float
        Voxel edge, metres (0.005).
    contact_dilation : int
        Cells of dilation (26-neighbourhood) around the training scene's cells that stay allowed,
        so a support up to about a centimetre off (scan noise, uneven tops) still counts as
        contact (2).
    """

    voxel_m: float = 0.005
    contact_dilation: int = 2

    def __post_init__(self) -> None:
        if not self.voxel_m > 0:
            raise ConfigError(f"voxel_m: expected > 0 metres, found {self.voxel_m}")
        if self.contact_dilation < 0:
            raise ConfigError(f"contact_dilation: expected >= 0, found {self.contact_dilation}")


def _cells(points: Points3, voxel_m: float) -> NDArray[np.int64]:
    return np.floor(points / voxel_m).astype(np.int64)


def voxel_keys(cells: NDArray[np.int64]) -> NDArray[np.int64]:
    """Encode integer voxel coordinates as one int64 key each.

    Parameters
    ----------
    cells : (n, 3) int64
        Voxel coordinates (each within +-2**20).

    Returns
    -------
    keys : (n,) int64
        Keys, equal exactly when the cells are equal.
    """
    c = cells + _OFFSET
    return np.asarray((c[:, 0] * _SPAN + c[:, 1]) * _SPAN + c[:, 2], dtype=np.int64)


def blocked_voxels(
    query_points_anchor: Points3,
    scene_points_anchor: Points3,
    config: FreeSpaceConfig | None = None,
) -> NDArray[np.int64]:
    """Voxels of the object's surface that the example's scene object does not touch.

    Parameters
    ----------
    query_points_anchor : (n_q, 3) float64
        Placed query object points, anchor frame, metres.
    scene_points_anchor : (n_s, 3) float64
        Training scene object points, anchor frame, metres.
    config : FreeSpaceConfig, optional
        Voxel size and contact dilation.

    Returns
    -------
    cells : (m, 3) int64
        Blocked voxel coordinates (sorted by key).
    """
    config = FreeSpaceConfig() if config is None else config
    h = config.voxel_m
    obj_keys = np.unique(voxel_keys(_cells(query_points_anchor, h)))
    lo = query_points_anchor.min(axis=0) - (config.contact_dilation + 1) * h
    hi = query_points_anchor.max(axis=0) + (config.contact_dilation + 1) * h
    near = np.all((scene_points_anchor >= lo) & (scene_points_anchor <= hi), axis=1)
    contact = np.unique(_cells(scene_points_anchor[near], h), axis=0)
    d = config.contact_dilation
    if len(contact) and d > 0:
        steps = np.arange(-d, d + 1)
        shifts = np.stack(np.meshgrid(steps, steps, steps, indexing="ij"), -1).reshape(-1, 3)
        contact = (contact[:, None, :] + shifts[None]).reshape(-1, 3)
    allowed = np.unique(voxel_keys(contact)) if len(contact) else np.zeros(0, np.int64)
    blocked = obj_keys[~np.isin(obj_keys, allowed)]
    c = np.stack([blocked // (_SPAN * _SPAN), (blocked // _SPAN) % _SPAN, blocked % _SPAN], 1)
    return np.asarray(c - _OFFSET, dtype=np.int64)


def blocked_reach_m(blocked: NDArray[np.int64], voxel_m: float) -> float:
    """Distance from the anchor to the farthest corner of the blocked voxels, metres.

    Every point inside a blocked voxel lies within this distance of the anchor, so a crop of
    this radius holds every point :func:`count_blocking_points` can count.

    Parameters
    ----------
    blocked : (m, 3) int64
        Blocked voxel coordinates from :func:`blocked_voxels`.
    voxel_m : float
        Voxel edge used for ``blocked``, metres.

    Returns
    -------
    reach : float
        Metres; 0 when there is no blocked voxel.
    """
    if len(blocked) == 0:
        return 0.0
    corners = np.abs(blocked.astype(np.float64)) + 1.0
    return float(np.linalg.norm(corners * voxel_m, axis=1).max())


def count_blocking_points(
    blocked: NDArray[np.int64],
    scene_points: Points3,
    point: Vector3,
    rotation: Rotation,
    voxel_m: float,
) -> int:
    """Scene points inside the blocked voxels of an object placed at a test point.

    Parameters
    ----------
    blocked : (m, 3) int64
        Blocked voxel coordinates from :func:`blocked_voxels`.
    scene_points : (n, 3) float64
        Scene points near the test point, world frame, metres.
    point : (3,) float64
        Test point (the anchor's position), world frame, metres.
    rotation : (3, 3) float64
        World rotation of the anchor frame at the detection's orientation.
    voxel_m : float
        Voxel edge used for ``blocked``, metres.

    Returns
    -------
    count : int
        Number of scene points that would lie inside the object's surface cells.
    """
    if len(blocked) == 0 or len(scene_points) == 0:
        return 0
    local = (scene_points - point) @ rotation
    keys = voxel_keys(_cells(local, voxel_m))
    return int(np.isin(keys, voxel_keys(blocked)).sum())
