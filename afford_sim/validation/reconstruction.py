"""Point-cloud scenes for physics: surface reconstruction, then convex pieces.

A scan has no faces, and MuJoCo needs convex solids. :func:`reconstruct_surface` turns a cloud
``(n, 3)`` (optionally with normals) into a closed triangle mesh with open3d (the optional extra
``recon``):

1. **Normals.** Estimated from the ``k`` nearest neighbours when absent, then oriented
   consistently: the Hoppe et al. (1992) minimum spanning tree over the neighbour graph, weighted
   ``1 - |n_i . n_j|``, walked from the highest point of each connected part with its normal
   turned up (open3d's ``orient_normals_consistent_tangent_plane`` raises a Qhull error on
   planar input, such as a floor, and stalled on a 50k-point box-on-floor cloud here).
2. **Poisson** reconstruction (octree ``depth``), then the vertices whose Poisson density is
   under the ``trim_quantile`` of all densities are removed, and so are the vertices far from
   every input point (surface Poisson invents across holes of a partial scan). open3d returns
   an EMPTY (or an invented) mesh with only a warning on bad input, so the cloud is checked
   first (not a line or a spot) and the result after (not empty, mostly near the data).
3. **Decimation** to at most ``max_triangles`` (quadric), to keep CoACD's time bounded.
4. **Solidify.** A scan sees one side of each surface: the surface is the boundary of matter
   behind it. The open surface is offset by ``thickness_m`` against its normals and closed along
   its boundary, giving a closed shell whose outer face is the scanned surface itself. CoACD
   then splits it as it is (it is manifold, so CoACD's own remeshing, which would inflate a thin
   sheet by half a voxel on both sides and lift a floor by ~5 mm, is not used).

:func:`point_cloud_scene_pieces` chains this with
:func:`~afford_sim.validation.rigid_body.object_convex_pieces`: the reconstruction is cached by
the hash of the cloud (and normals and settings), the decomposition by the hash of the mesh.
"""

from __future__ import annotations

import hashlib
import logging
from dataclasses import astuple, dataclass
from pathlib import Path
from types import ModuleType

import numpy as np

from afford_sim._checks import check_points
from afford_sim._typing import Points3
from afford_sim.errors import ConfigError, DependencyNotInstalled, ShapeError
from afford_sim.geometry.mesh import TriangleMesh
from afford_sim.validation.config import ValidationConfig
from afford_sim.validation.scan_surface import orient_normals, solidify

__all__ = [
    "ReconstructionConfig",
    "orient_normals",
    "point_cloud_scene_pieces",
    "reconstruct_surface",
    "require_open3d",
    "solidify",
]

log = logging.getLogger(__name__)

_CACHE_VERSION = b"afford_sim.recon/1"
"""Salt of the reconstruction cache key; change it when the pipeline changes."""


@dataclass(frozen=True)
class ReconstructionConfig:
    """Settings of :func:`reconstruct_surface`.

    Attributes
    ----------
    normal_neighbours : int
        Neighbours used to estimate and to orient normals.
    poisson_depth : int
        Octree depth of the Poisson reconstruction (8: cells of 1/256 of the cloud's extent).
    trim_quantile : float
        Vertices whose Poisson density is under this quantile of all densities are removed.
    max_triangles : int
        The surface is decimated to at most this many triangles before it is solidified.
    thickness_m : float
        Thickness of the solid put behind the scanned surface, metres.
    min_points : int
        Fewest points accepted.
    max_stray_fraction : float
        Surface vertices farther from every input point than ``stray_cells`` Poisson cells (or
        three median point spacings, if larger) are strays, surface Poisson invented across a
        hole, and are removed; when more than this fraction of the vertices are strays the
        cloud samples no surface (a line, noise) and the reconstruction raises.
    stray_cells : float
        See ``max_stray_fraction`` (a cell is ``1.1 x extent / 2**poisson_depth``).
    threads : int
        Threads open3d's Poisson solver may use (0: all).
    """

    normal_neighbours: int = 12
    poisson_depth: int = 8
    trim_quantile: float = 0.05
    max_triangles: int = 3000
    thickness_m: float = 0.02
    min_points: int = 100
    max_stray_fraction: float = 0.5
    stray_cells: float = 4.0
    threads: int = 1

    def __post_init__(self) -> None:
        if not 0.0 <= self.trim_quantile < 1.0:
            raise ConfigError(
                f"ReconstructionConfig.trim_quantile: expected 0 <= q < 1, found "
                f"{self.trim_quantile!r}; 0.05 removes the 5 % least supported vertices"
            )
        if not (np.isfinite(self.thickness_m) and self.thickness_m > 0):
            raise ConfigError(
                f"ReconstructionConfig.thickness_m: expected a thickness > 0 m, found "
                f"{self.thickness_m!r}; 0.02 suits rooms"
            )
        if not 0.0 < self.max_stray_fraction <= 1.0:
            raise ConfigError(
                f"ReconstructionConfig.max_stray_fraction: expected 0 < f <= 1, found "
                f"{self.max_stray_fraction!r}"
            )
        for name in ("normal_neighbours", "poisson_depth", "max_triangles", "min_points"):
            if int(getattr(self, name)) < 3:
                raise ConfigError(
                    f"ReconstructionConfig.{name}: expected an integer >= 3, found "
                    f"{getattr(self, name)!r}"
                )


