"""Keypoint agreement scores of the interaction tensor.

Spec: ``shared/docs/it-method.md`` §2.4 (code) and §9 (paper). For a descriptor entry with
provenance vector ``v`` (rotated to the row's orientation), weight ``w`` and test vector ``t``:

``Delta = |t - v| / |v|``

- ``"code"`` (default, the authors' CUDA kernel): ``c = w exp(-Delta^2 / (2 sigma^2))`` with
  ``sigma = alpha (1 + w)``, aggregated as ``sum(c) / sum(w)`` in [0, 1].
- ``"paper"`` (Eq. 1): ``(1/N) sum 1/(sqrt(2 pi) w) exp(-Delta^2 / (2 w^2))``. That value has no
  fixed range, so we divide it by its value at ``Delta = 0`` (our normalisation, not the paper's)
  to give 1 for a perfect match and make ``threshold`` meaningful for both kinds. Entries with
  ``w = 0`` (the longest vector of a field) have a zero-width Gaussian and are left out.
"""

from __future__ import annotations

import numpy as np

from afford_sim._typing import Array
from afford_sim.errors import ConfigError

__all__ = ["SCORE_KINDS", "entry_terms", "normaliser"]

SCORE_KINDS = ("code", "paper")
"""Names of the score formulas."""

_MIN_MAGNITUDE_M = 1e-12
"""Floor on ``|v|`` in ``Delta`` (a bisector point never coincides with a scene point)."""


def _check_kind(kind: str) -> None:
    if kind not in SCORE_KINDS:
        raise ConfigError(f"score: expected one of {SCORE_KINDS}, found {kind!r}")


def entry_terms(
    test_vectors: Array, ref_vectors: Array, weights: Array, *, alpha: float, kind: str
) -> Array:
    """Per-entry score contributions.

    Parameters
    ----------
    test_vectors : (..., n, 3) float64
        Test vectors ``t`` (placed keypoint to nearest scene point), metres; any leading batch
        shape.
    ref_vectors : (n, 3) float64
        Provenance vectors rotated to each entry's orientation, metres.
    weights : (n,) float64
        Entry weights in [0, 1].
    alpha : float
        Base tolerance of the code's score (0.4).
    kind : {"code", "paper"}
        Which formula.

    Returns
    -------
    terms : (..., n) float64
        ``w exp(...)`` for "code"; ``exp(...)/w`` for "paper" (0 where ``w == 0``).
    """
    _check_kind(kind)
    mag = np.maximum(np.linalg.norm(ref_vectors, axis=-1), _MIN_MAGNITUDE_M)
    diff = test_vectors - ref_vectors
    delta2 = np.einsum("...i,...i->...", diff, diff) / mag**2
    if kind == "code":
        sigma = alpha * (1.0 + weights)
        return np.asarray(weights * np.exp(-delta2 / (2.0 * sigma**2)))
    positive = weights > 0
    safe_w = np.where(positive, weights, 1.0)
    return np.asarray(np.where(positive, np.exp(-delta2 / (2.0 * safe_w**2)) / safe_w, 0.0))


def normaliser(weights: Array, *, kind: str) -> float:
    """Sum that maps an aggregate of :func:`entry_terms` to [0, 1].

    Parameters
    ----------
    weights : (n,) float64
        Weights of the entries of one (affordance, orientation) group.
    kind : {"code", "paper"}
        Which formula.

    Returns
    -------
    total : float
        ``sum(w)`` for "code"; ``sum(1/w)`` over ``w > 0`` for "paper" (the value at Delta = 0).
    """
    _check_kind(kind)
    w = np.asarray(weights, dtype=np.float64)
    if kind == "code":
        return float(w.sum())
    return float((1.0 / w[w > 0]).sum())
