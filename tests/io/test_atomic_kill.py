"""Nothing lost: a writer killed (SIGKILL) mid-write leaves the old file intact, byte for byte.

For every writer, the test writes an old version of a file with it, then a child process
(``python -c``) writes a new, larger version over it. In the child, :mod:`afford_sim.io.atomic`
sees a patched ``os`` whose file handles block forever right after their first chunk reached the
temporary file (``mode="write"``), or whose ``os.replace`` blocks (``mode="replace"``: the
temporary file is complete, the rename has not happened). Once the writer has signalled that it
is blocked (a marker file), the child is killed with SIGKILL: no ``finally``, no clean-up. The
old file must be unchanged, and the only other file in its folder the writer's hidden temporary
``.NAME.<hex>.tmp`` (holding part of the new version, which proves the kill came mid-write).

Writers: PLY, PCD (three encodings), NPZ, OBJ and STL through ``write_points``/``write_mesh``;
single and agglomerated descriptor archives; the legacy export (nine files); detections;
verdicts (``afford-sim validate``'s writer); PNG; the scene generator's text files; the demo's
JSON; rerun recordings (:mod:`afford_sim.viz.session`, its own temporary file and rename). To
keep the suite fast, the writers of one mode run as threads of one child, each blocked in its
own write when the child is killed; every writer still has its own test.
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
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from afford_sim.geometry.mesh import PointCloud, TriangleMesh

_PRELUDE = textwrap.dedent(
    """
    import os, sys, threading, time, traceback, types
    MARKERS, MODE, BLOCK_AT = sys.argv[1], sys.argv[2], int(sys.argv[3])
    JOBS = dict(arg.split("=", 1) for arg in sys.argv[4:])  # job name -> target path

    def block():
        name = threading.current_thread().name
        open(os.path.join(MARKERS, name + ".blocked"), "w").close()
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
"""Prelude of the child: ``os`` of the atomic module patched to block at the chosen point."""

_RUN_JOBS = textwrap.dedent(
    """
    def _run(name, path):
        try:
            globals()["job_" + name](path)
        except BaseException:
            with open(os.path.join(MARKERS, name + ".error"), "w") as fh:
                fh.write(traceback.format_exc())
        else:
            open(os.path.join(MARKERS, name + ".finished"), "w").close()

    for _name, _path in JOBS.items():
        threading.Thread(target=_run, args=(_name, _path), name=_name, daemon=True).start()
    time.sleep(3600)
    """
)
_TEMP = re.compile(r"^\.(?P<name>.+)\.[0-9a-f]{12}\.tmp$")


@dataclass(frozen=True)
class Writer:
    """One writer under test: how to write the old file here and the new one in the child."""

    file: str
    write_old: Callable[[Path], Any]
    child: str
    """Source defining ``job_<name>(path)``, which writes the new, larger version."""


def _kill_children(
    workdir: Path,
    jobs: dict[str, tuple[Writer, Path]],
    *,
    setup: str = "",
    mode: str = "write",
    block_at: int = 1,
) -> dict[str, str]:
    """Run ``jobs`` as threads of one child until each is blocked (or failed); SIGKILL it.

    Returns each job's state: ``"blocked"``, or the traceback of a job that failed or finished
    without blocking.
    """
    markers = workdir / "markers"
    markers.mkdir()
    script = _PRELUDE + setup + "".join(w.child for w, _ in jobs.values()) + _RUN_JOBS
    argv = [sys.executable, "-c", script, str(markers), mode, str(block_at)]
    argv += [f"{name}={path}" for name, (_, path) in jobs.items()]
    proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    states: dict[str, str] = {}
    try:
        deadline = time.monotonic() + 180
        while len(states) < len(jobs):
            for name in jobs:
                for state in ("blocked", "error", "finished"):
                    marker = markers / f"{name}.{state}"
                    if name not in states and marker.exists():
                        states[name] = "blocked" if state == "blocked" else (
                            f"{state}: {marker.read_text() or 'without blocking'}"
                        )  # fmt: skip
            if proc.poll() is not None:
                err = proc.stderr.read().decode() if proc.stderr else ""
                pytest.fail(f"the writer child exited early ({proc.returncode}):\n{err}")
            if time.monotonic() > deadline:
                pytest.fail(f"writers not blocked after 180 s: {sorted(set(jobs) - set(states))}")
            time.sleep(0.02)
        time.sleep(0.05)  # let the blocked threads sit in sleep()
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(30)
        assert proc.returncode == -signal.SIGKILL
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        if proc.stderr:
            proc.stderr.close()
    return states


