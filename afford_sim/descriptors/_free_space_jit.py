"""numba kernel of :mod:`afford_sim.descriptors.free_space_compiled` (imported only through it).

Module-level so that numba caches the compiled code beside this file (``cache=True``).
"""

# mypy: disable-error-code="no-untyped-def"

from __future__ import annotations

import os

os.environ.setdefault("NUMBA_THREADING_LAYER_PRIORITY", "omp workqueue tbb")

import numpy as np
from numba import njit, prange

__all__ = ["count_blocked_many"]

_PAD = 1e-9
"""Metres added to every box in the pruning tests (pruning must never drop a counted point)."""


@njit(inline="always", cache=True)
def overlaps(lo, hi, c, p, rot, cl, hl):
    # does the box lo[c]..hi[c] (world) meet the object's box cl +- hl (local frame)?
    # world box centre and half extents -> local frame (rows of rot^T are rot's columns)
    bx = 0.5 * (lo[c, 0] + hi[c, 0]) - p[0]
    by = 0.5 * (lo[c, 1] + hi[c, 1]) - p[1]
    bz = 0.5 * (lo[c, 2] + hi[c, 2]) - p[2]
    hx = 0.5 * (hi[c, 0] - lo[c, 0])
    hy = 0.5 * (hi[c, 1] - lo[c, 1])
    hz = 0.5 * (hi[c, 2] - lo[c, 2])
    for j in range(3):
        lc = bx * rot[0, j] + by * rot[1, j] + bz * rot[2, j]
        lh = hx * abs(rot[0, j]) + hy * abs(rot[1, j]) + hz * abs(rot[2, j])
        if abs(lc - cl[j]) > hl[j] + lh + _PAD:
            return False
    return True


@njit(inline="always", cache=True)
def axis_range(v, r, o, size, n):
    lo = np.floor((v - r - o) / size)
    hi = np.floor((v + r - o) / size)
    i0 = 0 if lo < 0.0 else (n if lo > n else int(lo))
    i1 = -1 if hi < 0.0 else (n - 1 if hi > n - 1 else int(hi))
    return i0, i1


@njit(nogil=True, cache=True)
def count_blocked(
    p, rot, vm, vlo, vdims, occ, min_points,
    origin, b, sf, sdims, pts, bstart, blo, bhi, sstart, sbuckets, slo, shi,
):  # fmt: skip
    # the object's box of blocked voxels, local frame: centre cl, half extents hl
    cl = np.zeros(3)
    hl = np.zeros(3)
    for j in range(3):
        lo_m = vlo[j] * vm
        hi_m = (vlo[j] + vdims[j]) * vm
        cl[j] = 0.5 * (lo_m + hi_m)
        hl[j] = 0.5 * (hi_m - lo_m)
    # its world box: centre p + rot cl, half extents |rot| hl
    s = b * sf
    ranges = np.zeros((3, 2), dtype=np.int64)
    for j in range(3):
        cw = p[j] + rot[j, 0] * cl[0] + rot[j, 1] * cl[1] + rot[j, 2] * cl[2]
        hw = abs(rot[j, 0]) * hl[0] + abs(rot[j, 1]) * hl[1] + abs(rot[j, 2]) * hl[2] + _PAD
        i0, i1 = axis_range(cw, hw, origin[j], s, sdims[j])
        ranges[j, 0] = i0
        ranges[j, 1] = i1
    count = 0
    d1 = vdims[1]
    d2 = vdims[2]
    for ix in range(ranges[0, 0], ranges[0, 1] + 1):
        for iy in range(ranges[1, 0], ranges[1, 1] + 1):
            base = (ix * sdims[1] + iy) * sdims[2]
            for iz in range(ranges[2, 0], ranges[2, 1] + 1):
                q = base + iz
                if sstart[q] == sstart[q + 1] or not overlaps(slo, shi, q, p, rot, cl, hl):
                    continue
                for m in range(sstart[q], sstart[q + 1]):
                    c = sbuckets[m]
                    if not overlaps(blo, bhi, c, p, rot, cl, hl):
                        continue
                    for k in range(bstart[c], bstart[c + 1]):
                        # the arithmetic of count_blocking_points: ((x - p) @ rot) / vm, floored
                        dx = pts[k, 0] - p[0]
                        dy = pts[k, 1] - p[1]
                        dz = pts[k, 2] - p[2]
                        c0 = np.floor((dx * rot[0, 0] + dy * rot[1, 0] + dz * rot[2, 0]) / vm)
                        c0 -= vlo[0]
                        if c0 < 0 or c0 >= vdims[0]:
                            continue
                        c1 = np.floor((dx * rot[0, 1] + dy * rot[1, 1] + dz * rot[2, 1]) / vm)
                        c1 -= vlo[1]
                        if c1 < 0 or c1 >= d1:
                            continue
                        c2 = np.floor((dx * rot[0, 2] + dy * rot[1, 2] + dz * rot[2, 2]) / vm)
                        c2 -= vlo[2]
                        if c2 < 0 or c2 >= d2:
                            continue
                        if occ[(int(c0) * d1 + int(c1)) * d2 + int(c2)]:
                            count += 1
                            if count >= min_points:
                                return count
    return count


@njit(parallel=True, nogil=True, cache=True)
def count_blocked_many(
    tests, ti, ta, to, rot, vm, vlo, vdims, occ_start, occ, min_points,
    origin, b, sf, sdims, pts, bstart, blo, bhi, sstart, sbuckets, slo, shi, out,
):  # fmt: skip
    for t in prange(ti.shape[0]):
        a = ta[t]
        if vdims[a, 0] == 0:
            out[t] = 0
            continue
        out[t] = count_blocked(
            tests[ti[t]], rot[to[t]], vm[a], vlo[a], vdims[a],
            occ[occ_start[a] : occ_start[a + 1]], min_points,
            origin, b, sf, sdims, pts, bstart, blo, bhi, sstart, sbuckets, slo, shi,
        )  # fmt: skip
