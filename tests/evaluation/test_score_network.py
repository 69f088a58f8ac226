"""The saliency network alone as a detector (the paper's m-PointNet++ row of the evaluation)."""

from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from afford_sim.evaluation.detectors import score_network  # noqa: E402
from afford_sim.saliency.network import NetworkConfig, SALevel, build_network  # noqa: E402

NET = NetworkConfig(
    n_points=32,
    levels=(SALevel(8, 0.5, 4, (8,)), SALevel(2, 1.0, 4, (8,)), SALevel(0, 0, 0, (16,))),
    fc=(8,), n_outputs=3, dropout=0.2, bn_momentum=0.1,
)  # fmt: skip
PAYLOAD = {"names": [["Place", "bowl"], ["Hang", "mug"]]}


def test_each_affordance_gets_its_own_output_at_every_orientation() -> None:
    torch.manual_seed(0)
    net = build_network(NET).eval()
    rng = np.random.default_rng(0)
    cloud = rng.uniform(-1, 1, (3000, 3))
    tp = cloud[:5]
    a = score_network(cloud, tp, net, PAYLOAD, ["Hang-mug", "Sit-chair", "Place-bowl"],
                      np.random.default_rng(1), 0.5)  # fmt: skip
    b = score_network(cloud, tp, net, PAYLOAD, ["Place-bowl"], np.random.default_rng(1), 0.5)
    assert a.shape == (5, 3, 8)
    assert np.all(a == a[:, :, :1])  # the network predicts no orientation
    assert not a[:, 1].any()  # an affordance the network does not know scores 0
    np.testing.assert_array_equal(a[:, 2], b[:, 0])  # the same crops, the same column
    assert np.all((a[:, [0, 2]] > 0) & (a[:, [0, 2]] < 1))
    assert not np.array_equal(a[:, 0], a[:, 2])  # two outputs, not one
