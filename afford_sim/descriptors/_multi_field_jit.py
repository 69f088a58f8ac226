"""numba kernels of the field path (:mod:`afford_sim.descriptors.multi_field`; imported through it).

The loop of :func:`afford_sim.descriptors._multi_jit.score_points_pruned`, except that a cell
with a field level looks its nearest crop point up among the nearest points of the 8 field
nodes around its placed centroid, searching exactly only when none of them lies in the crop or
the centroid is outside the field. A node's nearest point is searched (exactly, over the whole
scene) the first time a query needs it and written into the field for every later query; two
threads that meet an unknown node at once both search it and write the same index (ties of
equidistant points aside), so the result does not depend on the threads' timing.
"""

# mypy: disable-error-code="no-untyped-def"

from __future__ import annotations

import os

os.environ.setdefault("NUMBA_THREADING_LAYER_PRIORITY", "omp workqueue tbb")

import numpy as np
from numba import njit, prange

from afford_sim.descriptors._multi_jit import (
    add_terms_pruned,
    cell_live,
    cell_nearest,
    count_true,
    nearest,
    seeded,
)

__all__ = ["mark_blocks", "score_points_field"]

_SHIFT = 2  # afford_sim.geometry.nearest_field.BLOCK_SHIFT
_MASK = (1 << _SHIFT) - 1
_UNKNOWN = -2  # afford_sim.geometry.nearest_field.UNKNOWN


@njit(inline="always", cache=True)
def node_floor(yx, yy, yz, lev, forigin, fstep, fdims):
    # the field node below-left of y on level lev, or -1 when y's 8 nodes are not all inside
    h = fstep[lev]
    ix = int(np.floor((yx - forigin[lev, 0]) / h))
    iy = int(np.floor((yy - forigin[lev, 1]) / h))
    iz = int(np.floor((yz - forigin[lev, 2]) / h))
    if ix < 0 or iy < 0 or iz < 0:
        return -1, 0, 0
    if ix >= fdims[lev, 0] - 1 or iy >= fdims[lev, 1] - 1 or iz >= fdims[lev, 2] - 1:
        return -1, 0, 0
    return ix, iy, iz


@njit(parallel=True, nogil=True, cache=True)
def mark_blocks(tests, offsets, level, forigin, fstep, fdims, bdims, bstart, mark):
    # every block that a lookup of these test points and cells may read (benign races: all
    # writers store True)
    for i in prange(tests.shape[0]):
        for j in range(offsets.shape[0]):
            lev = level[j]
            if lev < 0:
                continue
            ix, iy, iz = node_floor(
                tests[i, 0] + offsets[j, 0], tests[i, 1] + offsets[j, 1],
                tests[i, 2] + offsets[j, 2], lev, forigin, fstep, fdims,
            )  # fmt: skip
            if ix < 0:
                continue
            for bx in range(ix >> _SHIFT, ((ix + 1) >> _SHIFT) + 1):
                for by in range(iy >> _SHIFT, ((iy + 1) >> _SHIFT) + 1):
                    for bz in range(iz >> _SHIFT, ((iz + 1) >> _SHIFT) + 1):
                        mark[bstart[lev] + (bx * bdims[lev, 1] + by) * bdims[lev, 2] + bz] = True


@njit(inline="always", cache=True)
def field_node(lev, ix, iy, iz, seed, fld, fnodes, grd):
    # the nearest scene point of node (ix, iy, iz) of level lev, searched now if unknown (seeded
    # with point `seed`, a valid upper bound); -3 when the node's block has no memory.
    # fld and grd are tuples of the field's and the bucket grid's read-only arrays (numba
    # inlines functions of at most 30 arguments); fnodes, written here, is passed on its own
    # (a write through an array held in a tuple did not reach the caller's array in a prange)
    forigin, fstep, _, bdims, bstart, block_of = fld
    origin, b, dims, sf, sdims, pts, bucket_of, bstart_pts, blo, bhi = grd[:10]
    sstart, sbuckets, slo, shi = grd[10:]
    blk = block_of[
        bstart[lev] + ((ix >> _SHIFT) * bdims[lev, 1] + (iy >> _SHIFT)) * bdims[lev, 2]
        + (iz >> _SHIFT)
    ]  # fmt: skip
    if blk < 0:
        return -3
    side = _MASK + 1
    slot = (blk << (3 * _SHIFT)) + ((ix & _MASK) * side + (iy & _MASK)) * side + (iz & _MASK)
    k = fnodes[slot]
    if k != _UNKNOWN:
        return k
    h = fstep[lev]
    nx = forigin[lev, 0] + ix * h
    ny = forigin[lev, 1] + iy * h
    nz = forigin[lev, 2] + iz * h
    best2, best_k = seeded(seed, nx, ny, nz, np.inf, pts)
    # crop ball of infinite radius about the node itself: a plain nearest neighbour
    best2, best_k = nearest(
        nx, ny, nz, nx, ny, nz, np.inf, best2, best_k,
        origin, b, dims, sf, sdims, pts, bucket_of, bstart_pts, blo, bhi, sstart, sbuckets,
        slo, shi,
    )  # fmt: skip
    fnodes[slot] = best_k
    return best_k