def _snapshot(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in folder.iterdir() if p.is_file()}


def _assert_old_files_intact(folder: Path, before: dict[str, bytes]) -> None:
    after = _snapshot(folder)
    temps = {n for n in after if _TEMP.match(n)}
    for name, data in before.items():
        assert name in after, f"{name} disappeared"
        assert after[name] == data, f"{name} changed although its writer was killed"
    extra = set(after) - set(before) - temps
    assert not extra, f"files other than the old ones and hidden temporaries: {sorted(extra)}"
    assert temps, "no temporary file: the writer was not killed inside its atomic write"
    assert all(_TEMP.match(n)["name"] in before for n in temps)  # type: ignore[index]


# --- the writers ------------------------------------------------------------------------------

_BIG_CLOUD = """
import numpy as np
from afford_sim.geometry.mesh import PointCloud, TriangleMesh
from afford_sim.io import write_mesh, write_pcd, write_points
BIG_CLOUD = PointCloud(np.random.default_rng(1).uniform(-1, 1, size=(200_000, 3)))
_rng = np.random.default_rng(1)
BIG_MESH = TriangleMesh(_rng.uniform(-1, 1, size=(5_000, 3)),
                        _rng.integers(0, 5_000, size=(8_000, 3)))
"""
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

def big_multi():
    from afford_sim.descriptors.agglomeration import AgglomerationConfig, agglomerate
    return agglomerate([train(3, 2_000, "c"), train(4, 2_000, "d", 0.02)],
                       AgglomerationConfig(cell_m=0.01))
"""
_DETECTIONS = """
import numpy as np
from afford_sim.descriptors.detection import Detection

def detections(n):
    T = np.eye(4)
    return [Detection("Place", "brick", np.zeros(3), i % 8, 0.1 * i, 0.9, T) for i in range(n)]
"""


def _scope(source: str) -> dict[str, Any]:
    scope: dict[str, Any] = {}
    exec(source, scope)
    return scope


def _small_cloud() -> PointCloud:
    return PointCloud(np.random.default_rng(0).uniform(-1, 1, size=(10, 3)))


def _small_mesh() -> TriangleMesh:
    from afford_sim.geometry.primitives import box_mesh

    return box_mesh([0.0, 0.0, 0.0], [0.1, 0.2, 0.3])


def _points(binary: bool) -> Callable[[Path], None]:
    from afford_sim.io import write_points

    return lambda p: write_points(p, _small_cloud(), binary=binary)


def _mesh(binary: bool) -> Callable[[Path], None]:
    from afford_sim.io import write_mesh

    return lambda p: write_mesh(p, _small_mesh(), binary=binary)


def _compressed_pcd(p: Path) -> None:
    from afford_sim.io import write_pcd

    write_pcd(p, _small_cloud(), encoding="binary_compressed")


def _tensor(p: Path) -> None:
    from afford_sim.io.project.tensor import write_tensor

    write_tensor(p, _scope(_TRAIN)["train"](1, 500, "old-box"))


def _agglomerated(p: Path) -> None:
    from afford_sim.descriptors.agglomeration import AgglomerationConfig, agglomerate
    from afford_sim.io.project.agglomerated import write_agglomerated

    train = _scope(_TRAIN)["train"]
    desc = agglomerate([train(1, 500, "a"), train(2, 500, "b", 0.02)], AgglomerationConfig(0.02))
    write_agglomerated(p, desc)


def _legacy(p: Path) -> None:
    from afford_sim.descriptors.agglomeration import AgglomerationConfig, agglomerate
    from afford_sim.io.legacy.descriptor import write_legacy

    train = _scope(_TRAIN)["train"]
    desc = agglomerate([train(1, 500, "a"), train(2, 500, "b", 0.02)], AgglomerationConfig(0.02))
    write_legacy(p.parent, 7, desc)


def _detections(p: Path) -> None:
    from afford_sim.io.project.detections import write_detections

    write_detections(p, _scope(_DETECTIONS)["detections"](2), {"seed": 0})


def _verdicts(p: Path) -> None:
    from afford_sim.commands import validate
    from afford_sim.io.project.verdicts import write_verdicts

    verdicts = [{"index": 0, "affordance": "Place", "object": "brick", "verdict": "stable"}]
    write_verdicts(p, {"schema": validate.SCHEMA, "complete": True, "verdicts": verdicts})


def _png(p: Path) -> None:
    from afford_sim.io.formats.png import write_png

    write_png(p, np.zeros((4, 5, 3), dtype=np.uint8))


def _scene_text(p: Path) -> None:
    from afford_sim.commands import scene

    scene._write_text(p, "<mujoco/>")


def _demo_json(p: Path) -> None:
    from afford_sim.pipeline import report

    report.write_json(p, {"rows": [1, 2]})


def _geometry_job(name: str, call: str) -> str:
    return f"\ndef job_{name}(PATH):\n    {call}\n"


WRITERS: dict[str, Writer] = {
    "ply_cloud": Writer("cloud.ply", _points(True),
                        _geometry_job("ply_cloud", "write_points(PATH, BIG_CLOUD)")),
    "ply_cloud_ascii": Writer("cloud.ply", _points(False), _geometry_job(
        "ply_cloud_ascii", "write_points(PATH, BIG_CLOUD, binary=False)")),
    "ply_mesh": Writer("mesh.ply", _mesh(True),
                       _geometry_job("ply_mesh", "write_mesh(PATH, BIG_MESH)")),
    "pcd_binary": Writer("cloud.pcd", _points(True),
                         _geometry_job("pcd_binary", "write_points(PATH, BIG_CLOUD)")),
    "pcd_ascii": Writer("cloud.pcd", _points(False), _geometry_job(
        "pcd_ascii", "write_points(PATH, BIG_CLOUD, binary=False)")),
    "pcd_compressed": Writer("cloud.pcd", _compressed_pcd, _geometry_job(
        "pcd_compressed", "write_pcd(PATH, PointCloud(BIG_CLOUD.points[:20_000]), "
        "encoding='binary_compressed')")),
    "npz": Writer("cloud.npz", _points(True),
                  _geometry_job("npz", "write_points(PATH, BIG_CLOUD)")),
    "obj": Writer("mesh.obj", _mesh(True), _geometry_job("obj", "write_mesh(PATH, BIG_MESH)")),
    "stl_binary": Writer("mesh.stl", _mesh(True),
                         _geometry_job("stl_binary", "write_mesh(PATH, BIG_MESH)")),
    "stl_ascii": Writer("mesh.stl", _mesh(False), _geometry_job(
        "stl_ascii", "write_mesh(PATH, BIG_MESH, binary=False)")),
    "tensor": Writer("d.npz", _tensor, """
