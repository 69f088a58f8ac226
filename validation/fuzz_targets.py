"""Fuzz targets: the afford_sim readers and the CLI commands that read files, by name.

A :class:`Target` names the corpus keys whose seeds it mutates and a ``run(case_folder,
main_file)`` that calls the reader (or ``afford_sim.cli.main`` in-process, output captured).
Hidden ``_selftest_*`` targets misbehave on purpose (``KeyError``, hang, crash, 3 GiB
allocation) to test the harness. Part of the harness ``validation/fuzzing.py``.
"""

from __future__ import annotations

import contextlib
import io
import os
import struct
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from fuzz_corpus import LEGACY_ID


@dataclass(frozen=True)
class CliResult:
    """Exit code and captured output of one ``afford_sim.cli.main`` call."""

    code: int
    stdout: str
    stderr: str


@dataclass(frozen=True)
class Target:
    """A reader or a CLI command under test.

    Attributes
    ----------
    name : str
        Name used in reports and reproducers.
    corpus : tuple of str
        Corpus keys whose seeds it mutates.
    run : callable
        ``run(case_folder, main_file)``; readers return anything, CLI targets a
        :class:`CliResult`.
    cli : bool
        A CLI target.
    weight : float
        Share of a campaign's cases relative to a reader (CLI cases are a fraction).
    support : tuple of str
        Corpus support files copied beside the mutated input.
    hidden : bool
        A self-test of the harness, never in a default campaign (and never warmed up).
    """

    name: str
    corpus: tuple[str, ...]
    run: Callable[[Path, str], Any]
    cli: bool = False
    weight: float = 1.0
    support: tuple[str, ...] = ()
    hidden: bool = False


def _file_reader(import_path: str) -> Callable[[Path, str], Any]:
    module, name = import_path.rsplit(".", 1)

    def run(d: Path, main: str) -> Any:
        import importlib

        return getattr(importlib.import_module(module), name)(d / main)

    return run


def _read_lzf(d: Path, main: str) -> Any:
    """LZF target files are ``<uint32 expected size><stream>`` (the PCD body's framing)."""
    from afford_sim.io.formats.lzf import lzf_decompress

    data = (d / main).read_bytes()
    expected = struct.unpack_from("<I", data)[0] if len(data) >= 4 else 0
    return lzf_decompress(data[4:], expected)


def _load_points(d: Path, main: str) -> Any:
    from afford_sim.io import load_points

    return load_points(d / main, n_samples=64, rng=np.random.default_rng(0), min_points=4)


def _read_detections(d: Path, main: str) -> Any:
    """``read_detections``, then the per-entry parsing ``afford-sim validate`` applies."""
    from afford_sim.commands._requests import entry_fields
    from afford_sim.io.project.detections import read_detections

    doc = read_detections(d / main)
    for entry in list(doc["detections"])[:1000]:
        entry_fields(entry, d)
    return doc


VERDICT_READERS = (
    "afford_sim.io.project.verdicts.read_verdicts",
    "afford_sim.io.project.detections.read_verdicts",
)
"""Where a verdicts-file reader may live; the first that imports is fuzzed."""


def verdicts_reader() -> str | None:
    """Dotted path of afford_sim's verdicts-file reader, or None when there is none."""
    import importlib

    for path in VERDICT_READERS:
        module, name = path.rsplit(".", 1)
        try:
            if callable(getattr(importlib.import_module(module), name, None)):
                return path
        except ImportError:
            continue
    return None


def _read_verdicts(d: Path, main: str) -> Any:
    path = verdicts_reader()
    if path is None:
        raise RuntimeError("no verdicts reader in afford_sim")
    return _file_reader(path)(d, main)


def _read_legacy(d: Path, main: str) -> Any:
    from afford_sim.io.legacy.descriptor import read_legacy

    return read_legacy(d, LEGACY_ID)


def _cli(argv: Callable[[Path, str], list[str]]) -> Callable[[Path, str], CliResult]:
    def run(d: Path, main: str) -> CliResult:
        from afford_sim.cli import main as cli_main

        out, err = io.StringIO(), io.StringIO()
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                code = cli_main([str(a) for a in argv(d, main)])
            except SystemExit as exc:  # argparse: 2 on a usage error, 0 for --help
                code = exc.code if isinstance(exc.code, int) else 1
        return CliResult(int(code), out.getvalue(), err.getvalue())

    return run


_GEOMETRY = ("ply", "pcd", "obj", "stl", "npz")


