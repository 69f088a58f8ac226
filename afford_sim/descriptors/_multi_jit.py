"""numba kernels of :mod:`afford_sim.descriptors._multi_kernel` (imported only through it).

Module-level so that numba caches the compiled code beside this file (``cache=True``): the
first use on a machine compiles for about ten seconds, later processes load in well under one.
"""

# mypy: disable-error-code="no-untyped-def"

from __future__ import annotations

import os

# numba tries TBB first; an old libtbb on the path (one ships beside some wheels) makes it warn
# on every run before falling back. OpenMP, then numba's own work queue, always work here.
os.environ.setdefault("NUMBA_THREADING_LAYER_PRIORITY", "omp workqueue tbb")

import numpy as np
from numba import njit, prange

__all__ = ["nearest_many", "score_points", "score_points_pruned"]


@njit(inline="always", cache=True)
def box_d2(yx, yy, yz, lo, hi, c):
    # branch-free (lo <= hi, so at most one of the two differences is positive); an empty
    # super-cell has lo = +inf, hi = -inf and is infinitely far
    tx = max(lo[c, 0] - yx, yx - hi[c, 0], 0.0)
    ty = max(lo[c, 1] - yy, yy - hi[c, 1], 0.0)
    tz = max(lo[c, 2] - yz, yz - hi[c, 2], 0.0)
    return tx * tx + ty * ty + tz * tz

@njit(inline="always", cache=True)
def scan(c, yx, yy, yz, px, py, pz, r2, best2, best_k, pts, bstart):
    for k in range(bstart[c], bstart[c + 1]):
        dx = pts[k, 0] - yx
        dy = pts[k, 1] - yy
        dz = pts[k, 2] - yz
        d2 = dx * dx + dy * dy + dz * dz
        if d2 < best2:
            cx = pts[k, 0] - px
            cy = pts[k, 1] - py
            cz = pts[k, 2] - pz
            if cx * cx + cy * cy + cz * cz <= r2:
                best2 = d2
                best_k = k
    return best2, best_k

@njit(inline="always", cache=True)
def scan_free(c, yx, yy, yz, best2, best_k, pts, bstart):
    # the crop cannot exclude any point closer than best2 (see nearest): a plain minimum
    for k in range(bstart[c], bstart[c + 1]):
        dx = pts[k, 0] - yx
        dy = pts[k, 1] - yy
        dz = pts[k, 2] - yz
        d2 = dx * dx + dy * dy + dz * dz
        if d2 < best2:
            best2 = d2
            best_k = k
    return best2, best_k

@njit(inline="always", cache=True)
def scan_bucket(free, c, yx, yy, yz, px, py, pz, r2, best2, best_k, pts, bstart):
    if free:
        return scan_free(c, yx, yy, yz, best2, best_k, pts, bstart)
    return scan(c, yx, yy, yz, px, py, pz, r2, best2, best_k, pts, bstart)

@njit(inline="always", cache=True)
def axis_range(v, r, o, size, n):
    lo = np.floor((v - r - o) / size)
    hi = np.floor((v + r - o) / size)
    i0 = 0 if lo < 0.0 else (n if lo > n else int(lo))
    i1 = -1 if hi < 0.0 else (n - 1 if hi > n - 1 else int(hi))
    return i0, i1

@njit(nogil=True, cache=True)
def nearest(
    yx, yy, yz, px, py, pz, r2, best2, best_k,
    origin, b, dims, sf, sdims, pts, bucket_of, bstart, blo, bhi, sstart, sbuckets, slo, shi,
):  # fmt: skip
    r = np.sqrt(best2)
    # every candidate lies within r of y; when that ball is inside the crop ball, no point
    # closer than best2 can be outside the crop and the per-point crop test is skipped
    ex = yx - px
    ey = yy - py
    ez = yz - pz
    free = (np.sqrt(ex * ex + ey * ey + ez * ez) + r) * (1.0 + 1e-12) <= np.sqrt(r2)
    if r <= 1.5 * b:
        x0, x1 = axis_range(yx, r, origin[0], b, dims[0])
        y0, y1 = axis_range(yy, r, origin[1], b, dims[1])
        z0, z1 = axis_range(yz, r, origin[2], b, dims[2])
        for ix in range(x0, x1 + 1):
            for iy in range(y0, y1 + 1):
                base = (ix * dims[1] + iy) * dims[2]
                for iz in range(z0, z1 + 1):
                    c = bucket_of[base + iz]
                    if c < 0 or box_d2(yx, yy, yz, blo, bhi, c) >= best2:
                        continue
                    best2, best_k = scan_bucket(
                        free, c, yx, yy, yz, px, py, pz, r2, best2, best_k, pts, bstart
                    )
        return best2, best_k
    s = b * sf
    x0, x1 = axis_range(yx, r, origin[0], s, sdims[0])
    y0, y1 = axis_range(yy, r, origin[1], s, sdims[1])
    z0, z1 = axis_range(yz, r, origin[2], s, sdims[2])
    for ix in range(x0, x1 + 1):
        for iy in range(y0, y1 + 1):
            base = (ix * sdims[1] + iy) * sdims[2]
            for iz in range(z0, z1 + 1):
                q = base + iz
                if sstart[q] == sstart[q + 1] or box_d2(yx, yy, yz, slo, shi, q) >= best2:
                    continue
                for m in range(sstart[q], sstart[q + 1]):
                    c = sbuckets[m]
                    if box_d2(yx, yy, yz, blo, bhi, c) >= best2:
                        continue
                    best2, best_k = scan_bucket(
                        free, c, yx, yy, yz, px, py, pz, r2, best2, best_k, pts, bstart
                    )
    return best2, best_k