def job_tensor(PATH):
    from afford_sim.io.project.tensor import write_tensor
    write_tensor(PATH, train(2, 3_000, "new-box"))
"""),
    "agglomerated": Writer("multi.npz", _agglomerated, """
def job_agglomerated(PATH):
    from afford_sim.io.project.agglomerated import write_agglomerated
    write_agglomerated(PATH, big_multi())
"""),
    "legacy": Writer("New7_Approx_descriptor_8.pcd", _legacy, """
def job_legacy(PATH):
    from pathlib import Path
    from afford_sim.io.legacy.descriptor import write_legacy
    write_legacy(Path(PATH).parent, 7, big_multi(), overwrite=True)
"""),
    "detections": Writer("det.json", _detections, """
def job_detections(PATH):
    from afford_sim.io.project.detections import write_detections
    write_detections(PATH, detections(3_000), {"seed": 1})
"""),
    "verdicts": Writer("verdicts.json", _verdicts, """
def job_verdicts(PATH):
    from afford_sim.commands import validate
    from afford_sim.io.project.verdicts import write_verdicts
    verdicts = [{"index": i, "verdict": "stable"} for i in range(50_000)]
    write_verdicts(PATH, {"schema": validate.SCHEMA, "verdicts": verdicts})
"""),
    "png": Writer("image.png", _png, """
def job_png(PATH):
    from afford_sim.io.formats.png import write_png
    rng = np.random.default_rng(0)
    write_png(PATH, rng.integers(0, 255, size=(600, 800, 3), dtype=np.uint8))
"""),
    "scene_text": Writer("scene.xml", _scene_text, """
def job_scene_text(PATH):
    from pathlib import Path
    from afford_sim.commands import scene
    scene._write_text(Path(PATH), "<mujoco>" + " " * 1_000_000 + "</mujoco>")
"""),
    "demo_json": Writer("summary.json", _demo_json, """
def job_demo_json(PATH):
    from pathlib import Path
    from afford_sim.pipeline import report
    report.write_json(Path(PATH), {"rows": list(range(200_000))})
"""),
}  # fmt: skip
"""Every writer of afford_sim that goes through :mod:`afford_sim.io.atomic`."""
_SETUP = _BIG_CLOUD + _TRAIN + _DETECTIONS
"""Module-level code of the child that the writers' jobs share."""


