"""Keypoint agreement scores: the authors' code formula and the paper's Eq. 1."""

from __future__ import annotations

import numpy as np
import pytest

from afford_sim.descriptors.scoring import SCORE_KINDS, entry_terms, normaliser
from afford_sim.errors import ConfigError

V = np.array([[0.0, 0.0, -0.01]])  # a 1 cm provenance vector


def _code(t: np.ndarray, w: float, alpha: float = 0.4) -> float:
    return float(entry_terms(t, V, np.array([w]), alpha=alpha, kind="code")[0])


def test_code_score_is_the_weight_for_a_perfect_match() -> None:
    for w in (0.0, 0.3, 1.0):
        assert _code(V, w) == pytest.approx(w)
    terms = entry_terms(V, V, np.array([0.7]), alpha=0.4, kind="code")
    assert terms.sum() / normaliser(np.array([0.7]), kind="code") == pytest.approx(1.0)


def test_code_score_hand_value() -> None:
    # Delta = |t - v| / |v| = 0.5; sigma = 0.4 (1 + 0.5) = 0.6.
    t = V + np.array([0.005, 0.0, 0.0])
    assert _code(t, 0.5) == pytest.approx(0.5 * np.exp(-(0.5**2) / (2 * 0.6**2)))


def test_code_score_decreases_with_delta() -> None:
    deltas = np.linspace(0, 3, 31)
    tests = V + deltas[:, None] * np.array([0.01, 0.0, 0.0])
    terms = entry_terms(tests, V, np.array([0.8]), alpha=0.4, kind="code")
    assert np.all(np.diff(terms) < 0)
    # Only the relative error counts: the same Delta in any direction scores the same.
    side = entry_terms(V + np.array([0.0, 0.01, 0.0]), V, np.array([0.8]), alpha=0.4, kind="code")
    down = entry_terms(V + np.array([0.0, 0.0, -0.01]), V, np.array([0.8]), alpha=0.4, kind="code")
    np.testing.assert_allclose(side, terms[10])
    np.testing.assert_allclose(down, terms[10])


def test_code_tolerance_grows_with_weight() -> None:
    # At fixed Delta the relative term c / w = exp(-Delta^2 / (2 sigma^2)) grows with w because
    # sigma = alpha (1 + w): heavy keypoints are judged more leniently (the code, not the paper).
    t = V + np.array([0.01, 0.0, 0.0])  # Delta = 1
    rel = [_code(t, w) / w for w in (0.1, 0.5, 1.0)]
    assert rel[0] < rel[1] < rel[2]
    # ... and with alpha.
    assert _code(t, 0.5, alpha=0.2) < _code(t, 0.5, alpha=0.8)


def test_paper_score_is_normalised_to_one_at_delta_zero() -> None:
    w = np.array([0.2, 0.5, 1.0, 0.0])
    v = np.repeat(V, 4, axis=0)
    perfect = entry_terms(v, v, w, alpha=0.4, kind="paper")
    assert perfect.sum() / normaliser(w, kind="paper") == pytest.approx(1.0)
    # 1 / w at Delta = 0 (the paper's 1/(sqrt(2 pi) w) without the constant) and 0 where w = 0.
    np.testing.assert_allclose(perfect, [5.0, 2.0, 1.0, 0.0])
    assert normaliser(w, kind="paper") == pytest.approx(8.0)
    off = entry_terms(v + np.array([0.005, 0.0, 0.0]), v, w, alpha=0.4, kind="paper")
    assert np.all(off[:3] < perfect[:3])
    # Variance proportional to w^2: Delta = 0.5 with w = 0.5 gives exp(-0.5) / 0.5.
    assert off[1] == pytest.approx(np.exp(-0.5) / 0.5)


def test_terms_accept_any_leading_batch_shape(rng: np.random.Generator) -> None:
    v = rng.normal(size=(16, 3))
    w = rng.uniform(size=16)
    t = rng.normal(size=(2, 3, 16, 3))
    for kind in SCORE_KINDS:
        terms = entry_terms(t, v, w, alpha=0.4, kind=kind)
        assert terms.shape == (2, 3, 16)
        np.testing.assert_allclose(terms[1, 2], entry_terms(t[1, 2], v, w, alpha=0.4, kind=kind))


def test_code_normaliser_is_the_weight_sum() -> None:
    assert normaliser(np.array([0.2, 0.3, 0.0]), kind="code") == pytest.approx(0.5)
    assert normaliser(np.zeros(0), kind="code") == 0.0


def test_zero_length_reference_vector_does_not_divide_by_zero() -> None:
    terms = entry_terms(np.zeros((1, 3)), np.zeros((1, 3)), np.array([1.0]), alpha=0.4, kind="code")
    assert terms[0] == pytest.approx(1.0)


@pytest.mark.parametrize("kind", ["Code", "gaussian", ""])
def test_unknown_kind_is_an_error(kind: str) -> None:
    with pytest.raises(ConfigError, match="score"):
        entry_terms(V, V, np.ones(1), alpha=0.4, kind=kind)
    with pytest.raises(ConfigError, match="score"):
        normaliser(np.ones(1), kind=kind)
