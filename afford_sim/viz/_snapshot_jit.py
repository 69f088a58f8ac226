"""numba kernel of :mod:`afford_sim.viz.snapshot` (imported only through it).

Module-level so that numba caches the compiled code beside this file (``cache=True``).
"""

# mypy: disable-error-code="no-untyped-def"

from __future__ import annotations

from numba import njit

__all__ = ["splat"]


@njit(cache=True, nogil=True)
def splat(u0, v0, d, rgb, radius, width, height, depth, image, stamp, pass_id):
    # One layer's points, in their order, into the z-buffer; returns the last pass id used.
    # Passes: the (du, dv) offsets of a radius x radius splat, in render_snapshot's order. In a
    # pass a pixel takes the nearest of its points (ties: the later point), and only if that
    # is nearer than the depth the earlier passes left; in place, a point replaces the pixel
    # when nearer than its depth, or as near and written by this same pass (stamp).
    n = len(d)
    for du in range(-radius + 1, radius + 1):
        for dv in range(-radius + 1, radius + 1):
            pass_id += 1
            for i in range(n):
                iu = u0[i] + du
                iv = v0[i] + dv
                if iu < 0 or iu >= width or iv < 0 or iv >= height:
                    continue
                f = iv * width + iu
                di = d[i]
                cur = depth[f]
                if di < cur or (di == cur and stamp[f] == pass_id):
                    depth[f] = di
                    image[f, 0] = rgb[i, 0]
                    image[f, 1] = rgb[i, 1]
                    image[f, 2] = rgb[i, 2]
                    stamp[f] = pass_id
    return pass_id
