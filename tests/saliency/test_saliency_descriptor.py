"""saliency_descriptor: network -> critical points -> votes (given rows only) -> descriptor."""

from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from afford_sim.descriptors.tensor import InteractionTensor, KeypointSet  # noqa: E402
from afford_sim.errors import ConfigError  # noqa: E402
from afford_sim.saliency.dataset import SaliencyDataset  # noqa: E402
from afford_sim.saliency.descriptor import saliency_descriptor  # noqa: E402
from afford_sim.saliency.network import NetworkConfig, SALevel, build_network  # noqa: E402

NET = NetworkConfig(
    n_points=32,
    levels=(SALevel(8, 0.3, 4, (8,)), SALevel(2, 1.0, 4, (8,)), SALevel(0, 0, 0, (16,))),
    fc=(8,), n_outputs=3, dropout=0.0, bn_momentum=0.1,
)  # fmt: skip


def _tensor(name: str, rng: np.random.Generator) -> InteractionTensor:
    pts = rng.uniform(-0.3, 0.3, size=(300, 3))
    vec = np.tile([0.0, 0.0, -0.02], (300, 1)) * rng.uniform(0.5, 2.0, size=(300, 1))
    ks = KeypointSet(pts[:10], vec[:10], np.ones(10), np.arange(10))
    return InteractionTensor(name, "obj", pts, vec, {"weighted": ks, "uniform": ks},
                             np.eye(4), np.zeros(3), 0.8)  # fmt: skip


def test_votes_only_from_the_given_rows(rng: np.random.Generator) -> None:
    torch.manual_seed(0)
    net = build_network(NET).eval()
    tensors = [_tensor("Place", rng), _tensor("Hang", rng)]
    n = 6
    labels = np.zeros((n, 3), np.uint8)
    labels[:3, 0] = 1  # rows 0-2: Place; rows 3-5: Hang
    labels[3:, 1] = 1
    orient = np.where(labels[:, :2] == 1, 0, -1).astype(np.int8)
    data = SaliencyDataset(rng.uniform(-0.3, 0.3, (n, 40, 3)).astype(np.float32), labels, orient,
                           np.zeros((n, 3)), np.zeros(n, np.int64),
                           [("Place", "obj"), ("Hang", "obj")])  # fmt: skip
    desc = saliency_descriptor(net, data, tensors, cell_m=0.05, vote_rows=np.arange(3))
    kept = desc.meta["kept_nodes_per_affordance"]
    assert kept[0] > 0 and kept[1] == 0  # Hang's examples did not vote
    assert desc.meta["vote_examples_per_affordance"] == [3, 0]
    assert set(np.unique(desc.affordance_ids).tolist()) == {0}
    assert desc.n_affordances == 2 and len(desc.counts) == 8 * desc.n_cells
    full = saliency_descriptor(net, data, tensors, cell_m=0.05)
    assert full.meta["kept_nodes_per_affordance"][1] > 0


def test_names_must_match_the_library(rng: np.random.Generator) -> None:
    net = build_network(NET).eval()
    data = SaliencyDataset(np.zeros((1, 40, 3), np.float32), np.zeros((1, 3), np.uint8),
                           np.full((1, 2), -1, np.int8), np.zeros((1, 3)), np.zeros(1, np.int64),
                           [("Place", "obj"), ("Fill", "obj")])  # fmt: skip
    with pytest.raises(ConfigError, match="rebuild the data set"):
        saliency_descriptor(net, data, [_tensor("Place", rng), _tensor("Hang", rng)])