def _prepare(root: Path, names: list[str]) -> dict[str, tuple[Writer, Path]]:
    jobs = {}
    for name in names:
        folder = root / name
        folder.mkdir()
        w = WRITERS[name]
        w.write_old(folder / w.file)
        jobs[name] = (w, folder / w.file)
    return jobs


@pytest.fixture(scope="module")
def killed_mid_write(
    tmp_path_factory: pytest.TempPathFactory,
) -> tuple[dict[str, str], dict[str, dict[str, bytes]], Path]:
    """Old files of every writer; one child killed while every writer is blocked mid-write."""
    root = tmp_path_factory.mktemp("atomic-kill")
    jobs = _prepare(root, sorted(WRITERS))
    before = {name: _snapshot(path.parent) for name, (_, path) in jobs.items()}
    states = _kill_children(root, jobs, setup=_SETUP)
    return states, before, root


@pytest.mark.parametrize("name", sorted(WRITERS))
def test_writer_killed_mid_write_keeps_the_old_file(
    killed_mid_write: tuple[dict[str, str], dict[str, dict[str, bytes]], Path], name: str
) -> None:
    states, before, root = killed_mid_write
    assert states[name] == "blocked", states[name]
    _assert_old_files_intact(root / name, before[name])


def test_the_legacy_set_is_still_readable_after_a_kill_in_its_first_file(
    killed_mid_write: tuple[dict[str, str], dict[str, dict[str, bytes]], Path],
) -> None:
    from afford_sim.io.legacy.descriptor import read_legacy

    _, before, root = killed_mid_write
    assert len(before["legacy"]) == 9  # the published eight files and our sidecar
    assert read_legacy(root / "legacy", 7).names == [("Place", "a"), ("Place", "b")]


@pytest.mark.parametrize("names", [["ply_cloud", "npz", "tensor"]])
def test_killed_before_the_rename_keeps_the_old_file(tmp_path: Path, names: list[str]) -> None:
    """The whole new file sits in the temporary; the target is untouched until os.replace."""
    jobs = _prepare(tmp_path, names)
    before = {name: _snapshot(path.parent) for name, (_, path) in jobs.items()}
    states = _kill_children(tmp_path, jobs, setup=_SETUP, mode="replace")
    for name in names:
        assert states[name] == "blocked", states[name]
        _assert_old_files_intact(tmp_path / name, before[name])
    (temp,) = (p for p in (tmp_path / "ply_cloud").iterdir() if _TEMP.match(p.name))
    assert temp.stat().st_size > 200_000 * 12  # complete: at least the float32 coordinates


def test_legacy_export_killed_in_a_later_file_keeps_the_old_set(tmp_path: Path) -> None:
    """The nine files are one set: the export writes every one to its temporary before it
    renames any (``atomic_write_all``), so a kill while writing the fifth leaves all nine old
    files as they were and the old descriptor readable; only temporaries are left."""
    from afford_sim.io.legacy.descriptor import read_legacy

    jobs = _prepare(tmp_path, ["legacy"])
    folder = tmp_path / "legacy"
    before = _snapshot(folder)
    old = read_legacy(folder, 7)
    states = _kill_children(tmp_path, jobs, setup=_SETUP, block_at=5)
    assert states["legacy"] == "blocked", states["legacy"]
    after = _snapshot(folder)
    assert {n: after[n] for n in before} == before  # every old file, byte for byte
    temps = [n for n in after if _TEMP.match(n)]
    assert len(temps) == 5 and all(after[t] for t in temps)  # four complete, the fifth partial
    assert read_legacy(folder, 7).names == old.names


def test_rerun_recording_killed_before_its_rename_keeps_the_old_file(tmp_path: Path) -> None:
    """Recordings stream into their own temporary file and appear by ``os.replace``."""
    pytest.importorskip("rerun")
    folder = tmp_path / "rrd"
    folder.mkdir()
    target = folder / "run.rrd"
    target.write_bytes(b"an old recording")
    before = _snapshot(folder)
    recording = Writer("run.rrd", lambda p: None, """
def job_rrd(PATH):
    import numpy as np
    import afford_sim.viz.session as session
    session.os = patched_os(os)
    rec = session.open_recording("afford-sim-test", rrd_path=PATH)
    points = np.random.default_rng(0).normal(size=(50_000, 3))
    rec.log("world/points", session.rr.Points3D(points))
    session.close_recording(rec)
""")  # fmt: skip
    states = _kill_children(tmp_path, {"rrd": (recording, target)}, mode="replace")
    assert states["rrd"] == "blocked", states["rrd"]
    _assert_old_files_intact(folder, before)
