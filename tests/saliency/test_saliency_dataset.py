"""Labelling predictions and cutting crops (§5.1) on small synthetic scenes."""

from __future__ import annotations

import numpy as np
import pytest

from afford_sim.errors import ConfigError, ShapeError
from afford_sim.saliency.dataset import (
    DatasetConfig,
    build_examples,
    concatenate_datasets,
    label_predictions,
    split_mask,
)

NAMES = [("Place", "bowl"), ("Hang", "mug")]


def _scores() -> tuple[np.ndarray, np.ndarray]:
    # 6 test points, 2 affordances, 8 orientations
    s = np.zeros((6, 2, 8))
    s[0, 0, 3] = 0.9
    s[1, 0, 1] = 0.6
    s[2, 0, 0] = 0.55
    s[3, 1, 5] = 0.8
    s[4, 0, 2] = 0.95  # too low: below the height bound
    tp = np.array([[0, 0, 1.0], [1, 0, 1], [2, 0, 1], [3, 0, 1], [4, 0, 0.1], [5, 0, 1]])
    return s, tp


def test_labels_positive_quartile_orientation_background() -> None:
    s, tp = _scores()
    lab = label_predictions(s, tp, floor_z=0.0, config=DatasetConfig())
    # Place accepted at 0, 1, 2 (not 4: too low); 75th percentile of (0.9, 0.6, 0.55) = 0.75
    assert lab.positive[:, 0].tolist() == [True, False, False, False, False, False]
    assert lab.positive[:, 1].tolist() == [False, False, False, True, False, False]
    assert lab.orientation[0, 0] == 3 and lab.orientation[3, 1] == 5
    assert lab.orientation[1, 0] == -1
    assert lab.background.tolist() == [False, False, False, False, False, True]


def test_labels_shape_error() -> None:
    with pytest.raises(ShapeError, match="scores"):
        label_predictions(np.zeros((3, 2)), np.zeros((3, 3)), 0.0)


def test_build_examples_crops_centred_counts(rng: np.random.Generator) -> None:
    s, tp = _scores()
    scene = np.repeat(tp, 400, axis=0) + rng.normal(scale=0.05, size=(2400, 3))
    cfg = DatasetConfig(n_points=64, crop_radius_m=0.3)
    lab = label_predictions(s, tp, 0.0, cfg)
    data = build_examples(scene, tp, lab, NAMES, cfg, np.random.default_rng(0), scene_id=2)
    assert data.points.shape == (3, 64, 3) and data.points.dtype == np.float32
    # rarest first (both have one), then one background example (mean of 1 and 1)
    assert data.labels.tolist() == [[1, 0, 0], [0, 1, 0], [0, 0, 1]]
    assert data.orientations.tolist() == [[3, -1], [-1, 5], [-1, -1]]
    assert np.all(np.linalg.norm(data.points, axis=2) <= 0.3 + 1e-6)  # centred on the point
    assert np.allclose(data.test_points[0], tp[0])
    assert data.scene_ids.tolist() == [2, 2, 2]
    again = build_examples(scene, tp, lab, NAMES, cfg, np.random.default_rng(0), scene_id=2)
    assert np.array_equal(again.points, data.points)  # seeded


def test_small_crops_are_skipped(rng: np.random.Generator) -> None:
    s, tp = _scores()
    lab = label_predictions(s, tp, 0.0)
    data = build_examples(tp, tp, lab, NAMES, DatasetConfig(n_points=64), rng)
    assert len(data) == 0 and data.points.shape == (0, 64, 3)


def test_concatenate_and_split(rng: np.random.Generator) -> None:
    s, tp = _scores()
    scene = np.repeat(tp, 50, axis=0) + rng.normal(scale=0.02, size=(300, 3))
    cfg = DatasetConfig(n_points=16, crop_radius_m=0.2)
    part = build_examples(scene, tp, label_predictions(s, tp, 0.0, cfg), NAMES, cfg, rng)
    both = concatenate_datasets([part, part], {"x": 1})
    assert len(both) == 2 * len(part) and both.meta == {"x": 1}
    m = split_mask(10, 0.2, np.random.default_rng(0))
    assert m.sum() == 2
    with pytest.raises(ConfigError):
        split_mask(10, 1.5, rng)
    with pytest.raises(ConfigError):
        concatenate_datasets([])


def test_truth_labels_every_accepted_point_with_its_central_yaw() -> None:
    from afford_sim.saliency.dataset import label_truth

    truth = np.zeros((4, 2, 8), dtype=bool)
    truth[0, 0, [7, 0, 1]] = True  # a run wrapping past 0: its centre is 0
    truth[1, 0, [2, 3, 4, 5, 6]] = True  # centre 4
    truth[1, 1, [1, 5, 6]] = True  # longest run 5-6: centre 5
    truth[2, 0, :] = True  # too low: below the height bound
    tp = np.array([[0, 0, 1.0], [1, 0, 1], [2, 0, 0.1], [3, 0, 1]])
    lab = label_truth(truth, tp, floor_z=0.0)
    assert lab.positive.tolist() == [[True, False], [True, True], [False, False], [False, False]]
    assert lab.orientation[0, 0] == 0 and lab.orientation[1, 0] == 4
    assert lab.orientation[1, 1] == 5 and lab.orientation[0, 1] == -1
    # no percentile cut: the truth is not a score, every accepted point is a positive
    assert lab.score[1, 0] == pytest.approx(5 / 8)
    assert lab.background.tolist() == [False, False, False, True]


def test_truth_labels_refuse_scores() -> None:
    from afford_sim.saliency.dataset import label_truth

    with pytest.raises(ShapeError, match="bool array"):
        label_truth(np.zeros((2, 1, 8)), np.zeros((2, 3)), 0.0)
