"""Training: seeded determinism, resume after interruption, held-out metrics, file checks."""

from __future__ import annotations

import pickle
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from afford_sim.errors import ConfigError, FileFormatError  # noqa: E402
from afford_sim.io.project.saliency import (  # noqa: E402
    read_dataset,
    read_model_file,
    write_dataset,
    write_model_file,
)
from afford_sim.saliency.dataset import SaliencyDataset  # noqa: E402
from afford_sim.saliency.network import NetworkConfig, SALevel  # noqa: E402
from afford_sim.saliency.training import (  # noqa: E402
    TrainConfig,
    check_covers,
    critical_points,
    train_network,
)

NET = NetworkConfig(
    n_points=32,
    levels=(SALevel(8, 0.5, 4, (8,)), SALevel(2, 1.0, 4, (8,)), SALevel(0, 0, 0, (16,))),
    fc=(8,), n_outputs=3, dropout=0.2, bn_momentum=0.1,
)  # fmt: skip


def _data(rng: np.random.Generator, n: int = 20) -> SaliencyDataset:
    pts = rng.uniform(-0.5, 0.5, size=(n, 40, 3)).astype(np.float32)
    labels = np.zeros((n, 3), np.uint8)
    labels[np.arange(n), np.arange(n) % 3] = 1
    pts[labels[:, 0] == 1, :, 2] = 0.0
    orient = np.where(labels[:, :2] == 1, 1, -1).astype(np.int8)
    return SaliencyDataset(pts, labels, orient, np.zeros((n, 3)), np.zeros(n, np.int64),
                           [("Place", "bowl"), ("Hang", "mug")], {"seed": 0})  # fmt: skip


def _same_state(a: dict, b: dict) -> bool:
    return all(torch.equal(a[k], b[k]) for k in a)


def test_seeded_training_is_deterministic_and_resumes(rng: np.random.Generator) -> None:
    data = _data(rng)
    cfg = TrainConfig(epochs=3, batch_size=4, seed=5)
    saved: list[dict] = []
    _, full = train_network(data, NET, cfg, checkpoint=saved.append)
    _, again = train_network(data, NET, cfg)
    assert _same_state(full["state_dict"], again["state_dict"])
    assert [c["epoch"] for c in saved] == [0, 1, 2]
    _, resumed = train_network(data, NET, cfg, resume=saved[0])  # interrupted after epoch 0
    assert _same_state(full["state_dict"], resumed["state_dict"])
    assert resumed["history"] == full["history"]
    ho = full["held_out"]
    assert ho["n_examples"] == 4 and len(ho["precision"]) == 3


def test_label_count_must_match_outputs(rng: np.random.Generator) -> None:
    data = _data(rng)
    with pytest.raises(ConfigError, match="outputs"):
        train_network(data, NetworkConfig(n_points=32, levels=NET.levels, fc=(8,), n_outputs=5),
                      TrainConfig(epochs=1))  # fmt: skip


def test_missing_affordance_is_reported(rng: np.random.Generator) -> None:
    data = _data(rng)
    data.labels[:, 1] = 0
    assert check_covers(data, np.ones(len(data), bool), "training") == ["Hang-mug"]


def test_critical_points_are_input_points(rng: np.random.Generator) -> None:
    torch.manual_seed(0)
    from afford_sim.saliency.network import build_network

    net = build_network(NET).eval()
    data = _data(rng, 3)
    sal = critical_points(net, data.points)
    for s, p in zip(sal, data.points, strict=True):
        assert 1 <= len(s) <= 8 * 8
        assert all(np.any(np.all(p[:32] == q, axis=1)) for q in s)


def test_dataset_file_round_trip_and_errors(tmp_path: Path, rng: np.random.Generator) -> None:
    data = _data(rng)
    f = tmp_path / "d.npz"
    write_dataset(f, data)
    back = read_dataset(f)
    assert np.array_equal(back.points, data.points) and back.names == data.names
    assert back.meta == {"seed": 0}
    bad = tmp_path / "p.npz"
    np.savez(bad, meta=np.array([{"kind": "x"}], dtype=object))
    with pytest.raises(FileFormatError, match="pickles are refused"):
        read_dataset(bad)
    other = tmp_path / "o.npz"
    np.savez(other, meta=np.array('{"kind": "agglomerated"}'))
    with pytest.raises(FileFormatError, match="saliency-dataset"):
        read_dataset(other)


def test_model_file_checks(tmp_path: Path, rng: np.random.Generator) -> None:
    data = _data(rng)
    _, payload = train_network(data, NET, TrainConfig(epochs=1, batch_size=4))
    f = tmp_path / "m.pt"
    write_model_file(f, payload)
    net, back = read_model_file(f)
    assert back["names"] == [["Place", "bowl"], ["Hang", "mug"]] and not net.training
    # weights of another architecture under this config
    wrong = dict(payload, network=NetworkConfig(
        n_points=32, levels=(SALevel(8, 0.5, 4, (16,)), *NET.levels[1:]), fc=(8,), n_outputs=3,
    ).to_dict())  # fmt: skip
    write_model_file(tmp_path / "w.pt", wrong)
    with pytest.raises(FileFormatError, match="architecture"):
        read_model_file(tmp_path / "w.pt")
    # a pickle that would run code is refused by weights_only loading
    evil = tmp_path / "e.pt"
    evil.write_bytes(pickle.dumps(Path("x")))
    with pytest.raises(FileFormatError, match="pickles"):
        read_model_file(evil)
    torch.save({"kind": "other"}, tmp_path / "k.pt")
    with pytest.raises(FileFormatError, match="saliency-model"):
        read_model_file(tmp_path / "k.pt")


def test_balanced_loss_weighs_positives_by_the_given_ratio() -> None:
    from afford_sim.saliency.network import build_network, saliency_loss

    net = build_network(NET)
    logits = torch.tensor([[0.3, -1.2, 2.0], [-0.5, 0.1, 0.7]])
    labels = torch.tensor([[1.0, 0.0, 1.0], [0.0, 1.0, 0.0]])
    w = torch.tensor([4.0, 1.0, 9.0])
    s = torch.sigmoid(logits)
    expected = -(w * labels * torch.log(s) + (1 - labels) * torch.log(1 - s)).mean()
    got = saliency_loss(net, logits, labels, 0.0, pos_weight=w)
    assert float(got.detach()) == pytest.approx(float(expected), rel=1e-6)
    assert float(saliency_loss(net, logits, labels, 0.0).detach()) < float(got.detach())


def test_balanced_training_differs_and_is_still_deterministic(rng: np.random.Generator) -> None:
    data = _data(rng)
    plain = TrainConfig(epochs=2, batch_size=4, seed=5)
    balanced = TrainConfig(epochs=2, batch_size=4, seed=5, balance=True)
    _, a = train_network(data, NET, balanced)
    _, b = train_network(data, NET, balanced)
    _, c = train_network(data, NET, plain)
    assert _same_state(a["state_dict"], b["state_dict"])
    assert not _same_state(a["state_dict"], c["state_dict"])