@njit(inline="always", cache=True)
def lookup(yx, yy, yz, px, py, pz, r2, best2, lev, seed, fld, fnodes, grd):
    # nearest crop point among the 8 nodes' nearest points within best2; -2 when the field
    # cannot answer (outside it, a block without memory, or no candidate in the crop)
    forigin, fstep, fdims = fld[0], fld[1], fld[2]
    pts = grd[5]
    ix, iy, iz = node_floor(yx, yy, yz, lev, forigin, fstep, fdims)
    if ix < 0:
        return best2, -2
    best_k = -1
    in_crop = False
    s = seed
    for cx in range(2):
        for cy in range(2):
            for cz in range(2):
                k = field_node(lev, ix + cx, iy + cy, iz + cz, s, fld, fnodes, grd)
                if k == -3:
                    return best2, -2
                if k < 0:
                    continue
                s = k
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
    need, total, alive0,
    forigin, fstep, fdims, bdims, bstart, block_of, fnodes,
    origin, b, dims, sf, sdims, pts, bucket_of, bstart_pts, blo, bhi, sstart, sbuckets, slo, shi,
    out, alive_out, n_exact,
):  # fmt: skip
    # score_points_pruned with field lookups for cells with a level; need = -inf keeps every
    # group (no pruning)
    n_groups = need.shape[0]
    fld = (forigin, fstep, fdims, bdims, bstart, block_of)
    grd = (origin, b, dims, sf, sdims, pts, bucket_of, bstart_pts, blo, bhi, sstart, sbuckets, slo,
           shi)  # fmt: skip
    for i in prange(tests.shape[0]):
        px = tests[i, 0]
        py = tests[i, 1]
        pz = tests[i, 2]
        rem = total.copy()
        alive = alive0[i].copy()
        n_alive = count_true(alive)
        seed = -1
        exact = 0
        for j in range(offsets.shape[0]):
            if n_alive == 0:
                break
            if not cell_live(j, cstart, ccount, group, alive):
                continue
            yx = px + offsets[j, 0]
            yy = py + offsets[j, 1]
            yz = pz + offsets[j, 2]
            best_k = -2
            tx = ty = tz = 0.0
            if level[j] >= 0:
                _, best_k = lookup(
                    yx, yy, yz, px, py, pz, r2, bound2[j], level[j], seed, fld, fnodes, grd
                )
                if best_k >= 0:
                    tx = pts[best_k, 0] - yx
                    ty = pts[best_k, 1] - yy
                    tz = pts[best_k, 2] - yz
            if best_k == -2:  # exact search, seeded as the compiled path
                exact += 1
                best_k, tx, ty, tz = cell_nearest(
                    px, py, pz, offsets[j], bound2[j], seed, r2,
                    origin, b, dims, sf, sdims, pts, bucket_of, bstart_pts, blo, bhi, sstart,
                    sbuckets, slo, shi,
                )  # fmt: skip
            if best_k >= 0:
                seed = best_k
            n_alive = add_terms_pruned(
                i, j, best_k >= 0, tx, ty, tz, cstart, ccount, group, vrot, inv_mag2, amp, rate,
                need, rem, alive, out, n_alive,
            )  # fmt: skip
        for g in range(n_groups):
            alive_out[i, g] = alive[g]
        n_exact[i] = exact
