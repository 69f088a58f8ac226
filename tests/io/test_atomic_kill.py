"""Nothing lost: a writer killed (SIGKILL) mid-write leaves the old file intact, byte for byte.

Each test writes an old version of a file with one of afford_sim's writers, then starts a
child process (``python -c``) that writes a new, larger version over it. In the child,
:mod:`afford_sim.io.atomic` sees a patched ``os`` whose file handles block forever right after
their first chunk reached the temporary file (``mode="write"``), or whose ``os.replace`` blocks
(``mode="replace"``: the temporary file is complete, the rename has not happened). The child
then signals through a marker file and the test kills it with SIGKILL: no ``finally`` block, no
clean-up. The old file must be unchanged, and the only other thing in the folder may be the
writer's hidden temporary file ``.NAME.<hex>.tmp`` (which holds the partial new version).

One test per writer: PLY, PCD, NPZ, OBJ and STL through ``write_points``/``write_mesh``, single
and agglomerated descriptor archives, the legacy export (nine files), detections, verdicts
(``afford-sim validate``'s writer), PNG, the scene generator's text files, the demo's JSON, and
rerun recordings (:mod:`afford_sim.viz.session`, its own temporary file and ``os.replace``).
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import textwrap
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from afford_sim.geometry.mesh import PointCloud, TriangleMesh

_CHILD = textwrap.dedent(
    """
    import os, sys, time, types
    MARKER, MODE, BLOCK_AT, PATH = sys.argv[1], sys.argv[2], int(sys.argv[3]), sys.argv[4]

    def block():
        open(MARKER, "w").close()
        time.sleep(3600)

    class BlockingHandle:
        opened = 0

        def __init__(self, handle):
            self._h = handle
            BlockingHandle.opened += 1
            self._block = BlockingHandle.opened >= BLOCK_AT

        def write(self, data):
            n = self._h.write(data)
            if self._block:
                self._h.flush()  # the first chunk is on disk, in the temporary file
                block()
            return n

        def __getattr__(self, name):
            return getattr(self._h, name)

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            return self._h.__exit__(*exc)

    def patched_os(real):
        proxy = types.SimpleNamespace(**{k: getattr(real, k) for k in dir(real)})
        if MODE == "write":
            proxy.fdopen = lambda fd, *a, **k: BlockingHandle(real.fdopen(fd, *a, **k))
        else:
            proxy.replace = lambda src, dst: block()
        return proxy

    import afford_sim.io.atomic
    afford_sim.io.atomic.os = patched_os(os)
    """
)
"""Prelude of every child: ``os`` of the atomic module patched to block at the chosen point."""

_TEMP = re.compile(r"^\.(?P<name>.+)\.[0-9a-f]{12}\.tmp$")


def _kill_mid_write(
    tmp_path: Path, code: str, arg: Path, *, mode: str = "write", block_at: int = 1
) -> None:
    """Run ``code`` in a child until it blocks inside a write, then SIGKILL it."""
    marker = tmp_path / "blocked.marker"
    marker.unlink(missing_ok=True)
    script = _CHILD + textwrap.dedent(code)
    argv = [sys.executable, "-c", script, str(marker), mode, str(block_at), str(arg)]
    proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 120
        while not marker.exists():
            if proc.poll() is not None:
                err = proc.stderr.read().decode() if proc.stderr else ""
                pytest.fail(f"the writer ended without blocking (exit {proc.returncode}):\n{err}")
            if time.monotonic() > deadline:
                pytest.fail("the writer did not reach the blocking point in 120 s")
            time.sleep(0.02)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(30)
        assert proc.returncode == -signal.SIGKILL
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        if proc.stderr:
            proc.stderr.close()


def _snapshot(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in folder.iterdir() if p.is_file()}


def _assert_old_files_intact(
    folder: Path, before: dict[str, bytes], *, partial_expected: bool = True
) -> None:
    after = _snapshot(folder)
    temps = {n for n in after if _TEMP.match(n)}
    for name, data in before.items():
        assert name in after, f"{name} disappeared"
        assert after[name] == data, f"{name} changed although its writer was killed"
    extra = set(after) - set(before) - temps
    assert not extra, f"files other than the old ones and hidden temporaries: {sorted(extra)}"
    if partial_expected:  # the kill really came mid-write: a temporary holds the new bytes
        assert temps, "no temporary file: the writer was not killed inside atomic_open"
        assert all(_TEMP.match(n)["name"] in before for n in temps)  # type: ignore[index]


def _old_then_kill(
    tmp_path: Path,
    write_old: Callable[[Path], Any],
    child_code: str,
    name: str,
    **kw: Any,
) -> Path:
    folder = tmp_path / "out"
    folder.mkdir()
    target = folder / name
    write_old(target)
    before = _snapshot(folder)
    assert before, "the old version was not written"
    _kill_mid_write(tmp_path, child_code, target, **kw)
    _assert_old_files_intact(folder, before)
    return target


def _small_cloud() -> PointCloud:
    return PointCloud(np.random.default_rng(0).uniform(-1, 1, size=(10, 3)))


def _small_mesh() -> TriangleMesh:
    from afford_sim.geometry.primitives import box_mesh

    return box_mesh([0.0, 0.0, 0.0], [0.1, 0.2, 0.3])


_BIG_CLOUD = """
import numpy as np
from afford_sim.geometry.mesh import PointCloud
cloud = PointCloud(np.random.default_rng(1).uniform(-1, 1, size=(200_000, 3)))
"""
_BIG_MESH = """
import numpy as np
from afford_sim.geometry.mesh import TriangleMesh
rng = np.random.default_rng(1)
mesh = TriangleMesh(rng.uniform(-1, 1, size=(5_000, 3)), rng.integers(0, 5_000, size=(8_000, 3)))
"""

# --- geometry files ---------------------------------------------------------------------------

GEOMETRY = {
    "cloud.ply": ("points", True, "write_points(PATH, cloud)"),
    "cloud_ascii.ply": ("points", False, "write_points(PATH, cloud, binary=False)"),
    "mesh.ply": ("mesh", True, "write_mesh(PATH, mesh)"),
    "cloud.pcd": ("points", True, "write_points(PATH, cloud)"),
    "cloud_ascii.pcd": ("points", False, "write_points(PATH, cloud, binary=False)"),
    "cloud.npz": ("points", True, "write_points(PATH, cloud)"),
    "mesh.obj": ("mesh", True, "write_mesh(PATH, mesh)"),
    "mesh.stl": ("mesh", True, "write_mesh(PATH, mesh)"),
    "mesh_ascii.stl": ("mesh", False, "write_mesh(PATH, mesh, binary=False)"),
}


@pytest.mark.parametrize("name", sorted(GEOMETRY))
def test_geometry_writer_killed_mid_write_keeps_the_old_file(tmp_path: Path, name: str) -> None:
    from afford_sim.io import write_mesh, write_points

    kind, binary, call = GEOMETRY[name]
    if kind == "points":
        old = lambda p: write_points(p, _small_cloud(), binary=binary)  # noqa: E731
    else:
        old = lambda p: write_mesh(p, _small_mesh(), binary=binary)  # noqa: E731
    code = (_BIG_CLOUD if kind == "points" else _BIG_MESH) + (
        f"from afford_sim.io import write_mesh, write_points\n{call}\n"
    )
    _old_then_kill(tmp_path, old, code, name)


def test_compressed_pcd_writer_killed_mid_write_keeps_the_old_file(tmp_path: Path) -> None:
    from afford_sim.io import write_pcd

    code = _BIG_CLOUD.replace("200_000", "20_000") + (
        "from afford_sim.io import write_pcd\n"
        "write_pcd(PATH, cloud, encoding='binary_compressed')\n"
    )
    old = lambda p: write_pcd(p, _small_cloud(), encoding="binary_compressed")  # noqa: E731
    _old_then_kill(tmp_path, old, code, "cloud.pcd")


@pytest.mark.parametrize("name", ["cloud.ply", "cloud.npz"])
def test_killed_before_the_rename_keeps_the_old_file(tmp_path: Path, name: str) -> None:
    """The whole new file sits in the temporary; the target is untouched until os.replace."""
    from afford_sim.io import write_points

    code = _BIG_CLOUD + "from afford_sim.io import write_points\nwrite_points(PATH, cloud)\n"
    target = _old_then_kill(
        tmp_path, lambda p: write_points(p, _small_cloud()), code, name, mode="replace"
    )
    (temp,) = (p for p in target.parent.iterdir() if _TEMP.match(p.name))
    assert temp.stat().st_size > 200_000 * 12  # complete: at least the float32 coordinates


# --- descriptors ------------------------------------------------------------------------------

_TRAIN = """
import numpy as np
from afford_sim.descriptors.tensor import TensorConfig, compute_interaction_tensor, place_on_anchor
from afford_sim.geometry.primitives import box_mesh
from afford_sim.geometry.sampling import sample_surface

