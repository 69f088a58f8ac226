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

__all__ = ["SAMPLERS", "keypoint_weights", "sample_keypoints", "sample_source_keypoints"]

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


def sample_source_keypoints(
    magnitudes: Array,
    linked: NDArray[np.bool_],
    n_keypoints: int,
    sampler: str,
    share: float,
    rng: np.random.Generator | None = None,
) -> tuple[Indices, Array]:
    """Keypoints and weights of an example with a source (Fill): a fixed share on the source.

    Our addition (``docs/method-notes.md``, "Fill sees its source"). The bisector field is split
    into the points whose provenance vectors end on the scene near the source (``linked``: the
    tap outlet above a container) and the rest (the support under it, the basin's walls). Each
    part is sampled by ``sampler`` and weighted by the usual formula over its own magnitudes;
    ``round(share * n_keypoints)`` keypoints come from the source part and the weights of one
    part are scaled down so that the source part holds ``share`` of the total weight. Without
    this, the weighted sampler keeps only the millimetre vectors under the container's base, and
    a Fill descriptor scores ~0.85 on a bare table.

    Parameters
    ----------
    magnitudes : (k,) float64
        Provenance vector lengths of the (filtered) field, metres.
    linked : (k,) bool
        Field points whose vectors end near the source.
    n_keypoints : int
        Keypoints to keep.
    sampler : {"weighted", "uniform"}
        Sampler run within each part.
    share : float
        Fraction of keypoints and of weight on the source part, in (0, 1).
    rng : numpy.random.Generator, optional
        Source of randomness.

    Returns
    -------
    indices : (n_keypoints,) intp
        Field indices sorted by ascending magnitude.
    weights : (n_keypoints,) float64
        Their weights in [0, 1], in the same order.

    Raises
    ------
    ConfigError
        ``share`` outside (0, 1), or a part with fewer points than its keypoints (the source is
        not seen: enlarge the crop radius and the clipping radius until the bisector reaches it).
    """
    if not 0.0 < share < 1.0:
        raise ConfigError(f"source_share: expected a fraction in (0, 1), found {share}")
    rng = np.random.default_rng() if rng is None else rng
    m = np.asarray(magnitudes, dtype=np.float64)
    mask = np.asarray(linked, dtype=bool)
    n_src = round(share * n_keypoints)
    parts = []
    for part, n_part, what in ((mask, n_src, "near the source"), (~mask, n_keypoints - n_src, "")):
        rows = np.flatnonzero(part)
        if len(rows) < n_part:
            where = what or "away from the source"
            raise ConfigError(
                f"the example has {len(rows)} bisector points {where} but {n_part} keypoints "
                "are needed there; enlarge the crop radius (crop_radius_m, train --crop-radius) "
                "and the clipping radius (clip_scale, --clip-scale) until the bisector reaches "
                "the source, or check that the source lies on the scene object"
            )
        pm = m[rows]
        chosen = rows[sample_keypoints(pm, n_part, sampler, rng)]
        parts.append((chosen, keypoint_weights(m[chosen], float(pm.min()), float(pm.max()))))
    (i_s, w_s), (i_r, w_r) = parts
    total_s, total_r = float(w_s.sum()), float(w_r.sum())
    if total_s > 0 and total_r > 0:
        if total_s / (total_s + total_r) > share:
            w_s = w_s * (share * total_r / ((1.0 - share) * total_s))
        else:
            w_r = w_r * ((1.0 - share) * total_s / (share * total_r))
    idx = np.concatenate([i_s, i_r])
    w = np.concatenate([w_s, w_r])
    order = np.argsort(m[idx], kind="stable")
    return idx[order].astype(np.intp), w[order]
