"""Scene input of physics validation: generated scene folders, scene meshes and point clouds.

:func:`read_scene_pieces` turns what ``--scene`` names (and what envs and the demo hold) into
the named static convex pieces :func:`~afford_sim.validation.build_physics_scene` takes:

- a folder written by ``afford-sim scene generate``: the pieces are read back from its
  ``scene.xml`` (:func:`pieces_from_mjcf`; reading the MJCF rather than regenerating the room
  ties the verdicts to the files on disk); ``annotations.json`` must be there too;
- a :class:`~afford_sim.geometry.mesh.TriangleMesh`: a closed scene mesh, split with CoACD into
  ``"scene/<k>"`` (cached by content hash);
- a :class:`~afford_sim.geometry.mesh.PointCloud`: reconstructed into a surface with open3d and
  then split (:func:`~afford_sim.validation.reconstruction.point_cloud_scene_pieces`);
- a file of either: read with the ``read_geometry`` callable the caller passes. The validation
  layer may not import :mod:`afford_sim.io` (an edge of the layering, house-style rule 2), so
  an edge (the CLI, the demo) passes :func:`afford_sim.io.read_geometry`.

Scans (a point cloud, an open scan mesh) are better checked without pieces at all:
:func:`scan_points` returns the points that :class:`~afford_sim.validation.scan_check.ScanChecker`
fits a height-field patch from around each pose (the path ``afford-sim validate`` and the demo
take for scans). :func:`tap_outlets` reads a generated scene's Fill sources.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Callable
from pathlib import Path

import numpy as np

from afford_sim._typing import Points3
from afford_sim.errors import ConfigError, FileFormatError, InputFileError
from afford_sim.geometry.mesh import PointCloud, TriangleMesh
from afford_sim.validation.config import ValidationConfig

__all__ = [
    "GeometryReader",
    "concave_scan",
    "pieces_from_geometry",
    "pieces_from_mjcf",
    "read_scene_pieces",
    "scan_points",
    "tap_outlets",
]

SCAN_MESH_DENSITY_M2 = 40_000.0
"""Surface samples per square metre of an open scan mesh from which its patches are fitted
(16 per 2 cm cell; kitchen5 gets about 2M)."""

GeometryReader = Callable[[Path], "TriangleMesh | PointCloud"]
"""Reads a mesh or point-cloud file (:func:`afford_sim.io.read_geometry`)."""


def pieces_from_mjcf(xml_path: str | Path) -> dict[str, Points3]:
    """Read the static convex pieces of a ``scene generate`` MJCF.

    Parameters
    ----------
    xml_path : str or Path
        A ``scene.xml`` written by ``afford-sim scene generate``: one unposed mesh geom per
        convex piece, named ``"<part>/<k>"``.

    Returns
    -------
    pieces : dict of str to (n, 3) float64
        Geom name -> vertices, world frame, metres.

    Raises
    ------
    FileFormatError
        Not MJCF, a posed or unnamed geom, or a mesh without 4 finite vertices.
    """
    xml_path = Path(xml_path)
    try:
        root = ET.parse(xml_path).getroot()
    except ET.ParseError as err:
        raise FileFormatError(
            f"{xml_path}: not an MJCF file ({err}); regenerate the scene with "
            "`afford-sim scene generate`",
            path=str(xml_path),
        ) from err
    meshes: dict[str, str] = {}
    for mesh in root.iterfind("./asset/mesh"):
        name, vertex = mesh.get("name"), mesh.get("vertex")
        if name is not None and vertex is not None:
            meshes[name] = vertex
    pieces: dict[str, Points3] = {}
    worldbody = root.find("worldbody")
    for geom in worldbody.iterfind("geom") if worldbody is not None else ():
        if geom.get("type") != "mesh":
            continue
        name, mesh_name = geom.get("name"), geom.get("mesh")
        if name is None or mesh_name not in meshes or geom.get("pos") or geom.get("quat"):
            raise FileFormatError(
                f"{xml_path}: geom {name!r} is not a named, unposed mesh geom of a listed mesh "
                "asset; pass a folder written by `afford-sim scene generate`",
                path=str(xml_path),
            )
        try:
            values = np.array(meshes[mesh_name].split(), dtype=np.float64)
        except ValueError as err:
            raise FileFormatError(
                f"{xml_path}: mesh {mesh_name!r} has non-numeric vertices ({err}); regenerate "
                "the scene", path=str(xml_path),
            ) from err  # fmt: skip
        if values.size < 12 or values.size % 3 or not np.all(np.isfinite(values)):
            raise FileFormatError(
                f"{xml_path}: mesh {mesh_name!r} needs at least 4 finite xyz vertices, found "
                f"{values.size} numbers; regenerate the scene", path=str(xml_path),
            )  # fmt: skip
        pieces[name] = values.reshape(-1, 3)
    if not pieces:
        raise FileFormatError(
            f"{xml_path}: no static mesh geoms in the worldbody; pass a folder written by "
            "`afford-sim scene generate`",
            path=str(xml_path),
        )
    return pieces


def pieces_from_geometry(
    geometry: TriangleMesh | PointCloud,
    config: ValidationConfig | None = None,
    cache_dir: str | Path | None = None,
) -> dict[str, Points3]:
    """Return the static convex pieces ``"scene/<k>"`` of a scene mesh or a point cloud.

    Parameters
    ----------
    geometry : TriangleMesh or PointCloud
        A closed scene mesh, or a cloud (optionally with normals towards the free space),
        world frame, metres.
    config : ValidationConfig, optional
        Supplies the CoACD settings.
    cache_dir : str or Path, optional
        Cache of reconstructions and decompositions.

    Returns
    -------
    pieces : dict of str to (n, 3) float64
        Piece name -> vertices, world frame, metres.

    Raises
    ------
    DependencyNotInstalled
        A point cloud without open3d (``pip install "afford-sim[recon]"``), or no coacd.
    ShapeError
        A cloud from which no surface can be reconstructed.
    """
    from afford_sim.validation.rigid_body import object_convex_pieces

    if isinstance(geometry, PointCloud):
        from afford_sim.validation.reconstruction import point_cloud_scene_pieces

        return point_cloud_scene_pieces(geometry.points, geometry.normals, config, cache_dir)
    pieces = object_convex_pieces(geometry, config, cache_dir)
    return {f"scene/{k}": p for k, p in enumerate(pieces)}


def read_scene_pieces(
    scene: str | Path | TriangleMesh | PointCloud,
    config: ValidationConfig | None = None,
    cache_dir: str | Path | None = None,
    *,
    read_geometry: GeometryReader | None = None,
) -> dict[str, Points3]:
    """Read the static convex pieces of a generated scene folder, a mesh or a point cloud.

    Parameters
    ----------
    scene : str, Path, TriangleMesh or PointCloud
        A folder written by ``afford-sim scene generate``, a mesh or cloud file (needs
        ``read_geometry``), or the geometry itself.
    config : ValidationConfig, optional
        Supplies the CoACD settings.
    cache_dir : str or Path, optional
        Cache of reconstructions and decompositions.
    read_geometry : callable, optional
        Reader of mesh and cloud files, such as :func:`afford_sim.io.read_geometry`.

    Returns
    -------
    pieces : dict of str to (n, 3) float64
        Geom name -> vertices, world frame, metres.

    Raises
    ------
    InputFileError
        A folder without ``scene.xml`` or ``annotations.json``, or an unreadable file.
    FileFormatError
        A corrupt ``scene.xml`` or scene file.
    ConfigError
        A file path without a ``read_geometry``.
    DependencyNotInstalled
        A point cloud without open3d, or no coacd.
    """
    config = config or ValidationConfig()
    if isinstance(scene, TriangleMesh | PointCloud):
        return pieces_from_geometry(scene, config, cache_dir)
    path = Path(scene)
    if path.is_dir():
        for name in ("scene.xml", "annotations.json"):
            if not (path / name).is_file():
                raise InputFileError(
                    f"{path / name}: missing; --scene takes a folder written by "
                    "`afford-sim scene generate`, a mesh or a point-cloud file",
                    path=str(path / name),
                )
        return pieces_from_mjcf(path / "scene.xml")
    if read_geometry is None:
        raise ConfigError(
            f"{path}: reading a scene file needs a reader; pass "
            "read_geometry=afford_sim.io.read_geometry (the validation layer does not import io)"
        )
    return pieces_from_geometry(read_geometry(path), config, cache_dir)


def concave_scan(geometry: TriangleMesh | PointCloud) -> dict[str, TriangleMesh] | None:
    """Return an open scan mesh as PyBullet's static concave mesh ``{"scene": mesh}``, or None.

    A whole scanned room cut into CoACD pieces is centimetres coarse (the concavity threshold is
    relative to the mesh's size: every placement on kitchen5 starts "penetrating" in MuJoCo);
    PyBullet collides a static triangle mesh as it is. Closed meshes and clouds return None
    (use :func:`pieces_from_geometry`).
    """
    from afford_sim.geometry.mesh import is_closed

    if not isinstance(geometry, TriangleMesh) or is_closed(geometry.faces):
        return None
    return {"scene": geometry}


def scan_points(
    geometry: TriangleMesh | PointCloud,
    rng: np.random.Generator | None = None,
    density_m2: float = SCAN_MESH_DENSITY_M2,
) -> Points3 | None:
    """Return the points to fit local height-field patches from, when the geometry is a scan.

    Parameters
    ----------
    geometry : TriangleMesh or PointCloud
        A scene, world frame (z up), metres.
    rng : numpy.random.Generator, optional
        Source of an open mesh's surface samples (``default_rng(0)`` when ``None``: the same
        samples every run).
    density_m2 : float
        Surface samples of an open mesh per square metre of its area.

    Returns
    -------
    points : (n, 3) float64 or None
        A cloud's finite points; area-weighted samples of an open (scan) mesh;
        ``None`` for a closed mesh, which is collided as its convex pieces instead.
    """
    from afford_sim.geometry.mesh import is_closed

    if isinstance(geometry, PointCloud):
        points = np.asarray(geometry.points, dtype=np.float64)
        return points[np.all(np.isfinite(points), axis=1)]
    if is_closed(geometry.faces):
        return None
    from afford_sim.geometry.sampling import sample_surface

    rng = np.random.default_rng(0) if rng is None else rng
    v = geometry.vertices[geometry.faces]
    area = 0.5 * float(np.linalg.norm(np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0]), axis=1).sum())
    return sample_surface(geometry, max(1000, round(area * density_m2)), rng).points


def tap_outlets(folder: str | Path) -> Points3:
    """Read the tap outlets of a generated scene folder (Fill sources).

    Parameters
    ----------
    folder : str or Path
        A folder written by ``afford-sim scene generate`` (its ``annotations.json``).

    Returns
    -------
    outlets : (k, 3) float64
        Outlet points, world frame, metres; ``(0, 3)`` when the scene has none or the file is
        missing.

    Raises
    ------
    FileFormatError
        A corrupt ``annotations.json``.
    """
    import json

    path = Path(folder) / "annotations.json"
    if not path.is_file():
        return np.zeros((0, 3))
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
        points = [t["point"] for t in doc.get("tap_outlets", [])]
        outlets = np.array(points, dtype=np.float64).reshape(-1, 3)
    except (ValueError, TypeError, KeyError, AttributeError) as err:
        raise FileFormatError(
            f"{path}: tap_outlets: expected a list of objects with a point [x, y, z] ({err}); "
            "regenerate the scene with `afford-sim scene generate`",
            path=str(path),
        ) from err
    if not np.all(np.isfinite(outlets)):
        raise FileFormatError(f"{path}: a tap outlet is not finite; regenerate the scene",
                              path=str(path))  # fmt: skip
    return outlets