def train(seed, n_query, name, half=0.04):
    rng = np.random.default_rng(seed)
    q = sample_surface(box_mesh([-half, -0.03, 0.0], [half, 0.03, 0.05]), n_query, rng).points
    s = sample_surface(box_mesh([-0.3, -0.3, -0.04], [0.3, 0.3, 0.0]), 3_000, rng).points
    a = np.zeros(3)
    return compute_interaction_tensor(
        q, s, place_on_anchor(q, a), a, affordance="Place", object_name=name,
        config=TensorConfig(n_keypoints=32), rng=rng,
    )
"""


def _trainer() -> dict[str, Any]:
    scope: dict[str, Any] = {}
    exec(_TRAIN, scope)
    return scope


def _agglomerate(tensors: list[Any]) -> Any:
    from afford_sim.descriptors.agglomeration import AgglomerationConfig, agglomerate

    return agglomerate(tensors, AgglomerationConfig(cell_m=0.02))


def test_tensor_writer_killed_mid_write_keeps_the_old_file(tmp_path: Path) -> None:
    from afford_sim.io.tensor_file import write_tensor

    train = _trainer()["train"]
    code = _TRAIN + (
        "from afford_sim.io.tensor_file import write_tensor\n"
        "write_tensor(PATH, train(2, 3_000, 'new-box'))\n"
    )
    _old_then_kill(tmp_path, lambda p: write_tensor(p, train(1, 500, "old-box")), code, "d.npz")


def test_agglomerated_writer_killed_mid_write_keeps_the_old_file(tmp_path: Path) -> None:
    from afford_sim.io.agglomerated_file import write_agglomerated

    train = _trainer()["train"]
    old = _agglomerate([train(1, 500, "a"), train(2, 500, "b", 0.02)])
    code = _TRAIN + (
        "from afford_sim.descriptors.agglomeration import AgglomerationConfig, agglomerate\n"
        "from afford_sim.io.agglomerated_file import write_agglomerated\n"
        "desc = agglomerate([train(3, 2_000, 'c'), train(4, 2_000, 'd', 0.02)],\n"
        "                   AgglomerationConfig(cell_m=0.01))\n"
        "write_agglomerated(PATH, desc)\n"
    )
    _old_then_kill(tmp_path, lambda p: write_agglomerated(p, old), code, "multi.npz")


_LEGACY_CHILD = (
    _TRAIN
    + """