@njit(parallel=True, nogil=True, cache=True)
def nearest_many(
    queries, centres, r2, bound2,
    origin, b, dims, sf, sdims, pts, bucket_of, bstart, blo, bhi, sstart, sbuckets, slo, shi,
    out_k, out_d2,
):  # fmt: skip
    for i in prange(queries.shape[0]):
        d2, k = nearest(
            queries[i, 0], queries[i, 1], queries[i, 2],
            centres[i, 0], centres[i, 1], centres[i, 2], r2, bound2[i], -1,
            origin, b, dims, sf, sdims, pts, bucket_of, bstart, blo, bhi, sstart,
            sbuckets, slo, shi,
        )  # fmt: skip
        out_k[i] = k
        out_d2[i] = d2

@njit(inline="always", cache=True)
def closer_seed(seed, yx, yy, yz, best2, best_k, pts):
    # point `seed` replaces the start when it is strictly nearer to y (a real point: exact)
    if seed >= 0 and seed != best_k:
        dx = pts[seed, 0] - yx
        dy = pts[seed, 1] - yy
        dz = pts[seed, 2] - yz
        s2 = dx * dx + dy * dy + dz * dz
        if s2 < best2:
            return s2, seed
    return best2, best_k

@njit(inline="always", cache=True)
def seeded(seed, yx, yy, yz, best2, pts):
    # the search's start: point `seed` (a real point, so a valid upper bound) when it is nearer
    # to y than best2, else nothing found yet within best2
    return closer_seed(seed, yx, yy, yz, best2, -1, pts)

@njit(inline="always", cache=True)
def cell_nearest(
    px, py, pz, oj, bound2, seed, r2,
    origin, b, dims, sf, sdims, pts, bucket_of, bstart, blo, bhi, sstart, sbuckets, slo, shi,
):  # fmt: skip
    # the nearest crop point of test point p's cell centroid p + oj within the cell's bound,
    # seeded with the previous query's answer (a real crop point: a valid, tight upper bound)
    yx = px + oj[0]
    yy = py + oj[1]
    yz = pz + oj[2]
    best2, best_k = seeded(seed, yx, yy, yz, bound2, pts)
    best2, best_k = nearest(
        yx, yy, yz, px, py, pz, r2, best2, best_k,
        origin, b, dims, sf, sdims, pts, bucket_of, bstart, blo, bhi, sstart, sbuckets, slo, shi,
    )  # fmt: skip
    if best_k < 0:
        return -1, 0.0, 0.0, 0.0
    return best_k, pts[best_k, 0] - yx, pts[best_k, 1] - yy, pts[best_k, 2] - yz

@njit(inline="always", cache=True)
def entry_term(e, tx, ty, tz, vrot, inv_mag2, amp, rate):
    dx = tx - vrot[e, 0]
    dy = ty - vrot[e, 1]
    dz = tz - vrot[e, 2]
    u = (dx * dx + dy * dy + dz * dz) * inv_mag2[e] * rate[e]
    if u < 40.0:  # beyond, the term is below 4.3e-18 of its amplitude: dropped
        return amp[e] * np.exp(-u)
    return 0.0