def _targets() -> dict[str, Target]:
    cli = 0.25
    out = [
        Target("ply", ("ply",), _file_reader("afford_sim.io.read_ply")),
        Target("pcd", ("pcd",), _file_reader("afford_sim.io.read_pcd")),
        Target("lzf", ("lzf",), _read_lzf),
        Target("obj", ("obj",), _file_reader("afford_sim.io.read_obj")),
        Target("stl", ("stl",), _file_reader("afford_sim.io.read_stl")),
        Target("npz", ("npz",), _file_reader("afford_sim.io.read_npz")),
        Target("load_points", ("mesh",), _load_points),
        Target("tensor", ("tensor",), _file_reader("afford_sim.io.project.tensor.read_tensor")),
        Target("agglomerated", ("agglomerated",),
               _file_reader("afford_sim.io.project.agglomerated.read_any_descriptor")),
        Target("legacy", ("legacy",), _read_legacy),
        Target("detections", ("detections",), _read_detections),
        Target("verdicts", ("verdicts",), _read_verdicts),
        Target("catalogue", ("catalogue",),
               _file_reader("afford_sim.io.project.catalogue.read_catalogue")),
        Target("cli_detect_descriptor", ("tensor", "agglomerated"), _cli(lambda d, m: [
            "detect", d / "scene.ply", "--descriptor", d / m, "--points", "3", "-q",
            "-o", d / "out.json"]), cli=True, weight=cli, support=("scene.ply",)),
        Target("cli_detect_scene", _GEOMETRY, _cli(lambda d, m: [
            "detect", d / m, "--descriptor", d / "tensor.npz", "--points", "3",
            "--dense-points", "2000", "-q", "-o", d / "out.json"]),
            cli=True, weight=cli, support=("tensor.npz",)),
        Target("cli_train_object", _GEOMETRY, _cli(lambda d, m: [
            "train", "--affordance", "Place", "--object", d / m, "--scene", d / "slab.ply",
            "--anchor", "0", "0", "0", "--object-points", "300", "--scene-points", "3000",
            "-o", d / "out.npz", "--force", "-q"]), cli=True, weight=cli, support=("slab.ply",)),
        Target("cli_train_pose", ("pose",), _cli(lambda d, m: [
            "train", "--affordance", "Place", "--object", d / "box.ply", "--scene",
            d / "slab.ply", "--pose", d / m, "--object-points", "300", "--scene-points", "3000",
            "-o", d / "out.npz", "--force", "-q"]), cli=True, weight=cli,
            support=("box.ply", "slab.ply")),
        Target("cli_import_legacy", ("legacy",), _cli(lambda d, m: [
            "import-legacy", d, "--id", str(LEGACY_ID), "-o", d / "out.npz", "--force"]),
            cli=True, weight=cli),
        Target("cli_export_legacy", ("agglomerated",), _cli(lambda d, m: [
            "export-legacy", d / m, "--id", "3", "-o", d / "exported", "--force"]),
            cli=True, weight=cli),
        Target("cli_agglomerate", ("tensor",), _cli(lambda d, m: [
            "agglomerate", d / m, d / "other.npz", "-o", d / "out.npz", "--force"]),
            cli=True, weight=cli, support=("other.npz",)),
        Target("cli_validate", ("detections",), _cli(lambda d, m: [
            "validate", d / m, "--scene", d / "slab.ply", "-o", d / "out.json", "--force"]),
            cli=True, weight=cli, support=("slab.ply",)),
        Target("cli_catalogue", ("catalogue",), _cli(lambda d, m: [
            "catalogue", "--catalogue", d / m]), cli=True, weight=cli),
    ]  # fmt: skip
    out += [Target(f"_selftest_{k}", ("lzf",), fn, hidden=True) for k, fn in _SELFTESTS.items()]
    return {t.name: t for t in out}


def _raise_keyerror(d: Path, main: str) -> Any:
    return {}["missing"]


def _raise_typed(d: Path, main: str) -> Any:
    from afford_sim.errors import FileFormatError

    raise FileFormatError(f"{d / main}: corrupt (self-test)", path=str(d / main))


def _hang(d: Path, main: str) -> Any:
    time.sleep(3600)


def _crash(d: Path, main: str) -> Any:
    os._exit(3)


def _allocate(d: Path, main: str) -> Any:
    return np.ones(3 << 30, dtype=np.uint8)  # 3 GiB: above the cap


def _slow(d: Path, main: str) -> Any:
    time.sleep(1.2)  # slow against a threshold of 1 s (the tests' summarise(slow_s=1.0))


_SELFTESTS: dict[str, Callable[[Path, str], Any]] = {
    "keyerror": _raise_keyerror, "typed": _raise_typed, "hang": _hang, "crash": _crash,
    "memory": _allocate, "slow": _slow,
}  # fmt: skip
TARGETS: dict[str, Target] = _targets()
"""Every target by name (hidden self-tests included)."""


def default_targets() -> list[str]:
    """Names of the targets of a default campaign (verdicts only when a reader exists)."""
    names = [n for n, t in TARGETS.items() if not t.hidden]
    return [n for n in names if n != "verdicts" or verdicts_reader() is not None]
