"""Atomic writes: a failed write leaves no partial file and keeps the old one."""

from __future__ import annotations

import os
from pathlib import Path
from typing import BinaryIO

import numpy as np
import pytest

from afford_sim.errors import InputFileError
from afford_sim.geometry.mesh import PointCloud
from afford_sim.io.atomic import atomic_open, atomic_write
from afford_sim.io.formats.load import write_points


class _Boom(RuntimeError):
    pass


def _half_then_fail(handle: BinaryIO) -> None:
    handle.write(b"half a file")
    raise _Boom("disk on fire")


def test_success_replaces_content(tmp_path: Path) -> None:
    path = tmp_path / "a.bin"
    path.write_bytes(b"old")
    atomic_write(path, lambda h: h.write(b"new"))
    assert path.read_bytes() == b"new"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.bin"]


def test_failure_keeps_the_old_file(tmp_path: Path) -> None:
    path = tmp_path / "a.bin"
    path.write_bytes(b"precious")
    with pytest.raises(_Boom):
        atomic_write(path, _half_then_fail)
    assert path.read_bytes() == b"precious"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.bin"]  # no temp file left


def test_failure_leaves_no_new_file(tmp_path: Path) -> None:
    with pytest.raises(_Boom), atomic_open(tmp_path / "b.bin") as handle:
        handle.write(b"partial")
        raise _Boom("interrupted")
    assert list(tmp_path.iterdir()) == []


def test_permissions_follow_umask(tmp_path: Path) -> None:
    path = tmp_path / "c.bin"
    atomic_write(path, lambda h: h.write(b"x"))
    umask = os.umask(0)
    os.umask(umask)
    assert path.stat().st_mode & 0o777 == 0o666 & ~umask


def test_missing_folder(tmp_path: Path) -> None:
    with pytest.raises(
        InputFileError,
        match=r"no/such/d\.bin: cannot write, the folder .* does "
        r"not exist; create it first",
    ):
        atomic_write(tmp_path / "no" / "such" / "d.bin", lambda h: None)


def test_writer_failure_mid_way_keeps_old_cloud(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    path = tmp_path / "c.npz"
    old = PointCloud(np.ones((3, 3)))
    write_points(path, old)
    before = path.read_bytes()

    def broken_savez(*args: object, **kwargs: object) -> None:
        raise _Boom("savez failed")

    monkeypatch.setattr(np, "savez_compressed", broken_savez)
    with pytest.raises(_Boom):
        write_points(path, PointCloud(np.zeros((5, 3))))
    assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c.npz"]
