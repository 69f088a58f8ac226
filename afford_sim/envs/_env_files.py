"""Reading the env's fixed scene: a generated scene folder, a closed mesh or a point-cloud scan."""

from __future__ import annotations

import functools
from pathlib import Path
from typing import Any

from afford_sim._typing import Points3
from afford_sim.envs._env_scene import FixedScene
from afford_sim.errors import InputFileError
from afford_sim.geometry.mesh import PointCloud, TriangleMesh

__all__ = ["load_fixed_scene", "scene_options"]


def _read_mesh(path: Path) -> TriangleMesh:
    geometry = _read_geometry(path)
    if not isinstance(geometry, TriangleMesh):
        raise InputFileError(
            f"{path}: expected the scene folder's triangle mesh, found a point cloud; "
            "regenerate the folder with `afford-sim scene generate`",
            path=str(path),
        )
    return geometry


def _read_geometry(path: Path) -> TriangleMesh | PointCloud:
    from afford_sim.io import read_geometry

    return read_geometry(path)


def load_fixed_scene(scene_path: str | Path, options: Any = None) -> FixedScene:
    """Read a generated scene folder, a closed mesh file or a point-cloud scan.

    Parameters
    ----------
    scene_path : str or Path
        A folder written by ``afford-sim scene generate`` (``scene.ply``, ``scene.xml``,
        ``annotations.json``; the pieces are its MJCF geoms), a closed mesh file (pieces by
        CoACD, cached by content hash) or a point cloud (pieces of its reconstructed surface).
    options : afford_sim.io.scene_frame.SceneOptions, optional
        For a file: where up is (a camera-frame capture is turned z-up; the env then works in
        that frame), thinning voxel, coordinate bound. Every point is kept by default.

    Returns
    -------
    scene : FixedScene
        The mesh and a lazy source of its convex pieces.

    Raises
    ------
    InputFileError
        A missing or unreadable file.
    """
    from afford_sim.validation.config import ValidationConfig

    path = Path(scene_path)
    if path.is_dir():
        for name in ("scene.ply", "scene.xml", "annotations.json"):
            if not (path / name).is_file():
                raise InputFileError(
                    f"{path / name}: missing; scene_path takes a folder written by "
                    "`afford-sim scene generate`, a mesh or a point-cloud scan",
                    path=str(path / name),
                )
        mesh = _read_mesh(path / "scene.ply")

        def folder_pieces() -> dict[str, Points3]:
            from afford_sim.validation.scene_input import pieces_from_mjcf

            return pieces_from_mjcf(path / "scene.xml")

        from afford_sim.validation.scene_input import tap_outlets

        return FixedScene(str(path), mesh, functools.cache(folder_pieces),
                          sources=tap_outlets(path))  # fmt: skip
    if not path.is_file():
        raise InputFileError(
            f"{path}: no such file or folder; scene_path takes a folder written by "
            "`afford-sim scene generate`, a mesh or a point-cloud scan (.ply, .pcd, .obj, "
            ".stl, .npz)",
            path=str(path),
        )
    from afford_sim.io.scene_frame import SceneOptions, read_scene

    geometry = read_scene(path, options or SceneOptions(voxel_m=None)).geometry
    if isinstance(geometry, PointCloud):

        def cloud_pieces() -> dict[str, Points3]:
            from afford_sim.validation.scene_input import pieces_from_geometry

            return pieces_from_geometry(geometry)  # surface reconstruction (open3d), then CoACD

        return FixedScene(str(path), None, functools.cache(cloud_pieces), geometry)
    mesh = geometry

    def mesh_pieces() -> dict[str, Points3]:
        from afford_sim.validation.rigid_body import object_convex_pieces

        pieces = object_convex_pieces(mesh, ValidationConfig())
        return {f"scene/{k}": p for k, p in enumerate(pieces)}

    return FixedScene(str(path), mesh, functools.cache(mesh_pieces))


def scene_options(scene_up: Any, scene_voxel_m: float | None) -> Any:
    """Return the :class:`~afford_sim.io.scene_frame.SceneOptions` of the env's keyword arguments.

    ``scene_up`` is ``None`` (z up), ``"auto"`` or three numbers (the up in file coordinates).
    """
    from afford_sim.io.scene_frame import SceneOptions, parse_up

    up = None if scene_up is None else parse_up(
        [scene_up] if isinstance(scene_up, str) else [str(v) for v in scene_up]
    )  # fmt: skip
    return SceneOptions(up=up, voxel_m=scene_voxel_m)
