"""Ranking after the detector's free-space check (``eval_detection.py --free-space``)."""

from __future__ import annotations

import numpy as np

from afford_sim.descriptors.agglomeration import AgglomerationConfig, agglomerate
from afford_sim.descriptors.tensor import TensorConfig, compute_interaction_tensor, place_on_anchor
from afford_sim.evaluation.scoring import score_agglomerated
from afford_sim.geometry.neighbours import SceneIndex
from afford_sim.geometry.primitives import bowl_mesh, box_mesh
from afford_sim.geometry.sampling import sample_surface

TABLE = box_mesh([-0.4, -0.4, -0.04], [0.4, 0.4, 0.0])


def test_placements_inside_clutter_score_zero_and_free_ones_keep_their_score() -> None:
    rng = np.random.default_rng(3)
    q = sample_surface(bowl_mesh(), 4_000, rng).points
    s = sample_surface(TABLE, 15_000, rng).points
    tensor = compute_interaction_tensor(q, s, place_on_anchor(q, np.zeros(3)), np.zeros(3),
                                        affordance="Place", object_name="bowl",
                                        config=TensorConfig(n_keypoints=64), rng=rng)  # fmt: skip
    desc = agglomerate([tensor], AgglomerationConfig(cell_m=0.01))
    floor = sample_surface(TABLE, 20_000, rng).points
    # a dense block where a bowl at the first test point would be, nothing at the second
    block = rng.uniform([-0.06, -0.06, 0.005], [0.06, 0.06, 0.04], size=(4_000, 3))
    index = SceneIndex(np.concatenate([floor, block]))
    points = np.array([[0.0, 0.0, 0.0], [0.25, 0.25, 0.0]])
    names = ["Place-bowl", "Place-mug"]  # the descriptor has no mug: it scores 0 either way
    raw = score_agglomerated(index, points, desc, names)
    checked = score_agglomerated(index, points, desc, names, free_space_min_points=5)
    assert raw[0, 0].max() > 0.05 and raw[1, 0].max() > 0.5  # both score without the check
    np.testing.assert_array_equal(checked[0], 0.0)  # every yaw of the first is blocked
    np.testing.assert_array_equal(checked[1], raw[1])  # the free one is untouched
    np.testing.assert_array_equal(raw[:, 1], 0.0)
