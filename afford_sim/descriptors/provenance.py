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

__all__ = ["compute_provenance_vectors", "place_filter_mask"]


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
