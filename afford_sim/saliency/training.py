"""Training and evaluation of m-PointNet++ on CPU (it-method.md §5.2), deterministic by seed.

Adam (lr 1e-3, x0.7 every 200 000 samples, floor 1e-5), batch 16, sigmoid cross-entropy plus
L2 weight decay. Determinism: the initial weights come from ``torch.manual_seed(seed)``; every
epoch reseeds torch's global generator (dropout) and an explicit ``torch.Generator`` (shuffle and
FPS start points) from ``(seed, epoch)``, so a run resumed from a checkpoint continues exactly
as an uninterrupted one. The network sees the first ``NetworkConfig.n_points`` points of each
example (the crops are random subsets, so this is a random subsample, as the authors' first
1024 of 2048).
"""

from __future__ import annotations

import copy
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from afford_sim.errors import ConfigError
from afford_sim.saliency._torch import require_torch
from afford_sim.saliency.dataset import SaliencyDataset, split_mask
from afford_sim.saliency.network import NetworkConfig, build_network, saliency_loss

__all__ = [
    "TrainConfig",
    "check_covers",
    "critical_points",
    "held_out_metrics",
    "predict",
    "train_network",
]


@dataclass(frozen=True)
class TrainConfig:
    """Training parameters.

    Attributes
    ----------
    epochs : int
        Passes over the training split (the authors ran 251).
    batch_size : int
        Examples per step (16).
    learning_rate : float
        Initial Adam step (1e-3).
    lr_decay : float
        Factor applied every ``lr_decay_samples`` samples (0.7, staircase).
    lr_decay_samples : int
        Samples between decays (200 000).
    lr_min : float
        Floor of the step (1e-5).
    weight_decay : float
        L2 lambda on kernels (0.01).
    test_fraction : float
        Held-out fraction (0.2, the paper's 80/20).
    seed : int
        Seeds the split, the initial weights, shuffling, dropout and FPS.
    balance : bool
        Weigh each label's positives by its negatives-to-positives ratio in the training split
        (clipped to [1, 100]) in the cross-entropy. Off by default (the paper's plain loss).
        A deviation for small data sets: there a rare label (a Hang seen 40 times among 2,500
        examples) is never predicted, as its prior wins the plain loss.
    """

    epochs: int = 10
    batch_size: int = 16
    learning_rate: float = 1e-3
    lr_decay: float = 0.7
    lr_decay_samples: int = 200_000
    lr_min: float = 1e-5
    weight_decay: float = 0.01
    test_fraction: float = 0.2
    seed: int = 0
    balance: bool = False

    def __post_init__(self) -> None:
        if self.epochs < 1 or self.batch_size < 2:
            raise ConfigError(f"epochs >= 1 and batch_size >= 2 expected (batch norm), found "
                              f"{self.epochs}, {self.batch_size}")


def check_covers(data: SaliencyDataset, mask: NDArray[np.bool_], what: str) -> list[str]:
    """Names of the affordances with no positive example among the rows in ``mask``."""
    counts = data.labels[mask, : data.n_affordances].sum(axis=0)
    return [f"{a}-{o}" for (a, o), c in zip(data.names, counts, strict=True) if c == 0]


def _lr(config: TrainConfig, samples_seen: int) -> float:
    steps = samples_seen // config.lr_decay_samples
    return max(config.learning_rate * config.lr_decay**steps, config.lr_min)


def _inputs(data: SaliencyDataset, rows: NDArray[np.int64], n_points: int) -> Any:
    torch = require_torch()
    if data.points.shape[1] < n_points:
        raise ConfigError(f"the data set has {data.points.shape[1]} points per example, the "
                          f"network needs {n_points}; rebuild it with --points >= {n_points}")
    return torch.from_numpy(np.ascontiguousarray(data.points[rows, :n_points]))


