"""The torch modules of m-PointNet++ (imported only once torch is known to be installed).

See :mod:`afford_sim.saliency.network` for the architecture; this module holds the classes,
which must subclass ``torch.nn.Module`` and so need torch at import time.
"""

from __future__ import annotations

import torch
from torch import nn

from afford_sim.saliency.network import NetworkConfig, SALevel, group_points

__all__ = ["MPointNet2", "SetAbstraction"]


class SetAbstraction(nn.Module):
    """One SA level: sample, group, shared MLP, max-pool (with the argmax kept)."""

    def __init__(self, level: SALevel, in_channels: int, bn_momentum: float) -> None:
        super().__init__()
        self.level = level
        layers: list[nn.Module] = []
        c = in_channels + 3
        for out in level.mlp:
            layers += [nn.Conv2d(c, out, 1), nn.BatchNorm2d(out, momentum=bn_momentum),
                       nn.ReLU()]  # fmt: skip
            c = out
        self.mlp = nn.Sequential(*layers)

    def forward(
        self, xyz: torch.Tensor, feats: torch.Tensor | None,
        generator: torch.Generator | None = None,
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        """Return centres (b, s, 3), features (b, s, c), argmax (b, s, c) and idx (b, s, k).

        ``argmax[i, j, ch]`` is the position in group ``j`` (0..k-1) of the neighbour whose
        channel ``ch`` is the group's maximum; ``idx[i, j, argmax]`` is its input index.
        """
        centres, grouped, idx = group_points(xyz, feats, self.level, generator)
        h = self.mlp(grouped)  # (b, c, s, k)
        pooled, arg = h.max(dim=-1)  # (b, c, s)
        return centres, pooled.transpose(1, 2), arg.transpose(1, 2), idx


class MPointNet2(nn.Module):
    """m-PointNet++: SSG PointNet++ with a multi-label sigmoid head (see ``network.py``).

    ``forward(xyz)`` takes ``(b, n_points, 3)`` clouds (metres, centred on the test point) and
    returns ``(b, n_outputs)`` logits; apply ``torch.sigmoid`` for probabilities.
    """

    def __init__(self, config: NetworkConfig) -> None:
        super().__init__()
        self.config = config
        sa: list[SetAbstraction] = []
        c = 0
        for lv in config.levels:
            sa.append(SetAbstraction(lv, c, config.bn_momentum))
            c = lv.mlp[-1]
        self.sa = nn.ModuleList(sa)
        head: list[nn.Module] = []
        for width in config.fc:
            head += [nn.Linear(c, width), nn.BatchNorm1d(width, momentum=config.bn_momentum),
                     nn.ReLU(), nn.Dropout(config.dropout)]  # fmt: skip
            c = width
        head.append(nn.Linear(c, config.n_outputs))
        self.head = nn.Sequential(*head)

    def kernels(self) -> list[torch.Tensor]:
        """Every convolution and linear weight (the tensors under L2 weight decay)."""
        return [m.weight for m in self.modules() if isinstance(m, nn.Conv2d | nn.Linear)]

    def _run(
        self, xyz: torch.Tensor, generator: torch.Generator | None
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        feats = None
        pts = xyz
        first_arg = first_idx = None
        for level, sa in enumerate(self.sa):
            pts, feats, arg, idx = sa(pts, feats, generator)
            if level == 0:
                first_arg, first_idx = arg, idx
        assert feats is not None and first_arg is not None and first_idx is not None
        return self.head(feats.squeeze(1)), first_arg, first_idx

    def forward(self, xyz: torch.Tensor, generator: torch.Generator | None = None) -> torch.Tensor:
        """(b, n_outputs) logits of ``xyz`` (b, n, 3); ``generator`` draws the FPS starts."""
        return self._run(xyz, generator)[0]

    def forward_critical(
        self, xyz: torch.Tensor, generator: torch.Generator | None = None
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Logits and SA1's critical input indices.

        Returns
        -------
        logits : (b, n_outputs) float tensor
        critical : (b, s1, c1) int64 tensor
            For each SA1 centre and output channel, the index into ``xyz`` of the input point
            that attains the channel's max-pool (§5.3). The salient set of example ``i`` is
            ``unique(critical[i])``.
        """
        logits, arg, idx = self._run(xyz, generator)
        return logits, idx.gather(2, arg)
