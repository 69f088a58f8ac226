"""Point-set operations of PointNet++ in plain torch: farthest-point sampling and ball query.

No CUDA extension: both run on CPU (and on any torch device) with dense tensor operations, and
both are deterministic. Farthest-point sampling starts from index 0, or from a random index
drawn from an explicit ``torch.Generator`` (house-style rule 16).

Conventions follow the reference PointNet++ kernels:

- FPS: the first centre is the start index; each next centre is the point whose distance to
  the centres chosen so far is largest (the first such index on ties).
- Ball query: the neighbours of a centre are the input points with squared distance
  ``<= radius**2``, taken in ascending index order, at most ``n_samples`` of them; a centre
  with fewer neighbours is padded by repeating its first neighbour. A centre with no
  neighbour at all (impossible when the centres are input points) gets its nearest point.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from afford_sim.saliency._torch import require_torch

if TYPE_CHECKING:
    import torch

__all__ = ["ball_query", "farthest_point_sample", "gather_points"]


def farthest_point_sample(
    xyz: torch.Tensor, n_centres: int, generator: torch.Generator | None = None
) -> torch.Tensor:
    """Pick ``n_centres`` points of each cloud by farthest-point sampling.

    Parameters
    ----------
    xyz : (b, n, 3) float tensor
        Point clouds, any frame, metres.
    n_centres : int
        Centres per cloud, ``1 <= n_centres <= n``.
    generator : torch.Generator, optional
        Draws the start index of each cloud; ``None`` starts every cloud at index 0.

    Returns
    -------
    idx : (b, n_centres) int64 tensor
        Indices into ``xyz`` of the centres, in the order they were picked.
    """
    torch = require_torch()
    b, n, _ = xyz.shape
    if not 1 <= n_centres <= n:
        raise ValueError(f"n_centres: expected 1..{n}, found {n_centres}")
    idx = torch.zeros((b, n_centres), dtype=torch.long, device=xyz.device)
    if generator is None:
        farthest = torch.zeros(b, dtype=torch.long, device=xyz.device)
    else:
        farthest = torch.randint(0, n, (b,), generator=generator).to(xyz.device)
    dist = torch.full((b, n), float("inf"), dtype=xyz.dtype, device=xyz.device)
    rows = torch.arange(b, device=xyz.device)
    with torch.no_grad():
        for i in range(n_centres):
            idx[:, i] = farthest
            centre = xyz[rows, farthest].unsqueeze(1)
            dist = torch.minimum(dist, ((xyz - centre) ** 2).sum(-1))
            farthest = torch.argmax(dist, dim=1)  # first index of the maximum
    return idx


def ball_query(
    xyz: torch.Tensor, centres: torch.Tensor, radius: float, n_samples: int
) -> torch.Tensor:
    """Find up to ``n_samples`` points within ``radius`` of each centre.

    Parameters
    ----------
    xyz : (b, n, 3) float tensor
        Point clouds, metres.
    centres : (b, s, 3) float tensor
        Query centres, same frame, metres.
    radius : float
        Ball radius, metres (inclusive).
    n_samples : int
        Neighbours per centre.

    Returns
    -------
    idx : (b, s, n_samples) int64 tensor
        Neighbour indices into ``xyz`` in ascending order, padded with the first neighbour.
    """
    torch = require_torch()
    n = xyz.shape[1]
    with torch.no_grad():
        d2 = _square_distances(centres, xyz)
        order = torch.arange(n, device=xyz.device).expand_as(d2)
        inside = d2 <= radius * radius
        keyed = torch.where(inside, order, torch.full_like(order, n))
        k = min(n_samples, n)
        first = torch.topk(keyed, k, dim=-1, largest=False, sorted=True).values
        if k < n_samples:
            first = torch.cat([first, first.new_full((*first.shape[:2], n_samples - k), n)], -1)
        nearest = torch.argmin(d2, dim=-1, keepdim=True)
        head = torch.where(first[..., :1] == n, nearest, first[..., :1])
        return torch.where(first == n, head.expand_as(first), first)


def _square_distances(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """(b, s, n) exact squared distances (difference form, no cancellation of large norms)."""
    return ((a.unsqueeze(2) - b.unsqueeze(1)) ** 2).sum(-1)


def gather_points(points: torch.Tensor, idx: torch.Tensor) -> torch.Tensor:
    """Gather rows of per-cloud arrays.

    Parameters
    ----------
    points : (b, n, c) tensor
        Per-point values.
    idx : (b, ...) int64 tensor
        Indices into the ``n`` axis, any trailing shape.

    Returns
    -------
    gathered : (b, ..., c) tensor
        ``points[i, idx[i, ...]]`` for every cloud ``i``.
    """
    b = points.shape[0]
    flat = idx.reshape(b, -1)
    out = points.gather(1, flat.unsqueeze(-1).expand(-1, -1, points.shape[-1]))
    return out.reshape(*idx.shape, points.shape[-1])
