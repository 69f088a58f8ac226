"""m-PointNet++: shapes, a tiny network that overfits, and critical points that attain the max."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

torch = pytest.importorskip("torch")

from afford_sim.errors import ConfigError  # noqa: E402
from afford_sim.saliency.network import (  # noqa: E402
    SMALL_NETWORK,
    NetworkConfig,
    SALevel,
    build_network,
    saliency_loss,
)

TINY = NetworkConfig(
    n_points=64,
    levels=(SALevel(16, 0.5, 8, (16, 16)), SALevel(4, 1.0, 8, (32,)), SALevel(0, 0, 0, (64,))),
    fc=(32,),
    n_outputs=4,
    dropout=0.0,
    bn_momentum=0.1,
)


def _shapes(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    """n clouds: plane / line / sphere / box-corner, labels multi-hot over 4 slots."""
    clouds, labels = [], []
    for i in range(n):
        k = i % 4
        u = rng.uniform(-1, 1, size=(64, 3))
        if k == 0:
            u[:, 2] = 0.0
        elif k == 1:
            u[:, 1:] = 0.0
        elif k == 2:
            u /= np.linalg.norm(u, axis=1, keepdims=True)
        else:
            u = np.abs(u)
        clouds.append(0.5 * u)
        lab = np.zeros(4)
        lab[k] = 1
        if k == 3:
            lab[0] = 1  # a multi-label example
        labels.append(lab)
    return np.array(clouds, np.float32), np.array(labels, np.float32)


def test_tiny_network_overfits_16_examples(rng: np.random.Generator) -> None:
    torch.manual_seed(0)
    net = build_network(TINY)
    x, y = (torch.from_numpy(a) for a in _shapes(rng, 16))
    opt = torch.optim.Adam(net.parameters(), lr=1e-2)
    net.train()
    for _ in range(80):
        opt.zero_grad()
        loss = saliency_loss(net, net(x), y, 1e-4)
        loss.backward()
        opt.step()
    net.eval()
    with torch.no_grad():
        pred = torch.sigmoid(net(x)) > 0.5
    assert (pred == (y > 0.5)).float().mean() > 0.95


def test_forward_shapes_small_network() -> None:
    torch.manual_seed(0)
    net = build_network(SMALL_NETWORK).eval()
    x = torch.randn(2, 512, 3) * 0.3
    logits, crit = net.forward_critical(x)
    assert logits.shape == (2, 86)
    assert crit.shape == (2, 128, 64)
    assert int(crit.min()) >= 0 and int(crit.max()) < 512


def test_critical_points_attain_the_channel_max(rng: np.random.Generator) -> None:
    torch.manual_seed(1)
    net = build_network(TINY).eval()
    xyz = rng.uniform(-1, 1, size=(1, 64, 3)).astype(np.float32)
    x = torch.from_numpy(xyz)
    with torch.no_grad():
        _, crit = net.forward_critical(x)
        centres_idx = __import__("afford_sim.saliency.ops", fromlist=["x"]).farthest_point_sample(
            x, 16
        )[0].numpy()
        tree = cKDTree(xyz[0].astype(np.float64))
        mlp = net.sa[0].mlp
        for j, c in enumerate(centres_idx):
            centre = xyz[0, c]
            ball = sorted(tree.query_ball_point(centre.astype(np.float64), 0.5))[:8]
            rel = torch.from_numpy(xyz[0, ball] - centre).T[None, :, None, :]  # (1, 3, 1, m)
            feats = mlp(rel)[0, :, 0, :].numpy()  # (channels, m): every ball member's features
            best = feats.max(axis=1)
            for ch in range(feats.shape[0]):
                i = int(crit[0, j, ch])
                assert i in ball
                assert feats[ch, ball.index(i)] == pytest.approx(best[ch], abs=1e-6)


def test_config_round_trip_and_errors() -> None:
    assert NetworkConfig.from_dict(SMALL_NETWORK.to_dict()) == SMALL_NETWORK
    with pytest.raises(ConfigError, match="group"):
        NetworkConfig(levels=(SALevel(8, 0.2, 4, (8,)), SALevel(4, 0.4, 4, (8,))))
    with pytest.raises(ConfigError, match="malformed"):
        NetworkConfig.from_dict({"levels": []})


def test_missing_torch_raises_dependency_error(monkeypatch: pytest.MonkeyPatch) -> None:
    import sys

    from afford_sim.errors import DependencyNotInstalled
    from afford_sim.saliency._torch import require_torch

    monkeypatch.setitem(sys.modules, "torch", None)
    with pytest.raises(DependencyNotInstalled, match=r"pip install torch==2\.13\.0"):
        require_torch()


def test_importing_the_subpackage_does_not_import_torch() -> None:
    import subprocess
    import sys

    code = ("import sys, afford_sim.saliency, afford_sim.saliency.dataset, "
            "afford_sim.saliency.backprojection, afford_sim.commands.saliency; "
            "assert 'torch' not in sys.modules, 'torch imported'")  # fmt: skip
    subprocess.run([sys.executable, "-c", code], check=True)
