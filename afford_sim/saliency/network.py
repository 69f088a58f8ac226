"""The m-PointNet++ network of the saliency method (it-method.md §5.2), CPU torch.

A single-scale-grouping PointNet++ classifier with a multi-label sigmoid head: three set
abstraction (SA) levels and three fully connected layers. Each SA level picks centres by
farthest-point sampling, groups the points within a ball around each centre (coordinates
relative to the centre, concatenated with the previous level's features), runs a shared MLP
(1x1 convolutions, batch norm, ReLU) and max-pools over each group. The last level groups all
points. The max-pool of SA1 also returns, per centre and per output channel, which grouped
neighbour attained the maximum: mapped through the ball-query table these are the input points
the network's decision rests on, the "critical" (salient) points of §5.3
(:meth:`MPointNet2.forward_critical`).

Loss (:func:`saliency_loss`): mean sigmoid cross-entropy plus ``lambda * sum(0.5 * |W|^2)``
over every convolution and linear kernel (the authors' L2 weight decay, lambda = 0.01).

torch is imported only inside :mod:`afford_sim.saliency`; building a network without it raises
:class:`~afford_sim.errors.DependencyNotInstalled` with the install line.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING, Any

from afford_sim.errors import ConfigError
from afford_sim.saliency._torch import require_torch
from afford_sim.saliency.ops import ball_query, farthest_point_sample, gather_points

if TYPE_CHECKING:
    import torch

__all__ = [
    "PAPER_NETWORK",
    "SMALL_NETWORK",
    "NetworkConfig",
    "SALevel",
    "build_network",
    "saliency_loss",
]


@dataclass(frozen=True)
class SALevel:
    """One set-abstraction level.

    Attributes
    ----------
    n_centres : int
        Farthest-point centres (0 means "group all": one group of every point).
    radius_m : float
        Ball-query radius, metres (unused when grouping all).
    n_samples : int
        Neighbours per centre (unused when grouping all).
    mlp : tuple of int
        Output channels of the shared MLP's layers.
    """

    n_centres: int
    radius_m: float
    n_samples: int
    mlp: tuple[int, ...]


@dataclass(frozen=True)
class NetworkConfig:
    """Architecture of m-PointNet++.

    Attributes
    ----------
    n_points : int
        Input points per example (the authors feed the first 1024 of 2048).
    levels : tuple of SALevel
        SA1, SA2, SA3 (the last groups all points).
    fc : tuple of int
        Hidden fully connected widths (batch norm, ReLU, dropout each).
    n_outputs : int
        Logits: affordances + 1 background slot (85 + 1 for the shipped library).
    dropout : float
        Drop probability after each hidden FC layer (0.5 = the authors' keep 0.5).
    bn_momentum : float
        Batch-norm momentum in torch's sense (0.5 = the authors' initial 0.5).
    """

    n_points: int = 1024
    levels: tuple[SALevel, ...] = (
        SALevel(512, 0.2, 32, (64, 64, 128)),
        SALevel(128, 0.4, 64, (128, 128, 256)),
        SALevel(0, 0.0, 0, (256, 512, 1024)),
    )
    fc: tuple[int, ...] = (512, 256)
    n_outputs: int = 86
    dropout: float = 0.5
    bn_momentum: float = 0.5

    def __post_init__(self) -> None:
        if len(self.levels) < 2 or self.levels[-1].n_centres != 0:
            raise ConfigError(
                "levels: expected at least two SA levels, the last grouping all points "
                f"(n_centres=0), found {self.levels}"
            )
        if any(lv.n_centres <= 0 for lv in self.levels[:-1]):
            raise ConfigError("levels: every SA level but the last needs n_centres > 0")
        if self.levels[0].n_centres > self.n_points:
            raise ConfigError(
                f"levels[0].n_centres: {self.levels[0].n_centres} centres exceed the "
                f"{self.n_points} input points"
            )
        if self.n_outputs < 2:
            raise ConfigError(f"n_outputs: expected >= 2 (labels + background), found "
                              f"{self.n_outputs}")
        if not 0.0 <= self.dropout < 1.0:
            raise ConfigError(f"dropout: expected a value in [0, 1), found {self.dropout}")

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable form (stored in model files and checked on load)."""
        d = asdict(self)
        d["levels"] = [dict(lv, mlp=list(lv["mlp"])) for lv in d["levels"]]
        d["fc"] = list(d["fc"])
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> NetworkConfig:
        """Inverse of :meth:`to_dict`; raises ConfigError on unknown or missing fields."""
        try:
            levels = tuple(
                SALevel(int(lv["n_centres"]), float(lv["radius_m"]), int(lv["n_samples"]),
                        tuple(int(c) for c in lv["mlp"]))
                for lv in d["levels"]
            )  # fmt: skip
            return cls(
                n_points=int(d["n_points"]), levels=levels, fc=tuple(int(c) for c in d["fc"]),
                n_outputs=int(d["n_outputs"]), dropout=float(d["dropout"]),
                bn_momentum=float(d["bn_momentum"]),
            )  # fmt: skip
        except (KeyError, TypeError, ValueError) as err:
            raise ConfigError(f"network config: malformed ({err!r}); expected the fields of "
                              "NetworkConfig.to_dict()") from err