from pathlib import Path
from afford_sim.descriptors.agglomeration import AgglomerationConfig, agglomerate
from afford_sim.io.legacy import write_legacy
desc = agglomerate([train(3, 2_000, 'c'), train(4, 2_000, 'd', 0.02)],
                   AgglomerationConfig(cell_m=0.01))
write_legacy(Path(PATH).parent, 7, desc, overwrite=True)
"""
)


def _legacy_old(tmp_path: Path) -> tuple[Path, dict[str, bytes]]:
    from afford_sim.io.legacy import legacy_paths, write_legacy

    train = _trainer()["train"]
    folder = tmp_path / "out"
    folder.mkdir()
    write_legacy(folder, 7, _agglomerate([train(1, 500, "a"), train(2, 500, "b", 0.02)]))
    paths = legacy_paths(folder, 7)
    assert {p.name for p in paths.all()} == set(_snapshot(folder))
    return paths.centroids, _snapshot(folder)


def test_legacy_export_killed_in_its_first_file_keeps_the_old_descriptor(tmp_path: Path) -> None:
    from afford_sim.io.legacy import read_legacy

    first, before = _legacy_old(tmp_path)
    _kill_mid_write(tmp_path, _LEGACY_CHILD, first)
    _assert_old_files_intact(first.parent, before)
    assert read_legacy(first.parent, 7).n_affordances == 2  # still the old, consistent set


def test_legacy_export_killed_in_a_later_file_keeps_every_file_whole(tmp_path: Path) -> None:
    """Each of the nine files is written atomically: after a kill in the fifth, each file is
    wholly old or wholly new (the set as a whole is not one atomic unit)."""
    first, before = _legacy_old(tmp_path)
    _kill_mid_write(tmp_path, _LEGACY_CHILD, first, block_at=5)
    after = _snapshot(first.parent)
    assert {n for n in after if not _TEMP.match(n)} == set(before)
    changed = [n for n in before if after[n] != before[n]]
    assert len(changed) == 4, changed  # the four files before the one being written
    temps = [n for n in after if _TEMP.match(n)]
    assert len(temps) == 1 and after[temps[0]]  # the fifth, partial, only in its temporary


# --- JSON, PNG and recordings -----------------------------------------------------------------

_DETECTIONS = """
import numpy as np
from afford_sim.descriptors.detection import Detection