def train_network(
    data: SaliencyDataset,
    network_config: NetworkConfig,
    config: TrainConfig | None = None,
    *,
    resume: dict[str, Any] | None = None,
    checkpoint: Callable[[dict[str, Any]], None] | None = None,
    progress: Callable[[int], None] | None = None,
) -> tuple[Any, dict[str, Any]]:
    """Train m-PointNet++ on the training split of ``data``.

    Parameters
    ----------
    data : SaliencyDataset
        Examples; labels must have ``network_config.n_outputs`` columns.
    network_config : NetworkConfig
        Architecture.
    config : TrainConfig, optional
        Optimiser, epochs, split and seed.
    resume : dict, optional
        A checkpoint payload written through ``checkpoint`` by an earlier, interrupted run
        with the same data and configs; training continues after its epoch.
    checkpoint : callable, optional
        Called after every epoch with the payload to store (model + optimiser + state).
    progress : callable, optional
        Called with the number of examples done since the last call.

    Returns
    -------
    network : MPointNet2
        Trained, in eval mode.
    payload : dict
        The final model payload (``state_dict``, ``network``, ``names``, ``train``, ``history``,
        ``held_out`` per-affordance precision and recall, ``split_test`` rows).
    """
    torch = require_torch()
    config = TrainConfig() if config is None else config
    if data.labels.shape[1] != network_config.n_outputs:
        raise ConfigError(f"the data set has {data.labels.shape[1]} label columns, the "
                          f"network {network_config.n_outputs} outputs; build the network with "
                          f"n_outputs={data.labels.shape[1]}")  # fmt: skip
    test = split_mask(len(data), config.test_fraction, np.random.default_rng(config.seed))
    train_rows = np.flatnonzero(~test)
    torch.manual_seed(config.seed)
    network = build_network(network_config)
    optim = torch.optim.Adam(network.parameters(), lr=config.learning_rate)
    start, history = 0, []
    if resume is not None:
        network.load_state_dict(resume["state_dict"])
        optim.load_state_dict(resume["optimizer"])
        start, history = int(resume["epoch"]) + 1, list(resume["history"])
    labels = torch.from_numpy(data.labels.astype(np.float32))
    pos_weight = None
    if config.balance:
        pos = data.labels[train_rows].sum(axis=0).astype(np.float64)
        ratio = (len(train_rows) - pos) / np.maximum(pos, 1.0)
        pos_weight = torch.from_numpy(np.clip(ratio, 1.0, 100.0).astype(np.float32))
    for epoch in range(start, config.epochs):
        torch.manual_seed(config.seed * 100_003 + epoch)
        gen = torch.Generator().manual_seed(config.seed * 100_003 + epoch)
        order = train_rows[torch.randperm(len(train_rows), generator=gen).numpy()]
        network.train()
        total, n_seen = 0.0, 0
        for b in range(0, len(order) - 1, config.batch_size):
            rows = order[b : b + config.batch_size]
            if len(rows) < 2:  # batch norm needs two examples
                continue
            for group in optim.param_groups:
                group["lr"] = _lr(config, epoch * len(train_rows) + b)
            optim.zero_grad()
            logits = network(_inputs(data, rows, network_config.n_points), gen)
            loss = saliency_loss(network, logits, labels[rows], config.weight_decay,
                                 pos_weight=pos_weight)  # fmt: skip
            loss.backward()
            optim.step()
            total += float(loss.detach()) * len(rows)
            n_seen += len(rows)
            if progress is not None:
                progress(len(rows))
        history.append({"epoch": epoch, "loss": total / max(n_seen, 1)})
        if checkpoint is not None:
            state = copy.deepcopy(optim.state_dict())
            checkpoint(_payload(network, network_config, data, config, history, test,
                                optimizer=state, epoch=epoch))  # fmt: skip
    network.eval()
    payload = _payload(network, network_config, data, config, history, test)
    payload["held_out"] = held_out_metrics(network, data, np.flatnonzero(test))
    return network, payload


def _payload(network: Any, net_cfg: NetworkConfig, data: SaliencyDataset, config: TrainConfig,
             history: Sequence[dict[str, Any]], test: NDArray[np.bool_], **extra: Any,
             ) -> dict[str, Any]:  # fmt: skip
    return {
        "network": net_cfg.to_dict(), "names": [list(n) for n in data.names],
        "state_dict": {k: v.detach().clone() for k, v in network.state_dict().items()},
        "train": asdict(config), "history": list(history),
        "split_test": [int(i) for i in np.flatnonzero(test)], **extra,
    }  # fmt: skip


def predict(network: Any, points: NDArray[np.float32], batch_size: int = 32) -> NDArray[Any]:
    """(N, n_outputs) float64 sigmoid probabilities of crops ``points`` (N, >= n_points, 3)."""
    torch = require_torch()
    n = network.config.n_points
    out = []
    network.eval()
    with torch.no_grad():
        for b in range(0, len(points), batch_size):
            x = torch.from_numpy(np.ascontiguousarray(points[b : b + batch_size, :n]))
            out.append(torch.sigmoid(network(x)).double().numpy())
    return np.concatenate(out) if out else np.zeros((0, network.config.n_outputs))


def critical_points(network: Any, points: NDArray[np.float32],
                    batch_size: int = 32) -> list[NDArray[np.float32]]:
    """Salient points of each crop: the unique inputs SA1's max-pool selects (§5.3).

    Parameters
    ----------
    network : MPointNet2
        Trained network (eval mode: FPS starts at index 0, no shuffling).
    points : (N, >= n_points, 3) float32
        Crops centred on their test points, metres.
    batch_size : int
        Examples per forward pass.

    Returns
    -------
    salient : list of (m_i, 3) float32
        For each crop, its critical points (m_i <= s1 * c1), test-point frame, metres.
    """
    torch = require_torch()
    n = network.config.n_points
    out: list[NDArray[np.float32]] = []
    network.eval()
    with torch.no_grad():
        for b in range(0, len(points), batch_size):
            x = np.ascontiguousarray(points[b : b + batch_size, :n])
            _, crit = network.forward_critical(torch.from_numpy(x))
            for i, c in enumerate(crit.numpy()):
                out.append(x[i, np.unique(c)])
    return out


def held_out_metrics(network: Any, data: SaliencyDataset, rows: NDArray[np.int64],
                     threshold: float = 0.5) -> dict[str, Any]:  # fmt: skip
    """Per-label precision and recall at ``threshold`` on ``rows`` (background last).

    Returns a dict with ``labels`` (names + "background"), ``precision``, ``recall``,
    ``support`` (positives per label; precision/recall are None where undefined),
    ``micro_precision``, ``micro_recall`` and ``n_examples``.
    """
    probs = predict(network, data.points[rows])
    pred = probs >= threshold
    truth = data.labels[rows].astype(bool)
    tp = (pred & truth).sum(axis=0)
    n_pred, n_true = pred.sum(axis=0), truth.sum(axis=0)
    names = [f"{a}-{o}" for a, o in data.names] + ["background"]
    return {
        "labels": names,
        "precision": [float(t / p) if p else None for t, p in zip(tp, n_pred, strict=True)],
        "recall": [float(t / s) if s else None for t, s in zip(tp, n_true, strict=True)],
        "support": [int(s) for s in n_true],
        "micro_precision": float(tp.sum() / n_pred.sum()) if n_pred.sum() else None,
        "micro_recall": float(tp.sum() / n_true.sum()) if n_true.sum() else None,
        "n_examples": len(rows),
        "threshold": threshold,
    }
