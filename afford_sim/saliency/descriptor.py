"""The saliency descriptor from a trained network and a data set, in one call.

:func:`saliency_descriptor` runs the network on the voting examples, takes SA1's critical
points (§5.3), counts the votes into the iTs and builds the descriptor (§5.4). The voting
examples default to the training split recorded in the model (never its held-out split, so
that an evaluation on held-out data is not biased by the votes, bug 14).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from afford_sim.descriptors.agglomeration import AgglomeratedDescriptor
from afford_sim.descriptors.tensor import InteractionTensor
from afford_sim.errors import ConfigError
from afford_sim.saliency.backprojection import (
    VOTE_FRACTION,
    NodeGrid,
    build_saliency_descriptor,
    count_votes,
    occupied_nodes,
    select_nodes,
)
from afford_sim.saliency.dataset import SaliencyDataset
from afford_sim.saliency.training import critical_points

__all__ = ["saliency_descriptor"]


def saliency_descriptor(
    network: Any,
    data: SaliencyDataset,
    tensors: Sequence[InteractionTensor],
    *,
    cell_m: float = 0.01,
    vote_rows: NDArray[np.int64] | None = None,
    vote_fraction: float = VOTE_FRACTION,
    meta: dict[str, Any] | None = None,
) -> AgglomeratedDescriptor:
    """Build the saliency descriptor (an agglomerated descriptor, block layout).

    Parameters
    ----------
    network : MPointNet2
        Trained m-PointNet++ (its outputs = ``len(tensors) + 1``).
    data : SaliencyDataset
        Examples labelled over the same affordances, in the same order as ``tensors``.
    tensors : sequence of InteractionTensor
        The single iTs (their full fields are back-projected into).
    cell_m : float
        Grid spacing, metres (0.01 as the authors' code).
    vote_rows : (k,) int64, optional
        Examples that vote (default: all of ``data``; the command passes the training split).
    vote_fraction : float
        The keep rule's fraction (0.5).
    meta : dict, optional
        Extra provenance for the descriptor's ``meta``.

    Returns
    -------
    descriptor : AgglomeratedDescriptor
        ``meta["kind"] == "saliency"``; detect with threshold 0.5.
    """
    names = [(t.affordance, t.object_name) for t in tensors]
    if names != list(data.names):
        missing = sorted(set(names) ^ set(data.names))[:5]
        raise ConfigError(f"the data set labels other affordances than the library (differ: "
                          f"{missing}); rebuild the data set from this library")
    rows = np.arange(len(data)) if vote_rows is None else np.asarray(vote_rows, np.int64)
    grid = NodeGrid(cell_m, max(t.crop_radius_m for t in tensors))
    salient = critical_points(network, data.points[rows])
    n_aff = len(tensors)
    positive = data.labels[rows, :n_aff].astype(bool)
    counts = count_votes(salient, positive, data.orientations[rows].astype(np.int64),
                         [occupied_nodes(t, grid) for t in tensors], grid,
                         tensors[0].n_orientations)  # fmt: skip
    kept = select_nodes(counts, vote_fraction)
    info = {"vote_examples": len(rows), "vote_fraction": vote_fraction,
            "vote_examples_per_affordance": [int(n) for n in counts.n_examples],
            **(meta or {})}  # fmt: skip
    return build_saliency_descriptor(tensors, kept, grid, info)
