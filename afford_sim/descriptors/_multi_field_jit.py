"""numba kernel of the field path (:mod:`afford_sim.descriptors.multi_field`; imported through it).

The same loop as :func:`afford_sim.descriptors._multi_jit.score_points`, except that a cell
with a field level looks its nearest crop point up among the nearest points of the 8 field
nodes around its placed centroid, searching exactly only when none of them lies in the crop or
the centroid is outside the field.
"""

# mypy: disable-error-code="no-untyped-def"

from __future__ import annotations

import os

os.environ.setdefault("NUMBA_THREADING_LAYER_PRIORITY", "omp workqueue tbb")

import numpy as np
from numba import njit, prange

from afford_sim.descriptors._multi_jit import cell_nearest, entry_term

__all__ = ["score_points_field"]


@njit(inline="always", cache=True)
def lookup(yx, yy, yz, px, py, pz, r2, best2, lev, forigin, fstep, fdims, fstart, fnear, pts):
    # nearest crop point among the 8 nodes' nearest points; -2 when the field cannot answer
    h = fstep[lev]
    fx = (yx - forigin[lev, 0]) / h
    fy = (yy - forigin[lev, 1]) / h
    fz = (yz - forigin[lev, 2]) / h
    ix = int(np.floor(fx))
    iy = int(np.floor(fy))
    iz = int(np.floor(fz))
    d0 = fdims[lev, 0]
    d1 = fdims[lev, 1]
    d2 = fdims[lev, 2]
    if ix < 0 or iy < 0 or iz < 0 or ix >= d0 - 1 or iy >= d1 - 1 or iz >= d2 - 1:
        return best2, -2
    base = fstart[lev]
    best_k = -1
    in_crop = False
    for cx in range(2):
        for cy in range(2):
            for cz in range(2):
                k = fnear[base + ((ix + cx) * d1 + iy + cy) * d2 + iz + cz]
                ex = pts[k, 0] - px
                ey = pts[k, 1] - py
                ez = pts[k, 2] - pz
                if ex * ex + ey * ey + ez * ez > r2:
                    continue
                in_crop = True
                dx = pts[k, 0] - yx
                dy = pts[k, 1] - yy
                dz = pts[k, 2] - yz
                d = dx * dx + dy * dy + dz * dz
                if d < best2:
                    best2 = d
                    best_k = k
    if not in_crop:
        return best2, -2
    return best2, best_k


@njit(parallel=True, nogil=True, cache=True)
def score_points_field(
    tests, offsets, bound2, level, cstart, ccount, vrot, inv_mag2, amp, rate, group, r2,
    forigin, fstep, fdims, fstart, fnear,
    origin, b, dims, sf, sdims, pts, bucket_of, bstart, blo, bhi, sstart, sbuckets, slo, shi,
    out, n_exact,
):  # fmt: skip
    for i in prange(tests.shape[0]):
        px = tests[i, 0]
        py = tests[i, 1]
        pz = tests[i, 2]
        seed = -1
        exact = 0
        for j in range(offsets.shape[0]):
            yx = px + offsets[j, 0]
            yy = py + offsets[j, 1]
            yz = pz + offsets[j, 2]
            best_k = -2
            best2 = bound2[j]
            tx = ty = tz = 0.0
            if level[j] >= 0:
                best2, best_k = lookup(
                    yx, yy, yz, px, py, pz, r2, best2, level[j], forigin, fstep, fdims,
                    fstart, fnear, pts,
                )  # fmt: skip
            if best_k == -2:  # exact search, seeded as the compiled path
                exact += 1
                best_k, tx, ty, tz = cell_nearest(
                    px, py, pz, offsets[j], bound2[j], seed, r2,
                    origin, b, dims, sf, sdims, pts, bucket_of, bstart, blo, bhi, sstart,
                    sbuckets, slo, shi,
                )  # fmt: skip
            elif best_k >= 0:
                tx = pts[best_k, 0] - yx
                ty = pts[best_k, 1] - yy
                tz = pts[best_k, 2] - yz
            if best_k < 0:
                continue
            seed = best_k
            for e in range(cstart[j], cstart[j] + ccount[j]):
                out[i, group[e]] += entry_term(e, tx, ty, tz, vrot, inv_mag2, amp, rate)
        n_exact[i] = exact