def require_open3d() -> ModuleType:
    """Return the ``open3d`` module.

    Raises
    ------
    DependencyNotInstalled
        If open3d is missing; the message gives the pip line.
    """
    try:
        import open3d
    except ImportError as err:
        raise DependencyNotInstalled(
            "reconstructing a surface from a point cloud needs open3d, which is not installed "
            '(or lacks libusb-1.0-0); run `pip install "afford-sim[recon]"` (or '
            '`pip install "open3d-cpu>=0.20"`)'
        ) from err
    return open3d


def reconstruct_surface(
    points: Points3,
    normals: Points3 | None = None,
    config: ReconstructionConfig | None = None,
) -> TriangleMesh:
    """Reconstruct a closed solid whose outer face is the surface a point cloud samples.

    Parameters
    ----------
    points : (n, 3) float64
        The cloud, world frame, metres.
    normals : (n, 3) float64, optional
        Unit normals pointing towards the free space (as a scanner sees them); estimated and
        oriented when absent.
    config : ReconstructionConfig, optional
        Settings.

    Returns
    -------
    solid : TriangleMesh
        Closed mesh, world frame, metres (see :func:`solidify`).

    Raises
    ------
    DependencyNotInstalled
        Without open3d.
    ShapeError
        Too few or non-finite points, normals of the wrong shape, or an empty reconstruction.
    """
    config = config or ReconstructionConfig()
    points = check_points(points, "points", min_count=config.min_points)
    if normals is not None:
        normals = check_points(normals, "normals")
        if normals.shape != points.shape:
            raise ShapeError(
                f"normals: expected shape {points.shape} like points, found {normals.shape}; "
                "pass one normal per point or none", name="normals",
                expected=points.shape, actual=normals.shape,
            )  # fmt: skip
    centred = points - points.mean(axis=0)
    sv = np.linalg.svd(centred[:: max(1, len(points) // 20000)], compute_uv=False)
    if sv[0] <= 1e-9 or sv[1] <= 1e-3 * sv[0]:
        raise ShapeError(
            f"points: the {len(points)} points lie on a line or at one spot (extent "
            f"{float(np.ptp(points, axis=0).max()):.3g} m); a surface needs a cloud that spans "
            "two dimensions: pass a scan of surfaces",
            name="points",
        )
    o3d = require_open3d()
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
    if normals is None:
        pcd.estimate_normals(o3d.geometry.KDTreeSearchParamKNN(config.normal_neighbours))
        estimated = np.asarray(pcd.normals)
        if len(estimated) != len(points):
            raise ShapeError(f"points: open3d estimated no normals for {len(points)} points; "
                             "check that the cloud spans a surface", name="points")  # fmt: skip
        normals = orient_normals(points, estimated, config.normal_neighbours)
    lengths = np.linalg.norm(normals, axis=1, keepdims=True)
    pcd.normals = o3d.utility.Vector3dVector(normals / np.maximum(lengths, 1e-12))
    mesh, densities = o3d.geometry.TriangleMesh.create_from_point_cloud_poisson(
        pcd, depth=config.poisson_depth, n_threads=config.threads or -1
    )
    densities = np.asarray(densities)
    if len(densities) and config.trim_quantile > 0:
        mesh.remove_vertices_by_mask(densities < np.quantile(densities, config.trim_quantile))
    mesh.remove_degenerate_triangles()
    mesh.remove_unreferenced_vertices()
    mesh.remove_vertices_by_mask(_strays(np.asarray(mesh.vertices), points, config))
    mesh.remove_degenerate_triangles()
    mesh.remove_unreferenced_vertices()
    if len(mesh.triangles) > config.max_triangles:
        mesh = mesh.simplify_quadric_decimation(config.max_triangles)
        mesh.remove_degenerate_triangles()
        mesh.remove_unreferenced_vertices()
    vertices, faces = np.asarray(mesh.vertices), np.asarray(mesh.triangles)
    if len(faces) == 0 or len(vertices) < 4:  # open3d warns only
        raise ShapeError(
            f"points: open3d reconstructed an empty surface from {len(points)} points "
            f"({len(vertices)} vertices, {len(faces)} triangles); pass a denser cloud that "
            "samples surfaces, with normals if it has them",
            name="points",
        )
    mesh.compute_vertex_normals()
    surface = TriangleMesh(vertices.astype(np.float64), faces.astype(np.int64))
    return solidify(surface, np.asarray(mesh.vertex_normals), config.thickness_m)


def _strays(vertices: Points3, points: Points3, config: ReconstructionConfig) -> np.ndarray:
    """Mask of the surface vertices far from the cloud; ShapeError when too many or none left.

    open3d itself warns at most: it returns an empty or invented surface for bad clouds.
    """
    from scipy.spatial import cKDTree

    if len(vertices) < 4:
        raise ShapeError(
            f"points: open3d reconstructed an empty surface from {len(points)} points "
            f"({len(vertices)} vertices); pass a denser cloud that samples surfaces, with "
            "normals if it has them",
            name="points",
        )
    tree = cKDTree(points)
    spacing = float(np.median(tree.query(points, 2)[0][:, 1]))
    cell = 1.1 * float(np.ptp(points, axis=0).max()) / 2**config.poisson_depth
    radius = max(config.stray_cells * cell, 3.0 * spacing)
    far = tree.query(vertices)[0] > radius
    stray = float(np.mean(far))
    if stray > config.max_stray_fraction:
        raise ShapeError(
            f"points: {stray:.0%} of the reconstructed surface lies more than {radius:.3g} m "
            f"from every one of the {len(points)} points (limit "
            f"{config.max_stray_fraction:.0%}); the cloud does not sample a surface (a line, "
            "noise) or is too sparse: pass a scan of surfaces, or raise poisson_depth",
            name="points",
        )
    return far


def _cloud_key(points: Points3, normals: Points3 | None, config: ReconstructionConfig) -> str:
    h = hashlib.sha256(_CACHE_VERSION)
    h.update(np.ascontiguousarray(points, dtype=np.float64).tobytes())
    if normals is not None:
        h.update(b"normals")
        h.update(np.ascontiguousarray(normals, dtype=np.float64).tobytes())
    h.update(repr(astuple(config)).encode("ascii"))
    return h.hexdigest()


def point_cloud_scene_pieces(
    points: Points3,
    normals: Points3 | None = None,
    config: ValidationConfig | None = None,
    cache_dir: str | Path | None = None,
    *,
    recon: ReconstructionConfig | None = None,
) -> dict[str, Points3]:
    """Return the static convex scene pieces of a point-cloud scene.

    Parameters
    ----------
    points : (n, 3) float64
        The cloud, world frame, metres.
    normals : (n, 3) float64, optional
        Unit normals towards the free space.
    config : ValidationConfig, optional
        Supplies the CoACD settings.
    cache_dir : str or Path, optional
        Cache folder: ``recon-<sha256>.npz`` (the reconstruction, keyed by the cloud) and the
        decompositions of :func:`~afford_sim.validation.rigid_body.object_convex_pieces`;
        ``<tempdir>/afford_sim_coacd`` by default.
    recon : ReconstructionConfig, optional
        Reconstruction settings.

    Returns
    -------
    pieces : dict of str to (n, 3) float64
        ``"scene/<k>"`` -> vertices, world frame, metres.

    Raises
    ------
    DependencyNotInstalled
        Without open3d (only when the reconstruction is not cached) or coacd.
    ShapeError
        See :func:`reconstruct_surface`.
    """
    from afford_sim.validation.rigid_body import default_cache_dir, object_convex_pieces

    recon = recon or ReconstructionConfig()
    points = check_points(points, "points", min_count=recon.min_points)
    folder = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    path = folder / f"recon-{_cloud_key(points, normals, recon)}.npz"
    if path.is_file():
        with np.load(path) as data:
            solid = TriangleMesh(data["vertices"], data["faces"])
    else:
        solid = reconstruct_surface(points, normals, recon)
        from afford_sim.io.atomic import atomic_open

        folder.mkdir(parents=True, exist_ok=True)
        with atomic_open(path) as fh:  # a temporary name of its own: concurrent writers are safe
            np.savez(fh, vertices=solid.vertices, faces=solid.faces)
        log.debug("reconstructed %d points into %d faces -> %s", len(points), len(solid.faces),
                  path)  # fmt: skip
    pieces = object_convex_pieces(solid, config, cache_dir, preprocess="off")
    return {f"scene/{k}": p for k, p in enumerate(pieces)}
