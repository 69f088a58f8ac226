"""The load_scene stage: the embedded default kitchen, scanned, or any scan or mesh file.

:func:`load_scene` returns an :class:`ObservedScene`: what the detector sees (a cloud, test points
and their normals, z up) and what physics checks against (:meth:`ObservedScene.collision`).

- **Default**: the generated kitchen in ``envs/default_kitchen/`` (kitchen seed 0). Its MJCF is
  scanned by the simulated RGB-D scanner (:mod:`afford_sim.sensing.scan`, headless MuJoCo); the
  fused scan is the scene cloud the detector sees, and the normals at the test points are fitted
  to the scan and turned toward the camera that saw each point; each test point is moved onto the
  plane of its 32 nearest scan points (our addition: the scanner's depth noise, ~6 mm at 2 m,
  would otherwise lift or sink every pose built on it by as much, beyond the physics check's
  5 mm settle tolerance). Physics uses the kitchen's exact
  convex pieces (``scene.xml``). Without an OpenGL backend (no ``libegl1``), the scan cannot be
  rendered: the scene mesh is then area-sampled instead, and the demo says so.
- **A mesh file** (``--scene kitchen5.ply``): test points are its vertices (as the authors), the
  nearest-neighbour cloud is dense area samples, normals are vertex normals; physics uses the
  CoACD decomposition of a closed mesh; an open scan mesh like kitchen5 is a scan: each placement
  is checked in MuJoCo on a height-field patch of the dense samples fitted around it
  (:mod:`afford_sim.validation.scan_check`).
- **A point cloud**: test points are cloud points moved onto their local planes; normals come
  from the file or are fitted and turned toward the cloud's centre (a heuristic for room scans, see
  :mod:`afford_sim.geometry.normals`); physics checks each placement on a height-field patch of
  the cloud fitted around it.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from afford_sim._typing import Points3
from afford_sim.errors import DependencyNotInstalled, InputFileError
from afford_sim.geometry.mesh import TriangleMesh
from afford_sim.io.scene_frame import OrientedScene, SceneOptions, read_scene
from afford_sim.validation.engine import CollisionScene

__all__ = [
    "ObservedScene",
    "default_kitchen_dir",
    "load_default_kitchen",
    "load_scene",
    "load_scene_file",
]

log = logging.getLogger(__name__)


@dataclass
class ObservedScene:
    """What the pipeline detects in and validates against.

    Attributes
    ----------
    label : str
        Human-readable name of the scene and how it was observed.
    cloud : (n, 3) float64
        Scene cloud for nearest-neighbour searches, world frame (z up), metres.
    test_points : (m, 3) float64
        Test points, world frame, metres.
    test_normals : (m, 3) float64
        Outward unit normals at the test points (zero rows: unknown).
    pieces : callable
        Returns the static convex collision pieces (geom name -> (k, 3) vertices, metres);
        called only when a validation runs (it may decompose a mesh).
    notes : list of str
        Things the user should know (fallbacks taken).
    concave : dict of str to TriangleMesh, optional
        An open scan mesh to collide as it is (PyBullet's static concave meshes) instead of
        ``pieces``.
    frame : OrientedScene, optional
        A file scene's way back to the file's frame (everything above is in its z-up frame).
    scan : bool
        A scan (a point cloud or an open scan mesh): each placement is checked on a
        height-field patch of ``cloud`` fitted around it
        (:mod:`afford_sim.validation.scan_check`) instead of ``pieces``.
    sources_world : (k, 3) float64, optional
        Liquid sources (tap outlets) for Fill, z-up frame, metres; ``None``: none known.
    tree : scipy.spatial.cKDTree, optional
        A KD-tree of ``cloud`` the loader already built (for the test points' planes), which
        :func:`~afford_sim.pipeline.detect.prepare` reuses instead of building a second one.
    """

    label: str
    cloud: Points3
    test_points: Points3
    test_normals: Points3
    pieces: Callable[[], dict[str, Points3]]
    notes: list[str]
    concave: dict[str, TriangleMesh] | None = None
    frame: OrientedScene | None = None
    scan: bool = False
    sources_world: Points3 | None = None
    tree: Any = field(default=None, repr=False, compare=False)

    @property
    def engine_name(self) -> str:
        """The physics engine this scene needs: PyBullet for concave meshes, else MuJoCo."""
        return "bullet" if self.concave else "mujoco"

    def collision(self) -> CollisionScene:
        """Return what physics collides the objects with (may decompose a mesh: call it once).

        A scan is checked on height-field patches of ``cloud``; a concave scan mesh as it is
        (PyBullet); anything else as static convex ``pieces``.
        """
        if self.scan:
            from afford_sim.validation.scan_check import ScanCloud

            return CollisionScene(scan=ScanCloud(self.cloud), sources_world=self.sources_world)
        if self.concave:
            return CollisionScene(concave=self.concave, sources_world=self.sources_world)
        return CollisionScene(pieces=self.pieces(), sources_world=self.sources_world)


def load_scene(
    source: str | Path | None,
    rng: np.random.Generator,
    n_test_points: int,
    *,
    options: SceneOptions | None = None,
) -> ObservedScene:
    """Load the scene to detect in: the default kitchen (``None``) or a scan or mesh file.

    Parameters
    ----------
    source : str or Path, optional
        A PLY/PCD/OBJ/STL file (:func:`load_scene_file`); ``None``: the default kitchen, seen
        by the simulated RGB-D scanner (:func:`load_default_kitchen`).
    rng : numpy.random.Generator
        Source of every random draw (scan noise, samples, test points).
    n_test_points : int
        Number of test points.
    options : SceneOptions, optional
        How to read a file: up, thinning voxel, coordinate bound.
    """
    if source is None:
        return load_default_kitchen(rng, n_test_points)
    return load_scene_file(source, rng, n_test_points, options=options)


def default_kitchen_dir() -> Path:
    """Return the shipped ``envs/default_kitchen/`` (see :mod:`afford_sim.resources`)."""
    from afford_sim.resources import default_kitchen_dir as shipped

    return shipped()


def _folder_pieces(folder: Path) -> Callable[[], dict[str, Points3]]:
    def pieces() -> dict[str, Points3]:
        from afford_sim.validation.scene_input import pieces_from_mjcf

        return pieces_from_mjcf(folder / "scene.xml")

    return pieces


def load_default_kitchen(
    rng: np.random.Generator, n_test_points: int, *, views: int = 8
) -> ObservedScene:
    """Scan the default kitchen (or sample its mesh without OpenGL) and pick test points.

    Parameters
    ----------
    rng : numpy.random.Generator
        Source of the scan noise, the camera jitter and the test points.
    n_test_points : int
        Number of test points, drawn uniformly from the scene cloud.
    views : int
        Cameras of the simulated scan.

    Returns
    -------
    scene : ObservedScene
    """
    import json

    from afford_sim.io import read_geometry

    folder = default_kitchen_dir()
    notes: list[str] = []
    try:
        from afford_sim.sensing.scan import ScanConfig, obstacles_from_annotations, simulate_scan

        doc = json.loads((folder / "annotations.json").read_text(encoding="utf-8"))
        scan = simulate_scan(
            (folder / "scene.xml").read_text(encoding="utf-8"), doc["room_size_m"],
            obstacles_from_annotations(doc), ScanConfig(n_views=views), rng,
        )  # fmt: skip
    except (DependencyNotInstalled, ImportError, RuntimeError) as err:
        log.info("scan unavailable: %s", err)
        notes.append(
            f"no simulated scan ({str(err).splitlines()[0]}); the kitchen mesh was sampled instead"
        )
        mesh = read_geometry(folder / "scene.ply")
        scene = _from_mesh_samples(mesh, rng, n_test_points, "default kitchen (mesh samples)",
                                   _folder_pieces(folder), notes)  # fmt: skip
        scene.sources_world = _tap_outlets(folder)
        return scene
    from scipy.spatial import cKDTree

    from afford_sim.geometry.normals import fit_local_planes

    cloud = scan.points_world
    pick = rng.choice(len(cloud), size=min(n_test_points, len(cloud)), replace=False)
    cameras = np.stack([v.T_world_camera[:3, 3] for v in scan.views])
    tree = cKDTree(cloud)  # shared with the detector's index (prepare)
    normals, on_plane = fit_local_planes(cloud, cloud[pick], cameras[scan.view_index[pick]], k=32,
                                         tree=tree)  # fmt: skip
    label = f"default kitchen, simulated scan ({views} views, {len(cloud):,} points)"
    return ObservedScene(label, cloud, on_plane, normals, _folder_pieces(folder), notes,
                         sources_world=_tap_outlets(folder), tree=tree)  # fmt: skip


def _tap_outlets(folder: Path) -> Points3:
    """Return the Fill sources of a generated scene folder (its annotated tap outlets)."""
    from afford_sim.validation.scene_input import tap_outlets

    return tap_outlets(folder)


def _from_mesh_samples(
    mesh: object,
    rng: np.random.Generator,
    n_test_points: int,
    label: str,
    pieces: Callable[[], dict[str, Points3]],
    notes: list[str],
    dense_points: int = 1_000_000,
) -> ObservedScene:
    from afford_sim.geometry.mesh import TriangleMesh, triangle_normals
    from afford_sim.geometry.sampling import sample_surface

    assert isinstance(mesh, TriangleMesh)
    sample = sample_surface(mesh, dense_points, rng)
    pick = rng.choice(len(sample.points), size=min(n_test_points, dense_points), replace=False)
    normals = triangle_normals(mesh.vertices, mesh.faces)[sample.face_index[pick]]
    return ObservedScene(label, sample.points, sample.points[pick], normals, pieces, notes)


def load_scene_file(
    path: str | Path,
    rng: np.random.Generator,
    n_test_points: int,
    *,
    dense_points: int = 2_000_000,
    options: SceneOptions | None = None,
) -> ObservedScene:
    """Load a scan or mesh file as a demo scene.

    Parameters
    ----------
    path : str or Path
        PLY/PCD/OBJ/STL file (a mesh or a point cloud), metres; z up unless ``options`` say
        where up is (the scene is then turned z-up, and ``frame`` leads back).
    rng : numpy.random.Generator
        Source of the dense samples and of the test points.
    n_test_points : int
        Number of test points (mesh vertices or cloud points, drawn uniformly).
    dense_points : int
        Surface samples of a mesh used for nearest-neighbour searches.
    options : SceneOptions, optional
        Up, thinning voxel and coordinate bound (:func:`afford_sim.io.scene_frame.read_scene`).

    Returns
    -------
    scene : ObservedScene

    Raises
    ------
    InputFileError
        A missing or unreadable file (from :func:`afford_sim.io.read_geometry`).
    """
    from afford_sim.geometry.mesh import vertex_normals
    from afford_sim.geometry.sampling import sample_surface

    p = Path(path)
    if p.is_dir():
        raise InputFileError(
            f"{p}: is a folder; --scene takes a scan or mesh file (PLY, PCD, OBJ, STL)",
            path=str(p),
        )
    frame = read_scene(p, options, rng)
    geometry = frame.geometry
    notes: list[str] = list(frame.notes)
    if isinstance(geometry, TriangleMesh):

        def mesh_pieces() -> dict[str, Points3]:
            from afford_sim.geometry.mesh import PointCloud, is_closed
            from afford_sim.validation.scene_input import pieces_from_geometry

            if is_closed(geometry.faces):
                return pieces_from_geometry(geometry)
            # an open scan mesh: CoACD's remeshing thickens its surfaces by millimetres (every
            # pose "penetrating"), so reconstruct a shelled surface from its vertices instead
            return pieces_from_geometry(PointCloud(geometry.vertices))

        from afford_sim.geometry.mesh import is_closed

        scan = not is_closed(geometry.faces)
        if scan:
            notes.append(
                "an open scan mesh: each placement is checked on a height-field patch of the "
                "scan fitted around it (convex pieces of a whole room are centimetres coarse)"
            )

        dense = sample_surface(geometry, dense_points, rng).points
        pick = rng.choice(len(geometry.vertices), size=min(n_test_points, len(geometry.vertices)),
                          replace=False)  # fmt: skip
        normals = vertex_normals(geometry.vertices, geometry.faces)[pick]
        label = f"{p.name} (mesh, {len(geometry.vertices):,} vertices)"
        return ObservedScene(label, dense, geometry.vertices[pick], normals, mesh_pieces, notes,
                         None, frame, scan)  # fmt: skip
    from afford_sim.geometry.normals import fit_local_planes

    cloud = geometry.points
    pick = rng.choice(len(cloud), size=min(n_test_points, len(cloud)), replace=False)
    normals, on_plane = fit_local_planes(cloud, cloud[pick], cloud.mean(axis=0), k=32)
    if geometry.normals is not None:
        normals = geometry.normals[pick]
    else:
        notes.append("the cloud has no normals: fitted ones are turned toward its centre")

    def cloud_pieces() -> dict[str, Points3]:
        from afford_sim.validation.scene_input import pieces_from_geometry

        return pieces_from_geometry(geometry)  # surface reconstruction (open3d), then CoACD

    label = f"{p.name} (point cloud, {len(cloud):,} points)"
    return ObservedScene(label, cloud, on_plane, normals, cloud_pieces, notes, frame=frame,
                         scan=True)  # fmt: skip
