"""The torch path of multi-affordance detection: a GPU when there is one (``--device cuda``).

Same scores as the compiled path (:mod:`afford_sim.descriptors._multi_kernel`): for each test
point ``p`` every cell centroid is placed at ``p + c``, its nearest crop point (scene points with
``|x - p|^2 <= r^2``, the crop rule in float64) is found, cells with no crop point strictly
closer than their search bound are dropped (the compiled path's only approximation, scores low
by less than ``exp(-bound_sigmas^2 / 2)``), and every entry's term is summed per (affordance,
orientation). Written with torch tensor operations only (no CUDA extension), so the code that
runs on a GPU is the code the CPU tests check.

Nearest points by brute force, which is what a GPU is good at: per chunk of centroids, the
squared distances to every crop point (coordinates relative to ``p``, so at most the crop
radius) are computed as ``|y|^2 + |x|^2 - 2 y.x`` (one matrix product) in ``precision``:

- ``"float64"`` (the default on the CPU): the search is exact, ties aside;
- ``"mixed"`` (the default on a GPU, where float64 is slow on most cards): float32 products, the
  ``k`` smallest per centroid re-measured in float64 and the nearest of them kept. It is
  *certified*: the float32 error of every distance is below ``E = 16 eps32 (|y|^2 + r^2)``
  (eps32 = 2^-24; rounding the coordinates, the norms, the products and the sums each add at
  most a few units in the last place of a term no larger than that; TF32 matrix products are
  switched off while it runs), so the kept point is the exact nearest unless the
  ``k``-th smallest float32 distance is within ``2 E`` of the smallest. Centroids without that
  certificate are searched again in float64 against all crop points: exact either way.

The compiled path is what the tests compare against (``tests/gpu/test_gpu_multi.py``, on the
CPU, both precisions). :func:`resolve_device` picks the device: ``"cuda"`` falls back to the
compiled CPU path, with a note saying why, where torch or a CUDA device is missing. Above the
pure-numpy core (torch is an optional extra); :func:`score_multi_torch` returns the scores that
:func:`afford_sim.descriptors.multi_detection.detect_affordances` turns into detections.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from afford_sim._typing import Array, Points3
from afford_sim.descriptors.agglomeration import AgglomeratedDescriptor
from afford_sim.descriptors.multi_detection import MultiDetectionConfig, kernel_tables
from afford_sim.errors import ConfigError, DependencyNotInstalled
from afford_sim.geometry.neighbours import SceneIndex

__all__ = [
    "DEVICES",
    "PRECISIONS",
    "is_device",
    "resolve_device",
    "score_multi_torch",
    "score_torch",
]

DEVICES = ("cpu", "cuda")
"""What ``--device`` accepts: ``"cpu"`` (the compiled numba path) or ``"cuda"`` (this path on a
GPU, falling back to ``"cpu"`` without one); also ``"cuda:N"`` (:func:`is_device`)."""

PRECISIONS = ("float64", "mixed")
"""Distance arithmetic of the brute-force search (both give the exact nearest point)."""

_CANDIDATES = 8
"""Float32 candidates re-measured in float64 per centroid (``precision="mixed"``)."""

_ERROR_ULPS = 16.0
"""Bound on the float32 error of ``|y|^2 + |x|^2 - 2 y.x``, in units of ``2^-24 (|y|^2 + r^2)``
(rounding the coordinates, the two norms, the product's accumulation over 3 terms and the two
sums add up to about 11; 16 leaves room)."""

_CHUNK_ELEMENTS = 1 << 25
"""Distances held at once per chunk (32M: 128 MB in float32, 256 MB in float64)."""


def _torch() -> Any:
    try:
        import torch
    except ImportError as err:
        from afford_sim.saliency._torch import TORCH_INSTALL

        raise DependencyNotInstalled(
            f"the GPU path (--device cuda) needs torch, which is not installed; {TORCH_INSTALL}"
        ) from err
    return torch


def is_device(text: str) -> bool:
    """Whether ``text`` names a ``--device``: ``"cpu"``, ``"cuda"`` or ``"cuda:N"``."""
    return text in DEVICES or (text.startswith("cuda:") and text[5:].isdigit())


def resolve_device(device: str) -> tuple[str | None, str | None]:
    """Return the torch device to score on for a ``--device`` choice, and why if none.

    Parameters
    ----------
    device : {"cpu", "cuda", "cuda:N"}
        ``"cpu"``: the compiled numba path. ``"cuda"`` (or ``"cuda:N"``): the torch path on that
        GPU when torch sees one.

    Returns
    -------
    gpu : str or None
        The torch device of the GPU path; ``None``: detect on the CPU (compiled path).
    note : str or None
        Why a requested GPU is not used (``None`` when it is, or none was asked for).

    Raises
    ------
    ConfigError
        If ``device`` is neither ``"cpu"`` nor ``"cuda[:N]"``.
    """
    if not is_device(device):
        raise ConfigError(f"device: expected 'cpu' or 'cuda' (or 'cuda:N'), found {device!r}")
    if device == "cpu":
        return None, None
    try:
        torch = _torch()
    except DependencyNotInstalled as err:
        return None, f"{device} asked for, but {err}; detecting on the CPU"
    if not torch.cuda.is_available():
        return None, (
            f"{device} asked for, but torch {torch.__version__} sees no CUDA device; detecting "
            "on the CPU (compiled path, the same scores)"
        )
    index = int(device[5:]) if ":" in device else 0
    if index >= torch.cuda.device_count():
        return None, (
            f"{device} asked for, but torch sees {torch.cuda.device_count()} CUDA device(s); "
            "detecting on the CPU"
        )
    return device, None


def _nearest(torch: Any, x: Any, y: Any, precision: str) -> tuple[Any, Any]:
    """Exact nearest row of ``x`` for every row of ``y`` (relative coordinates), and its d^2."""
    n = x.shape[0]
    chunk = max(1, _CHUNK_ELEMENTS // max(1, n))
    index = torch.zeros(y.shape[0], dtype=torch.int64, device=y.device)
    d2 = torch.zeros(y.shape[0], dtype=torch.float64, device=y.device)
    xx = (x * x).sum(1)
    if precision == "mixed":
        x32 = x.float()
        xx32 = (x32 * x32).sum(1)
    for s in range(0, y.shape[0], chunk):
        yc = y[s : s + chunk]
        yy = (yc * yc).sum(1)
        if precision == "float64":
            dist = (yy[:, None] + xx[None, :] - 2.0 * (yc @ x.T)).clamp_min_(0.0)
            best = dist.argmin(1)
        else:
            yc32 = yc.float()
            dist32 = (yy.float()[:, None] + xx32[None, :] - 2.0 * (yc32 @ x32.T)).clamp_min_(0.0)
            k = min(_CANDIDATES, n)
            approx, cand = torch.topk(dist32, k, dim=1, largest=False)
            exact = ((x[cand] - yc[:, None, :]) ** 2).sum(2)
            best = cand.gather(1, exact.argmin(1, keepdim=True))[:, 0]
            # float32 error of each distance below err; certified when the k-th is beyond 2 err
            err = _ERROR_ULPS * 2.0**-24 * (yy + xx.max())
            doubtful = (approx[:, -1].double() - approx[:, 0].double()) <= 2.0 * err
            if k == n:
                doubtful[:] = False  # every crop point was re-measured
            rows = torch.nonzero(doubtful)[:, 0]
            step = max(1, _CHUNK_ELEMENTS // (3 * n))
            for r in range(0, len(rows), step):  # no certificate: all crop points, in float64
                sub = rows[r : r + step]
                full = ((x[None, :, :] - yc[sub][:, None, :]) ** 2).sum(2)
                best[sub] = full.argmin(1)
        # the distance the kept point really has, in float64 from coordinates
        index[s : s + chunk] = best
        d2[s : s + chunk] = ((x[best] - yc) ** 2).sum(1)
    return index, d2


def score_torch(
    scene_points: Points3,
    test_points: Points3,
    offsets: Array,
    bound_m: Array,
    entry_cells: NDArray[np.int64],
    entry_tables: tuple[Array, Array, Array, Array, NDArray[np.int64]],
    n_groups: int,
    radius_m: float,
    *,
    device: str = "cpu",
    precision: str | None = None,
    progress: Callable[[int], None] | None = None,
) -> Array:
    """Unnormalised group sums of every test point, on a torch device.

    Parameters
    ----------
    scene_points : (m, 3) float64
        Scene cloud, world frame, metres.
    test_points : (n, 3) float64
        Test points (crop centres), world frame, metres.
    offsets : (r, 3) float64
        Cell centroids relative to the anchor, metres.
    bound_m : (r,) float64
        Search bound of each cell, metres (no crop point strictly closer: the cell is dropped).
    entry_cells : (e,) int64
        Cell of each entry.
    entry_tables : tuple of arrays
        Per entry: rotated vectors ``(e, 3)`` (metres), ``1 / |v|^2`` (1/m^2), amplitude, rate
        and group index (as :func:`afford_sim.descriptors._multi_kernel.score_cells_compiled`).
    n_groups : int
        Number of (affordance, orientation) groups.
    radius_m : float
        Crop radius, metres (inclusive).
    device : str
        torch device (``"cpu"``, ``"cuda"``, ``"cuda:1"``).
    precision : {"float64", "mixed"}, optional
        Distance arithmetic (module docstring); ``"float64"`` on the CPU, ``"mixed"`` elsewhere.
    progress : callable, optional
        Called with 1 after each test point.

    Returns
    -------
    sums : (n, n_groups) float64
        Sum of the terms of each group.

    Raises
    ------
    DependencyNotInstalled
        Without torch.
    ConfigError
        For an unknown precision.
    """
    torch = _torch()
    dev = torch.device(device)
    precision = precision or ("float64" if dev.type == "cpu" else "mixed")
    if precision not in PRECISIONS:
        raise ConfigError(f"precision: expected one of {PRECISIONS}, found {precision!r}")
    vrot, inv_mag2, amp, rate, group = entry_tables

    def put(a: Any, dtype: Any = torch.float64) -> Any:
        return torch.as_tensor(np.ascontiguousarray(a), dtype=dtype, device=dev)

    pts = put(scene_points)
    offs = put(offsets)
    b2 = put(np.asarray(bound_m, float) ** 2)
    cells = put(entry_cells, torch.int64)
    v = put(vrot)
    coef = put(np.asarray(inv_mag2) * np.asarray(rate))
    amp_t = put(amp)
    group_t = put(group, torch.int64)
    r2 = float(radius_m) ** 2
    tests = np.ascontiguousarray(test_points, dtype=np.float64)
    out = np.zeros((len(tests), n_groups))
    tf32 = torch.backends.cuda.matmul.allow_tf32
    torch.backends.cuda.matmul.allow_tf32 = False  # the certificate assumes IEEE float32
    try:
        with torch.no_grad():
            for i, p in enumerate(tests):
                rel = pts - put(p)
                inside = (rel * rel).sum(1) <= r2  # the crop rule, in float64
                sums = torch.zeros(n_groups, dtype=torch.float64, device=dev)
                if bool(inside.any()):
                    x = rel[inside]
                    nn, d2 = _nearest(torch, x, offs, precision)
                    te = (x[nn] - offs)[cells] - v
                    u = (te * te).sum(1) * coef
                    keep = (d2 < b2)[cells] & (u < 40.0)
                    terms = torch.where(keep, amp_t * torch.exp(-u), torch.zeros_like(u))
                    sums.index_add_(0, group_t, terms)
                out[i] = sums.cpu().numpy()
                if progress is not None:
                    progress(1)
    finally:
        torch.backends.cuda.matmul.allow_tf32 = tf32
    return out


def score_multi_torch(
    scene: SceneIndex,
    test_points: Points3,
    desc: AgglomeratedDescriptor,
    config: MultiDetectionConfig | None = None,
    *,
    device: str = "cuda",
    precision: str | None = None,
    progress: Callable[[int], None] | None = None,
) -> Array:
    """Score every affordance and orientation at every test point on a torch device.

    The scores of :func:`~afford_sim.descriptors.multi_detection.score_multi` with
    ``method="compiled"`` (same bounds, same terms), computed by :func:`score_torch`.

    Parameters
    ----------
    scene : SceneIndex
        Scene cloud, world frame (z up), metres.
    test_points : (n, 3) float64
        Test points, world frame, metres.
    desc : AgglomeratedDescriptor
        Multi-affordance descriptor.
    config : MultiDetectionConfig, optional
        Score formula, alpha and ``bound_sigmas`` (``method`` is not read).
    device : str
        torch device.
    precision : {"float64", "mixed"}, optional
        Distance arithmetic (module docstring).
    progress : callable, optional
        Called with 1 after each test point.

    Returns
    -------
    scores : (n, n_affordances, n_orientations) float64
        Normalised scores in [0, 1].
    """
    from afford_sim._checks import check_points

    config = MultiDetectionConfig() if config is None else config
    pts = check_points(test_points, "test_points")
    tables, bound, norm = kernel_tables(desc, config)
    sums = score_torch(
        scene.points, pts, desc.centroids, bound, desc.entry_cells, tables, len(norm),
        desc.crop_radius_m, device=device, precision=precision, progress=progress,
    )  # fmt: skip
    scores = np.where(norm > 0, sums / np.where(norm > 0, norm, 1.0), 0.0)
    return scores.reshape(len(pts), desc.n_affordances, desc.n_orientations)