def detections(n):
    T = np.eye(4)
    return [Detection("Place", "brick", np.zeros(3), i % 8, 0.1 * i, 0.9, T) for i in range(n)]
"""


def test_detections_writer_killed_mid_write_keeps_the_old_file(tmp_path: Path) -> None:
    from afford_sim.io.detections_file import write_detections

    scope: dict[str, Any] = {}
    exec(_DETECTIONS, scope)
    code = _DETECTIONS + (
        "from afford_sim.io.detections_file import write_detections\n"
        "write_detections(PATH, detections(3_000), {'seed': 1})\n"
    )
    old = lambda p: write_detections(p, scope["detections"](2), {"seed": 0})  # noqa: E731
    _old_then_kill(tmp_path, old, code, "det.json")


def test_verdicts_writer_killed_mid_write_keeps_the_old_file(tmp_path: Path) -> None:
    from afford_sim.commands import validate

    def doc(n: int) -> dict[str, Any]:
        verdicts = [{"index": i, "affordance": "Place", "object": "brick", "verdict": "stable"}
                    for i in range(n)]  # fmt: skip
        return {"schema": validate.SCHEMA, "complete": True, "verdicts": verdicts}

    code = (
        "from afford_sim.commands import validate\n"
        "verdicts = [{'index': i, 'verdict': 'stable'} for i in range(50_000)]\n"
        "validate._write_json(PATH, {'schema': validate.SCHEMA, 'verdicts': verdicts})\n"
    )
    _old_then_kill(tmp_path, lambda p: validate._write_json(p, doc(2)), code, "verdicts.json")


def test_png_writer_killed_mid_write_keeps_the_old_file(tmp_path: Path) -> None:
    from afford_sim.io.png import write_png

    code = (
        "import numpy as np\nfrom afford_sim.io.png import write_png\n"
        "image = np.random.default_rng(0).integers(0, 255, size=(600, 800, 3), dtype=np.uint8)\n"
        "write_png(PATH, image)\n"
    )
    old = lambda p: write_png(p, np.zeros((4, 5, 3), dtype=np.uint8))  # noqa: E731
    _old_then_kill(tmp_path, old, code, "image.png")


def test_scene_text_writer_killed_mid_write_keeps_the_old_file(tmp_path: Path) -> None:
    from afford_sim.commands import scene

    code = (
        "from pathlib import Path\nfrom afford_sim.commands import scene\n"
        "scene._write_text(Path(PATH), '<mujoco>' + ' ' * 1_000_000 + '</mujoco>')\n"
    )
    old = lambda p: scene._write_text(p, "<mujoco/>")  # noqa: E731
    _old_then_kill(tmp_path, old, code, "scene.xml")


def test_demo_json_writer_killed_mid_write_keeps_the_old_file(tmp_path: Path) -> None:
    from afford_sim import demo_run

    code = (
        "from pathlib import Path\nfrom afford_sim import demo_run\n"
        "demo_run._write_json(Path(PATH), {'rows': list(range(200_000))})\n"
    )
    old = lambda p: demo_run._write_json(p, {"rows": [1, 2]})  # noqa: E731
    _old_then_kill(tmp_path, old, code, "summary.json")


def test_rerun_recording_killed_before_its_rename_keeps_the_old_file(tmp_path: Path) -> None:
    """Recordings stream into their own temporary file and appear by ``os.replace``."""
    pytest.importorskip("rerun")
    folder = tmp_path / "out"
    folder.mkdir()
    target = folder / "run.rrd"
    target.write_bytes(b"an old recording")
    before = _snapshot(folder)
    code = """
import numpy as np
import afford_sim.viz.session as session
session.os = patched_os(os)
rec = session.open_recording("afford-sim-test", rrd_path=PATH)
rec.log("world/points", session.rr.Points3D(np.random.default_rng(0).normal(size=(50_000, 3))))
session.close_recording(rec)
"""
    _kill_mid_write(tmp_path, code, target, mode="replace")
    _assert_old_files_intact(folder, before)
