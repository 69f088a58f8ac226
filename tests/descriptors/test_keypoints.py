"""Keypoint samplers and weights."""

from __future__ import annotations

import numpy as np
import pytest

from afford_sim.descriptors.keypoints import (
    SAMPLERS,
    keypoint_weights,
    sample_keypoints,
    sample_source_keypoints,
)
from afford_sim.errors import ConfigError


@pytest.fixture
def magnitudes(rng: np.random.Generator) -> np.ndarray:
    return rng.uniform(0.001, 0.2, size=5000)


@pytest.mark.parametrize("sampler", SAMPLERS)
def test_samplers_return_n_distinct_indices_sorted_by_magnitude(
    magnitudes: np.ndarray, sampler: str
) -> None:
    idx = sample_keypoints(magnitudes, 512, sampler, np.random.default_rng(0))
    assert idx.shape == (512,)
    assert np.issubdtype(idx.dtype, np.integer)
    assert len(np.unique(idx)) == 512
    assert idx.min() >= 0 and idx.max() < len(magnitudes)
    assert np.all(np.diff(magnitudes[idx]) >= 0)


@pytest.mark.parametrize("sampler", SAMPLERS)
def test_samplers_are_seeded(magnitudes: np.ndarray, sampler: str) -> None:
    a = sample_keypoints(magnitudes, 100, sampler, np.random.default_rng(5))
    b = sample_keypoints(magnitudes, 100, sampler, np.random.default_rng(5))
    c = sample_keypoints(magnitudes, 100, sampler, np.random.default_rng(6))
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    assert sample_keypoints(magnitudes, 10, sampler, None).shape == (10,)


def test_weighted_sampler_favours_short_vectors(magnitudes: np.ndarray) -> None:
    rng = np.random.default_rng(1)
    weighted = sample_keypoints(magnitudes, 500, "weighted", rng)
    uniform = sample_keypoints(magnitudes, 500, "uniform", rng)
    # Uniform draws have the field's mean magnitude; weighted draws (p ~ 1 - m/m_max) far less.
    assert magnitudes[uniform].mean() == pytest.approx(magnitudes.mean(), rel=0.1)
    assert magnitudes[weighted].mean() < 0.7 * magnitudes[uniform].mean()
    # The longest vector has probability 0 and is never chosen.
    assert int(magnitudes.argmax()) not in set(weighted.tolist())


def test_weighted_sampler_keeps_the_most_drawn_points() -> None:
    # Two short vectors among long ones: with 2|IBS| draws the short ones are always among the
    # most frequently drawn, so asking for 2 keypoints returns exactly them.
    m = np.r_[np.full(50, 1.0), [0.0, 0.001], np.full(50, 0.999)]
    idx = sample_keypoints(m, 2, "weighted", np.random.default_rng(0))
    np.testing.assert_array_equal(idx, [50, 51])


def test_asking_for_every_point_returns_a_sorted_permutation(magnitudes: np.ndarray) -> None:
    for sampler in SAMPLERS:
        idx = sample_keypoints(magnitudes[:50], 50, sampler, np.random.default_rng(0))
        np.testing.assert_array_equal(np.sort(idx), np.arange(50))
        np.testing.assert_array_equal(idx, np.argsort(magnitudes[:50], kind="stable"))


def test_constant_field_still_samples() -> None:
    idx = sample_keypoints(np.full(30, 0.05), 10, "weighted", np.random.default_rng(0))
    assert len(np.unique(idx)) == 10


def test_too_few_points_is_an_error(magnitudes: np.ndarray) -> None:
    with pytest.raises(ConfigError, match="512 keypoints"):
        sample_keypoints(magnitudes[:100], 512, "uniform")


def test_unknown_sampler_is_an_error(magnitudes: np.ndarray) -> None:
    with pytest.raises(ConfigError, match="sampler"):
        sample_keypoints(magnitudes, 10, "random")


def test_keypoint_weights_formula() -> None:
    m = np.array([0.01, 0.02, 0.03, 0.05, 0.0, 0.09])
    w = keypoint_weights(m, 0.01, 0.05)
    np.testing.assert_allclose(w, [1.0, 0.75, 0.5, 0.0, 1.0, 0.0])  # clipped outside the range
    assert keypoint_weights(m, 0.03, 0.03).tolist() == [1.0] * 6


def test_keypoint_weights_in_unit_range(magnitudes: np.ndarray) -> None:
    w = keypoint_weights(magnitudes, float(magnitudes.min()), float(magnitudes.max()))
    assert w.shape == magnitudes.shape
    assert w.min() == 0.0 and w.max() == 1.0
    assert w[magnitudes.argmin()] == 1.0 and w[magnitudes.argmax()] == 0.0
    # Linear and decreasing in magnitude.
    order = np.argsort(magnitudes)
    assert np.all(np.diff(w[order]) <= 0)
    np.testing.assert_allclose(np.polyfit(magnitudes, w, 1)[0], -1 / np.ptp(magnitudes))


# --- keypoints of an example with a source (Fill) ---------------------------------------------


@pytest.mark.parametrize("sampler", SAMPLERS)
@pytest.mark.parametrize("share", [0.3, 0.5, 0.7])
def test_source_sampling_puts_the_share_of_keypoints_and_weight_on_the_source(
    rng: np.random.Generator, sampler: str, share: float
) -> None:
    # millimetre vectors under a base (many) and 10-20 cm vectors up to a tap (few)
    mags = np.concatenate([rng.uniform(0.001, 0.01, 20000), rng.uniform(0.1, 0.2, 3000)])
    linked = np.arange(len(mags)) >= 20000
    idx, w = sample_source_keypoints(mags, linked, 512, sampler, share, np.random.default_rng(1))
    assert len(np.unique(idx)) == 512 and np.all(np.diff(mags[idx]) >= 0)
    assert linked[idx].sum() == round(share * 512)
    assert np.all((w >= 0) & (w <= 1))
    assert w[linked[idx]].sum() / w.sum() == pytest.approx(share, abs=1e-9)
    # the plain sampler would keep (almost) no source keypoint: that is what this fixes
    assert linked[sample_keypoints(mags, 512, "weighted", np.random.default_rng(1))].sum() < 10


def test_source_sampling_refuses_an_unseen_source(rng: np.random.Generator) -> None:
    mags = rng.uniform(0.001, 0.2, 2000)
    linked = np.zeros(len(mags), dtype=bool)
    linked[:10] = True
    with pytest.raises(ConfigError, match=r"near the source.*crop radius"):
        sample_source_keypoints(mags, linked, 512, "weighted", 0.5, rng)
    with pytest.raises(ConfigError, match="source_share"):
        sample_source_keypoints(mags, ~linked, 512, "weighted", 1.0, rng)
