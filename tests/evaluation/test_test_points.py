"""Test point sampling: uniform plus near annotated targets."""

from __future__ import annotations

import numpy as np

from afford_sim.evaluation import sample_from_masks, sample_test_points


def test_targeted_points_lie_near_their_targets(tiny_room, rng) -> None:
    a = tiny_room.annotations
    cloud = np.concatenate(
        [
            rng.uniform([0, 0, 0], [3, 3, 0.001], (2000, 3)),  # floor
            rng.uniform([1, 1, 0.75], [2, 1.6, 0.751], (300, 3)),  # table top
            a.hooks[0].point + rng.normal(0, 0.02, (50, 3)),
            a.taps[0].point + rng.normal(0, 0.02, (50, 3)),  # the tap's body: not "tap"
            # the basin floor (z = 0.6) under the outlet and away from it
            rng.uniform([2.3, 0.2, 0.6], [2.7, 0.6, 0.6], (200, 3)),
        ]
    )
    counts = {"uniform": 10, "support": 5, "hook": 4, "tap": 3, "seat": 2}
    idx, tags = sample_test_points(cloud, a, counts, rng)
    assert len(idx) == len(set(idx.tolist())) == 24  # no seat in the annotations: 2 more uniform
    assert tags.count("uniform") == 12 and tags.count("hook") == 4
    hook = idx[np.array(tags) == "hook"]
    assert np.all(np.linalg.norm(cloud[hook] - a.hooks[0].point, axis=1) <= 0.05)
    tap = idx[np.array(tags) == "tap"]
    assert len(tap) == 3
    assert np.all(np.linalg.norm(cloud[tap, :2] - a.taps[0].point[:2], axis=1) <= 0.06)
    assert np.all(np.abs(cloud[tap, 2] - 0.6) <= 0.01)
    support = idx[np.array(tags) == "support"]
    z = cloud[support, 2]
    assert np.all((np.abs(z - 0.75) <= 0.01) | (np.abs(z - 0.6) <= 0.01))  # table or basin
    again, _ = sample_test_points(cloud, a, counts, np.random.default_rng(20240607))
    first, _ = sample_test_points(cloud, a, counts, np.random.default_rng(20240607))
    assert again.tolist() == first.tolist()


def test_sample_from_masks_falls_back_to_uniform(rng) -> None:
    mask = np.zeros(10, dtype=bool)
    mask[:2] = True
    idx, tags = sample_from_masks(10, {"a": mask}, {"a": 5, "uniform": 1}, rng)
    assert sorted(idx[:2].tolist()) == [0, 1] and tags == ["a", "a"] + ["uniform"] * 4
    assert sample_from_masks(0, {}, {"uniform": 3}, rng)[0].shape == (0,)
