"""Where descriptor rows go: test-point sampling and batched placement with nearest neighbours.

Shared by single- (:mod:`afford_sim.descriptors.detection`) and multi-affordance
(:mod:`afford_sim.descriptors.multi_detection`) detection.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor

import numpy as np
from numpy.typing import NDArray

from afford_sim._typing import Array, Indices, Points3
from afford_sim.errors import ConfigError
from afford_sim.geometry.neighbours import SceneIndex

__all__ = ["map_placed_batches", "select_test_points"]


def select_test_points(
    n_candidates: int,
    *,
    fraction: float | None = None,
    count: int | None = None,
    rng: np.random.Generator | None = None,
) -> Indices:
    """Draw test-point indices uniformly without replacement.

    Parameters
    ----------
    n_candidates : int
        Number of candidate scene points.
    fraction : float, optional
        Fraction of candidates to test, in (0, 1] (the authors test 1 %: 0.01).
    count : int, optional
        Number of candidates to test (capped at ``n_candidates``). Give one of the two.
    rng : numpy.random.Generator, optional
        Source of randomness; ``None`` means ``default_rng()``.

    Returns
    -------
    indices : (m,) intp
        Candidate indices in random order.

    Raises
    ------
    ConfigError
        If both or neither of ``fraction`` and ``count`` are given, or they are out of range.
    """
    rng = np.random.default_rng() if rng is None else rng
    if (fraction is None) == (count is None):
        raise ConfigError("give exactly one of fraction (e.g. 0.01) or count (e.g. 500)")
    if fraction is not None:
        if not 0.0 < fraction <= 1.0:
            raise ConfigError(f"fraction: expected a value in (0, 1], found {fraction}")
        m = max(1, int(np.floor(fraction * n_candidates)))
    else:
        assert count is not None
        if count < 1:
            raise ConfigError(f"count: expected a positive number of test points, found {count}")
        m = count
    m = min(m, n_candidates)
    return np.asarray(rng.choice(n_candidates, size=m, replace=False), dtype=np.intp)


def map_placed_batches(
    scene: SceneIndex,
    test_points: Points3,
    offsets: Array,
    radius_m: float,
    handle: Callable[[int, Array, Array, NDArray[np.bool_]], None],
    *,
    method: str = "fast",
    batch_size: int = 8,
    progress: Callable[[int], None] | None = None,
) -> None:
    """Place descriptor rows on test points and find their nearest crop points, batch by batch.

    Parameters
    ----------
    scene : SceneIndex
        Scene cloud, world frame.
    test_points : (n, 3) float64
        Test points, world frame, metres.
    offsets : (r, 3) float64
        Descriptor rows relative to the anchor, world-oriented, metres.
    radius_m : float
        Crop radius, metres.
    handle : callable
        ``handle(start, placed, nearest, valid)`` with ``placed, nearest`` of shape ``(b, r, 3)``
        and ``valid`` ``(b, r)`` for test points ``start .. start + b``. The fast path calls it
        from several threads, each on its own rows.
    method : {"fast", "reference"}
        ``"fast"``: batches of ``batch_size`` in a thread pool (the KD-tree work releases the
        GIL); ``"reference"``: one test point at a time, crop then KD-tree.
    batch_size : int
        Test points per task of the fast path.
    progress : callable, optional
        Called with the number of test points finished since the last call.
    """
    step = batch_size if method == "fast" else 1

    def run(start: int) -> None:
        batch = test_points[start : start + step]
        placed = batch[:, None, :] + offsets[None, :, :]
        if method == "fast":
            nearest, valid = scene.nearest_in_crops(placed, batch, radius_m, workers=1)
        else:
            near, ok = scene.nearest_in_crop_reference(placed[0], batch[0], radius_m)
            nearest, valid = near[None], ok[None]
        handle(start, placed, nearest, valid)
        if progress is not None:
            progress(len(batch))

    starts = range(0, len(test_points), step)
    if method == "fast":
        with ThreadPoolExecutor(max_workers=os.cpu_count() or 1) as pool:
            list(pool.map(run, starts))
    else:
        for start in starts:
            run(start)
