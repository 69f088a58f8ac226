"""A picture of a scene with query objects at their poses: numpy point splatting, no OpenGL.

The demo must draw its validated placements on any machine, with or without an EGL/OSMesa
backend, so this renders a z-buffered point splat with a pinhole camera: the scene cloud coloured
by height and lightly shaded by depth, and each object's surface (area-sampled from its mesh at
its ``T_world_object``) in a flat colour (green: physically validated, red: failed, amber: not
checked), ringed so that small objects show in a big room. The camera looks down at the scene's
centre from above one side (elevation ``elevation_deg``); scene points within ``cull_m`` of the
bounding-box face nearest the camera are dropped, so a wall there does not hide the room.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from afford_sim._checks import check_points, check_pose
from afford_sim._typing import Array, Points3, Pose
from afford_sim.errors import ConfigError
from afford_sim.geometry.mesh import TriangleMesh
from afford_sim.geometry.sampling import sample_surface
from afford_sim.geometry.transforms import transform_points

__all__ = ["SnapshotObject", "render_snapshot", "verdict_colour"]

_COLOURS = {
    "stable": (40, 200, 70),
    "failed": (220, 50, 40),
    "unchecked": (240, 170, 30),
}


def verdict_colour(verdict: str | None) -> tuple[int, int, int]:
    """RGB colour of an object with this physics verdict (None: not validated)."""
    if verdict is None:
        return _COLOURS["unchecked"]
    return _COLOURS["stable"] if verdict == "stable" else _COLOURS["failed"]


@dataclass(frozen=True)
class SnapshotObject:
    """A query object to draw.

    Attributes
    ----------
    mesh : TriangleMesh
        Object mesh, object frame, metres.
    T_world_object : (4, 4) float64
        Pose of the object.
    colour : (3,) int
        RGB, 0..255.
    """

    mesh: TriangleMesh
    T_world_object: Pose
    colour: tuple[int, int, int]


def _camera(lo: Array, hi: Array, elevation_deg: float) -> tuple[Array, Array]:
    """Camera centre and world-to-camera rotation (x right, y down, z forward)."""
    centre = 0.5 * (lo + hi)
    size = float(np.linalg.norm(hi - lo))
    el = np.radians(elevation_deg)
    eye = centre + size * np.array([0.0, -np.cos(el), np.sin(el)])
    forward = centre - eye
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    down = np.cross(forward, right)
    return eye, np.stack([right, down, forward])


def render_snapshot(
    scene_points: Points3,
    objects: Sequence[SnapshotObject] = (),
    *,
    width: int = 960,
    height: int = 720,
    elevation_deg: float = 55.0,
    cull_m: float = 0.12,
    object_points: int = 20_000,
    rng: np.random.Generator | None = None,
    compiled: bool = True,
) -> np.ndarray:
    """Render the scene cloud and the objects to an RGB image.

    Parameters
    ----------
    scene_points : (n, 3) float64
        Scene cloud, world frame (z up), metres.
    objects : sequence of SnapshotObject
        Objects drawn at their poses.
    width, height : int
        Image size, pixels.
    elevation_deg : float
        Camera elevation above the horizontal, degrees (looking from the -y side).
    cull_m : float
        Scene points this close to the bounding-box face nearest the camera (min y) are not drawn.
    object_points : int
        Surface samples per object.
    rng : numpy.random.Generator, optional
        Source of the object surface samples; ``None`` means ``default_rng(0)`` (same picture for
        the same input).
    compiled : bool
        Splat with the numba kernel (it took the learn3 demo's files stage, 620k points drawn,
        from 1.7 to 1.3-1.4 s); the same picture to the byte. Without numba, or with ``False``,
        numpy.

    Returns
    -------
    image : (height, width, 3) uint8
        The picture, row 0 at the top.

    Raises
    ------
    ShapeError
        Bad point arrays or poses.
    ConfigError
        A non-positive image size.
    """
    pts = check_points(scene_points, "scene_points", min_count=1)
    if width < 8 or height < 8:
        raise ConfigError(f"width, height: expected >= 8 pixels, found {width} x {height}")
    rng = np.random.default_rng(0) if rng is None else rng
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    eye, R = _camera(lo, hi, elevation_deg)
    keep = pts[:, 1] > lo[1] + cull_m
    if keep.sum() >= 1:
        pts = pts[keep]
    z = pts[:, 2]
    t = (z - lo[2]) / max(float(hi[2] - lo[2]), 1e-9)
    base = np.stack([120 + 100 * t, 125 + 90 * t, 140 + 60 * (1 - t)], axis=1)
    layers: list[tuple[Array, Array, int]] = [(pts, base, 1)]
    for k, obj in enumerate(objects):
        T = check_pose(obj.T_world_object, f"objects[{k}].T_world_object")
        surface = transform_points(T, sample_surface(obj.mesh, object_points, rng).points)
        colour = np.broadcast_to(np.asarray(obj.colour, dtype=np.float64), surface.shape)
        layers.append((surface, colour, 2))
    focal = 0.9 * width
    depth = np.full((height, width), np.inf)
    image = np.full((height, width, 3), 250.0)
    near = np.inf
    far = 0.0
    projected = []
    for points, colours, radius in layers:
        cam = (points - eye) @ R.T
        front = cam[:, 2] > 1e-3
        cam, colours = cam[front], colours[front]
        u = focal * cam[:, 0] / cam[:, 2] + 0.5 * width
        v = focal * cam[:, 1] / cam[:, 2] + 0.5 * height
        projected.append((u, v, cam[:, 2], colours, radius))
        if len(cam):
            near, far = min(near, float(cam[:, 2].min())), max(far, float(cam[:, 2].max()))
    kernel = _splat_kernel() if compiled else None
    stamp = np.zeros(height * width, dtype=np.int64) if kernel is not None else None
    pass_id = 0
    for u, v, d, colours, radius in projected:
        shade = 1.0 - 0.45 * (d - near) / max(far - near, 1e-9)
        rgb = colours * shade[:, None] if radius == 1 else colours * (0.55 + 0.45 * shade[:, None])
        if kernel is not None:
            pass_id = kernel(np.floor(u).astype(np.int64), np.floor(v).astype(np.int64), d,
                             np.ascontiguousarray(rgb, dtype=np.float64), radius, width, height,
                             depth.reshape(-1), image.reshape(-1, 3), stamp, pass_id)  # fmt: skip
        else:
            _splat_numpy(u, v, d, rgb, radius, width, height, depth, image)
    for obj in objects:  # a ring around each object so that small ones are seen in a big room
        c = (np.asarray(obj.T_world_object)[:3, 3] - eye) @ R.T
        if c[2] <= 1e-3:
            continue
        cu, cv = focal * c[0] / c[2] + 0.5 * width, focal * c[1] / c[2] + 0.5 * height
        # the ring (radius 16 +- 1.6 px) lies inside an 18 px box around its centre
        x0, x1 = max(0, int(np.floor(cu - 18))), min(width, int(np.ceil(cu + 18)) + 1)
        y0, y1 = max(0, int(np.floor(cv - 18))), min(height, int(np.ceil(cv + 18)) + 1)
        if x0 >= x1 or y0 >= y1:
            continue
        yy, xx = np.mgrid[y0:y1, x0:x1]
        ring = np.abs(np.hypot(xx - cu, yy - cv) - 16.0) < 1.6
        image[y0:y1, x0:x1][ring] = obj.colour
    return np.clip(image, 0, 255).astype(np.uint8)


def _splat_numpy(u: Array, v: Array, d: Array, rgb: Array, radius: int, width: int, height: int,
                 depth: Array, image: Array) -> None:  # fmt: skip
    """One layer into the z-buffer with numpy (the reference of ``_snapshot_jit.splat``)."""
    # far first, so that the nearest write wins; sorted once per layer: a pass's subset of a
    # stably sorted sequence is the stable sort of that subset
    order = np.argsort(-d, kind="stable")
    u0, v0 = np.floor(u[order]).astype(np.int64), np.floor(v[order]).astype(np.int64)
    d, rgb = d[order], rgb[order]
    for du in range(-radius + 1, radius + 1):
        for dv in range(-radius + 1, radius + 1):
            iu, iv = u0 + du, v0 + dv
            ok = (iu >= 0) & (iu < width) & (iv >= 0) & (iv < height)
            iu, iv, dd, cc = iu[ok], iv[ok], d[ok], rgb[ok]
            flat = iv * width + iu
            if not len(flat):
                continue
            # last occurrence of each pixel = nearest point of this pass (a scatter-max of
            # the positions: the same winners as np.unique's, without its sort), over the
            # span of pixels the pass touches (an object covers a few rows of the picture)
            first = int(flat.min())
            winner = np.full(int(flat.max()) - first + 1, -1, dtype=np.int64)
            np.maximum.at(winner, flat - first, np.arange(len(flat)))
            last = winner[winner >= 0]
            win = dd[last] < depth.flat[flat[last]]
            sel = last[win]
            depth.flat[flat[sel]] = dd[sel]
            image.reshape(-1, 3)[flat[sel]] = cc[sel]


def _splat_kernel() -> Callable[..., int] | None:
    """Return the compiled splat (:mod:`afford_sim.viz._snapshot_jit`); None without numba."""
    try:
        module = importlib.import_module("afford_sim.viz._snapshot_jit")
    except ImportError:
        return None
    kernel: Callable[..., int] = module.splat
    return kernel
