"""Provenance vectors: from each bisector point to its nearest scene point.

Spec: ``shared/docs/it-method.md`` §1.4. The nearest neighbour is searched in the scene crop
``{s : |s - a| <= r_c}`` around the anchor ``a`` with ``r_c = 0.5 * diag(bbox(Q))``. The authors'
notes (§10.6) flag this crop as a possible bug because far bisector points get vectors to the
crop's edge; we keep it on purpose, because the detector searches nearest neighbours in exactly
the same crop about the test point, so training and test vectors are computed alike and the
training configuration scores 1.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from afford_sim._checks import check_points
from afford_sim._typing import Points3, Vector3
from afford_sim.errors import ConfigError

__all__ = [
    "ANCHOR_NORMAL_KEYPOINTS",
    "compute_provenance_vectors",
    "estimate_anchor_normal",
    "place_filter_mask",
]

ANCHOR_NORMAL_KEYPOINTS = 32
"""Keypoints nearest the anchor whose vectors estimate the anchor's surface normal."""
_MIN_LENGTH_M = 1e-12
"""Shorter vectors are not normalised (numerical guard, metres)."""


def compute_provenance_vectors(
    bisector_points: Points3, scene_points: Points3, anchor: Vector3, crop_radius_m: float
) -> Points3:
    """Vectors from bisector points to their nearest scene point inside the anchor crop.

    Parameters
    ----------
    bisector_points : (k, 3) float64
        Bisector points, scene frame, metres.
    scene_points : (n, 3) float64
        Scene object points, scene frame, metres.
    anchor : (3,) float64
        Anchor point, scene frame, metres.
    crop_radius_m : float
        Radius of the scene crop about the anchor, metres.

    Returns
    -------
    vectors : (k, 3) float64
        ``NN(u) - u`` for each bisector point ``u``, metres (not normalised).

    Raises
    ------
    ConfigError
        If no scene point lies inside the crop.
    """
    u = check_points(bisector_points, "bisector_points")
    s = check_points(scene_points, "scene_points", min_count=1)
    a = np.asarray(anchor, dtype=np.float64)
    crop = s[((s - a) ** 2).sum(axis=1) <= crop_radius_m**2]
    if len(crop) == 0:
        raise ConfigError(
            f"anchor: no scene point lies within {crop_radius_m:.4f} m of the anchor {a.tolist()}; "
            "put the anchor on the scene object's surface"
        )
    _, idx = cKDTree(crop).query(u, k=1)
    return np.asarray(crop[idx] - u, dtype=np.float64)


def place_filter_mask(vectors: Points3) -> np.ndarray:
    """Keep mask of the Place filter: drop vectors whose nearest scene point lies above.

    Parameters
    ----------
    vectors : (k, 3) float64
        Provenance vectors in a z-up frame, metres.

    Returns
    -------
    keep : (k,) bool
        True where ``v_z <= 0`` (the authors test ``v_z > 0`` for deletion, threshold 0).
    """
    return np.asarray(vectors[:, 2] <= 0.0)


def estimate_anchor_normal(points_anchor: Points3, vectors: Points3) -> Vector3:
    """Estimate the scene surface normal at the anchor from keypoints and their vectors.

    The provenance vectors of the keypoints nearest the anchor point from the bisector onto the
    scene surface next to the contact, so their negated mean direction is the surface normal,
    oriented towards the query object (``+z`` for Place on a table and Fill on a basin floor).

    Parameters
    ----------
    points_anchor : (k, 3) float64
        Keypoints, anchor frame at orientation 0, metres.
    vectors : (k, 3) float64
        Their provenance vectors, anchor frame, metres.

    Returns
    -------
    normal : (3,) float64
        Unit normal from the :data:`ANCHOR_NORMAL_KEYPOINTS` keypoints nearest the anchor;
        ``+z`` when the vectors cancel out (or there are none).
    """
    pts = np.asarray(points_anchor, dtype=np.float64).reshape(-1, 3)
    vec = np.asarray(vectors, dtype=np.float64).reshape(-1, 3)
    near = np.argsort(np.einsum("ij,ij->i", pts, pts))[:ANCHOR_NORMAL_KEYPOINTS]
    lengths = np.maximum(np.linalg.norm(vec[near], axis=1, keepdims=True), _MIN_LENGTH_M)
    n = -(vec[near] / lengths).mean(axis=0) if len(near) else np.zeros(3)
    length = float(np.linalg.norm(n))
    return np.asarray(n / length) if length > 0 else np.array([0.0, 0.0, 1.0])
