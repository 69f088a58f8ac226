"""Scene input: generated folders, meshes and point clouds to static convex pieces."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from afford_sim.errors import ConfigError, DependencyNotInstalled, FileFormatError, InputFileError
from afford_sim.geometry.mesh import PointCloud
from afford_sim.geometry.primitives import box_mesh
from afford_sim.validation.scene_input import (
    pieces_from_geometry,
    pieces_from_mjcf,
    read_scene_pieces,
)

MJCF = """<mujoco><asset>
  <mesh name="s:floor/0"
        vertex="0 0 0  1 0 0  0 1 0  1 1 0  0 0 -0.1  1 0 -0.1  0 1 -0.1  1 1 -0.1"/>
</asset><worldbody><geom name="floor/0" type="mesh" mesh="s:floor/0"/></worldbody></mujoco>
"""


def _folder(tmp_path: Path, xml: str = MJCF, annotations: bool = True) -> Path:
    (tmp_path / "scene.xml").write_text(xml, encoding="utf-8")
    if annotations:
        (tmp_path / "annotations.json").write_text("{}", encoding="utf-8")
    return tmp_path


def test_generated_folder_is_read_from_its_mjcf(tmp_path: Path) -> None:
    pieces = read_scene_pieces(_folder(tmp_path))
    assert list(pieces) == ["floor/0"] and pieces["floor/0"].shape == (8, 3)
    assert pieces["floor/0"][:, 2].min() == pytest.approx(-0.1)
    assert pieces_from_mjcf(tmp_path / "scene.xml").keys() == pieces.keys()


def test_folder_without_annotations_or_with_bad_mjcf_raises(tmp_path: Path) -> None:
    (tmp_path / "a").mkdir()
    with pytest.raises(InputFileError, match=r"annotations\.json: missing"):
        read_scene_pieces(_folder(tmp_path / "a", annotations=False))
    (tmp_path / "b").mkdir()
    with pytest.raises(FileFormatError, match="not an MJCF file"):
        read_scene_pieces(_folder(tmp_path / "b", xml="<mujoco"))
    posed = MJCF.replace('mesh="s:floor/0"/>', 'mesh="s:floor/0" pos="1 0 0"/>')
    (tmp_path / "c").mkdir()
    with pytest.raises(FileFormatError, match="unposed mesh geom"):
        read_scene_pieces(_folder(tmp_path / "c", xml=posed))


def test_a_mesh_becomes_scene_pieces(tmp_path: Path) -> None:
    slab = box_mesh([-1.0, -1.0, -0.1], [1.0, 1.0, 0.0])
    pieces = read_scene_pieces(slab, cache_dir=tmp_path)
    assert list(pieces) == ["scene/0"]  # convex: one piece, no decomposition
    assert pieces_from_geometry(slab).keys() == pieces.keys()


def test_a_scene_file_needs_a_reader(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"read_geometry=afford_sim\.io\.read_geometry"):
        read_scene_pieces(tmp_path / "room.ply")
    slab = box_mesh([-1.0, -1.0, -0.1], [1.0, 1.0, 0.0])
    seen: list[Path] = []

    def reader(path: Path) -> object:
        seen.append(path)
        return slab

    pieces = read_scene_pieces(tmp_path / "room.ply", cache_dir=tmp_path, read_geometry=reader)
    assert seen == [tmp_path / "room.ply"] and list(pieces) == ["scene/0"]


def test_a_point_cloud_without_open3d_names_the_extra(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setitem(sys.modules, "open3d", None)
    cloud = PointCloud(np.random.default_rng(0).uniform(-1, 1, (500, 3)) * [1, 1, 0.1])
    with pytest.raises(DependencyNotInstalled, match=r'pip install "afford-sim\[recon\]"'):
        read_scene_pieces(cloud, cache_dir=tmp_path)