@njit(parallel=True, nogil=True, cache=True)
def score_points(
    tests, offsets, bound2, cstart, ccount, vrot, inv_mag2, amp, rate, group, r2,
    origin, b, dims, sf, sdims, pts, bucket_of, bstart, blo, bhi, sstart, sbuckets, slo, shi,
    out, n_found,
):  # fmt: skip
    for i in prange(tests.shape[0]):
        px = tests[i, 0]
        py = tests[i, 1]
        pz = tests[i, 2]
        seed = -1
        found = 0
        for j in range(offsets.shape[0]):
            best_k, tx, ty, tz = cell_nearest(
                px, py, pz, offsets[j], bound2[j], seed, r2,
                origin, b, dims, sf, sdims, pts, bucket_of, bstart, blo, bhi, sstart,
                sbuckets, slo, shi,
            )  # fmt: skip
            if best_k < 0:
                continue
            seed = best_k
            found += 1
            for e in range(cstart[j], cstart[j] + ccount[j]):
                out[i, group[e]] += entry_term(e, tx, ty, tz, vrot, inv_mag2, amp, rate)
        n_found[i] = found

@njit(inline="always", cache=True)
def count_true(mask):
    n = 0
    for g in range(mask.shape[0]):
        if mask[g]:
            n += 1
    return n

@njit(inline="always", cache=True)
def cell_live(j, cstart, ccount, group, alive):
    # whether any of cell j's entries belongs to a group still alive
    for e in range(cstart[j], cstart[j] + ccount[j]):
        if alive[group[e]]:
            return True
    return False

@njit(inline="always", cache=True)
def add_terms_pruned(
    i, j, found, tx, ty, tz, cstart, ccount, group, vrot, inv_mag2, amp, rate, need, rem, alive,
    out, n_alive,
):  # fmt: skip
    # cell j's terms into the sums of its live groups (none when no point was found), each
    # group's remaining amplitude lowered, and a group dropped once it cannot reach need
    for e in range(cstart[j], cstart[j] + ccount[j]):
        g = group[e]
        if not alive[g]:
            continue
        if found:
            out[i, g] += entry_term(e, tx, ty, tz, vrot, inv_mag2, amp, rate)
        rem[g] -= amp[e]
        if out[i, g] + rem[g] < need[g]:
            alive[g] = False
            n_alive -= 1
    return n_alive

@njit(parallel=True, nogil=True, cache=True)
def score_points_pruned(
    tests, offsets, bound2, cstart, ccount, vrot, inv_mag2, amp, rate, group, r2,
    need, total, alive0, seed_cell, n_seed_cells,
    origin, b, dims, sf, sdims, pts, bucket_of, bstart, blo, bhi, sstart, sbuckets, slo, shi,
    out, alive_out, n_found,
):  # fmt: skip
    # score_points, but a group stops once its sum so far plus the amplitudes of its entries not
    # yet visited (each term is at most its amplitude) is below need, and a cell is searched
    # only while one of its groups is alive (the argument: _multi_kernel, item 5). Searched
    # cells are far apart in the heaviest-first order, so a search starts from the nearer of
    # the last searched cell's answer and the last answer in its seed cell (item 2).
    n_groups = need.shape[0]
    for i in prange(tests.shape[0]):
        px = tests[i, 0]
        py = tests[i, 1]
        pz = tests[i, 2]
        rem = total.copy()
        alive = alive0[i].copy()
        n_alive = count_true(alive)
        last = np.full(n_seed_cells, -1, dtype=np.int64)
        seed = -1
        found = 0
        for j in range(offsets.shape[0]):
            if n_alive == 0:
                break
            if not cell_live(j, cstart, ccount, group, alive):
                continue
            yx = px + offsets[j, 0]
            yy = py + offsets[j, 1]
            yz = pz + offsets[j, 2]
            best2, best_k = seeded(seed, yx, yy, yz, bound2[j], pts)
            best2, best_k = closer_seed(last[seed_cell[j]], yx, yy, yz, best2, best_k, pts)
            best2, best_k = nearest(
                yx, yy, yz, px, py, pz, r2, best2, best_k,
                origin, b, dims, sf, sdims, pts, bucket_of, bstart, blo, bhi, sstart, sbuckets,
                slo, shi,
            )  # fmt: skip
            tx = 0.0
            ty = 0.0
            tz = 0.0
            if best_k >= 0:
                tx = pts[best_k, 0] - yx
                ty = pts[best_k, 1] - yy
                tz = pts[best_k, 2] - yz
                seed = best_k
                last[seed_cell[j]] = best_k
                found += 1
            n_alive = add_terms_pruned(
                i, j, best_k >= 0, tx, ty, tz, cstart, ccount, group, vrot, inv_mag2, amp, rate,
                need, rem, alive, out, n_alive,
            )  # fmt: skip
        for g in range(n_groups):
            alive_out[i, g] = alive[g]
        n_found[i] = found
