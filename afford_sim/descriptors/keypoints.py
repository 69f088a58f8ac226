"""Affordance keypoints: the two samplers of the training tool and the keypoint weights.

Spec: ``shared/docs/it-method.md`` §1.5–1.6.

- Weighted sampler: probability ``p_i ∝ 1 - (m_i - m_min) / (m_max - m_min)``; ``2 |IBS|`` i.i.d.
  draws (drawn here as one multinomial, the same distribution), the ``n`` most frequently drawn
  points are kept, ties broken by shorter vector then index (the authors' unstable sort left ties
  arbitrary).
- Uniform sampler: the first ``n`` of a random permutation.
- Both samples are sorted by ascending magnitude (most important first).

Deviation: the authors' weighted sampler normalises magnitudes with the min/max *before* the Place
filter while the weights use the filtered field (§10.8). We use the filtered field for both so that
"weight" has one meaning inside a descriptor.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from afford_sim._typing import Array, Indices
from afford_sim.errors import ConfigError

__all__ = ["SAMPLERS", "keypoint_weights", "sample_keypoints"]

SAMPLERS = ("weighted", "uniform")
"""Names of the keypoint samplers."""


def keypoint_weights(magnitudes: Array, m_min: float, m_max: float) -> Array:
    """Weights ``w = 1 - (m - m_min) / (m_max - m_min)`` clipped to [0, 1].

    Parameters
    ----------
    magnitudes : (k,) float64
        Provenance vector lengths, metres.
    m_min, m_max : float
        Normalisation range, metres (the whole filtered field's extremes).

    Returns
    -------
    weights : (k,) float64
        Weights in [0, 1]; all ones when ``m_max == m_min``.
    """
    span = m_max - m_min
    if span <= 0:
        return np.ones_like(magnitudes)
    return np.clip(1.0 - (magnitudes - m_min) / span, 0.0, 1.0)


def sample_keypoints(
    magnitudes: Array, n_keypoints: int, sampler: str, rng: np.random.Generator | None = None
) -> Indices:
    """Choose keypoint indices of a provenance field.

    Parameters
    ----------
    magnitudes : (k,) float64
        Provenance vector lengths of the (filtered) field, metres.
    n_keypoints : int
        Keypoints to keep (512 in the interaction tensor).
    sampler : {"weighted", "uniform"}
        Which sampler of the training tool to run.
    rng : numpy.random.Generator, optional
        Source of randomness; ``None`` means ``default_rng()``.

    Returns
    -------
    indices : (n_keypoints,) intp
        Field indices sorted by ascending magnitude.

    Raises
    ------
    ConfigError
        Unknown sampler or a field with fewer than ``n_keypoints`` points.
    """
    rng = np.random.default_rng() if rng is None else rng
    m = np.asarray(magnitudes, dtype=np.float64)
    k = len(m)
    if sampler not in SAMPLERS:
        raise ConfigError(f"sampler: expected one of {SAMPLERS}, found {sampler!r}")
    if k < n_keypoints:
        raise ConfigError(
            f"the provenance field has {k} points but {n_keypoints} keypoints were asked for; "
            "sample the query and scene objects more densely or enlarge the clipping radius"
        )
    chosen: NDArray[np.intp]
    if sampler == "uniform":
        chosen = rng.permutation(k)[:n_keypoints].astype(np.intp)
    else:
        p = keypoint_weights(m, float(m.min()), float(m.max()))
        if p.sum() <= 0:
            p = np.ones(k)
        counts = rng.multinomial(2 * k, p / p.sum())
        order = np.lexsort((np.arange(k), m, -counts))
        chosen = order[:n_keypoints].astype(np.intp)
    return chosen[np.argsort(m[chosen], kind="stable")]