PAPER_NETWORK = NetworkConfig()
"""The architecture of §5.2 (SA 512/0.2/32, 128/0.4/64, group-all; FC 512-256-86)."""
SMALL_NETWORK = NetworkConfig(
    n_points=512,
    levels=(
        SALevel(128, 0.2, 16, (32, 32, 64)),
        SALevel(32, 0.4, 32, (64, 64, 128)),
        SALevel(0, 0.0, 0, (128, 256)),
    ),
    fc=(128, 64),
)
"""A reduced network with the same radii for CPU training on a shared machine (shipped)."""


def build_network(config: NetworkConfig | None = None) -> Any:
    """Build an m-PointNet++ (a ``torch.nn.Module``) for ``config``.

    Parameters
    ----------
    config : NetworkConfig, optional
        Architecture (default :data:`PAPER_NETWORK`).

    Returns
    -------
    network : MPointNet2
        Untrained network; its parameters come from torch's global generator, so seed it with
        ``torch.manual_seed`` (or load a state dict) for reproducible weights.

    Raises
    ------
    DependencyNotInstalled
        torch is not installed.
    """
    require_torch()
    from afford_sim.saliency._modules import MPointNet2

    return MPointNet2(PAPER_NETWORK if config is None else config)


def saliency_loss(network: Any, logits: torch.Tensor, labels: torch.Tensor,
                  weight_decay: float, *,
                  pos_weight: torch.Tensor | None = None) -> torch.Tensor:  # fmt: skip
    """Mean sigmoid cross-entropy plus ``weight_decay * sum(0.5 |W|^2)`` over kernels.

    Parameters
    ----------
    network : MPointNet2
        The network (its convolution and linear weights are decayed; biases and batch norm not).
    logits : (b, k) float tensor
        Network outputs before the sigmoid.
    labels : (b, k) float tensor
        Multi-hot targets in {0, 1}.
    weight_decay : float
        The authors' lambda (0.01 in training).
    pos_weight : (k,) float tensor, optional
        Weight of each label's positive term (``TrainConfig.balance``); ``None``: the plain
        loss of §5.2.

    Returns
    -------
    loss : () float tensor
    """
    torch = require_torch()
    bce = torch.nn.functional.binary_cross_entropy_with_logits(logits, labels,
                                                               pos_weight=pos_weight)
    l2 = sum(0.5 * (w**2).sum() for w in network.kernels())
    return bce + weight_decay * l2


def group_points(
    xyz: torch.Tensor, feats: torch.Tensor | None, level: SALevel,
    generator: torch.Generator | None,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Sample centres and group neighbours for one SA level.

    Returns ``centres (b, s, 3)``, ``grouped (b, c + 3, s, k)`` (relative coordinates first)
    and ``idx (b, s, k)`` (input indices of every grouped point).
    """
    torch = require_torch()
    b, n, _ = xyz.shape
    if level.n_centres == 0:
        centres = xyz.new_zeros((b, 1, 3))
        idx = torch.arange(n, device=xyz.device).expand(b, 1, n)
    else:
        centre_idx = farthest_point_sample(xyz, level.n_centres, generator)
        centres = gather_points(xyz, centre_idx)
        idx = ball_query(xyz, centres, level.radius_m, level.n_samples)
    rel = gather_points(xyz, idx) - centres.unsqueeze(2)
    parts = [rel] if feats is None else [rel, gather_points(feats, idx)]
    grouped = torch.cat(parts, dim=-1).permute(0, 3, 1, 2).contiguous()
    return centres, grouped, idx
