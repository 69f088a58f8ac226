"""``afford-sim build-descriptors``: train the catalogue into the descriptor library.

Entries are trained as units of a resumable :mod:`afford_sim.jobs` job, in local worker processes
(``--jobs N``) or on Ray (``--runner ray``, ``--address`` for a cluster); each finished unit is
stored at once (``DIR/.build-units/``) and published to ``DIR/<name>.npz`` atomically when the
run ends, so an interrupted build keeps everything it finished. A rerun
skips every file whose stored library key (entry hash, seed, build and format versions; see
:func:`afford_sim.descriptors.library_build.library_key`) matches, and rebuilds stale or unreadable
ones; ``--force`` rebuilds all. Each entry's randomness comes from ``(seed, name)`` only, so the
result does not depend on ``--jobs`` or on which entries are built together.
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
import os
import sys
import time
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

from afford_sim.commands._output import nonnegative_int
from afford_sim.commands._output import positive_int as _positive_int
from afford_sim.errors import AffordSimError, InputFileError

if TYPE_CHECKING:
    from afford_sim.descriptors.catalogue import CatalogueEntry

__all__ = ["build_one", "register"]

log = logging.getLogger(__name__)


def register(subparsers: Any) -> None:
    """Add the ``build-descriptors`` subcommand to the CLI's subparsers."""
    p = subparsers.add_parser(
        "build-descriptors",
        help="train the affordance catalogue into the descriptor library",
        description="Train every catalogue entry (or those named with --only) into "
        "DIR/<name>.npz, in parallel. Resumable: finished files whose entry, seed and version "
        "match are skipped; --force rebuilds them.",
    )
    p.add_argument("--only", nargs="+", metavar="NAME", help="entries to build, e.g. Place-bowl")
    p.add_argument(
        "-o",
        "--output",
        metavar="DIR",
        help="library folder (default: the shipped descriptors/library/)",
    )
    p.add_argument(
        "--catalogue", metavar="FILE.toml", help="catalogue file (default: the shipped one)"
    )
    p.add_argument(
        "--jobs",
        type=_positive_int,
        default=os.cpu_count() or 1,
        metavar="N",
        help=f"worker processes (default: the {os.cpu_count() or 1} cores)",
    )
    p.add_argument("--seed", type=nonnegative_int, default=0, help="build seed (default 0)")
    p.add_argument("--runner", choices=("local", "ray"), default="local",
                   help="where entries are built: local processes (--jobs) or Ray")
    p.add_argument("--address", default=None, metavar="ray://HOST:PORT",
                   help="Ray cluster to run on (default: a local Ray)")
    p.add_argument("--force", action="store_true", help="rebuild files that are up to date")
    p.add_argument(
        "--object-points",
        type=_positive_int,
        metavar="N",
        help="override every entry's query sample size (for quick builds)",
    )
    p.add_argument(
        "--scene-points",
        type=_positive_int,
        metavar="N",
        help="override every entry's scene sample size (for quick builds)",
    )
    p.add_argument(
        "--field-subsample",
        type=_positive_int,
        metavar="N",
        help="bisector field rows kept per descriptor (default 8192, the library's)",
    )
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def build_one(
    entry: CatalogueEntry, seed: int, out_dir: str, field_subsample: int
) -> dict[str, Any]:
    """Train one entry and write ``out_dir/<name>.npz`` atomically (runs in a worker).

    Returns a summary dict: ``name``, ``ok``, ``time_s`` and either ``bytes`` and
    ``field_points_full`` or ``error`` (the one-line message of an afford-sim error).
    """
    from afford_sim.descriptors.library_build import train_entry
    from afford_sim.io.project.tensor import write_tensor

    t0 = time.perf_counter()
    path = Path(out_dir) / f"{entry.name}.npz"
    try:
        tensor = train_entry(entry, seed, field_subsample=field_subsample)
        write_tensor(path, tensor)
    except AffordSimError as err:
        return {"name": entry.name, "ok": False, "error": str(err), "time_s": _since(t0)}
    return {
        "name": entry.name,
        "ok": True,
        "time_s": _since(t0),
        "train_time_s": tensor.meta["stats"]["train_time_s"],
        "bytes": path.stat().st_size,
        "field_points_full": tensor.meta["library"]["field_points_full"],
    }


def _since(t0: float) -> float:
    return time.perf_counter() - t0


def _is_current(path: Path, entry: CatalogueEntry, seed: int) -> bool:
    from afford_sim.descriptors.library_build import is_current
    from afford_sim.io.project.tensor import read_tensor

    if not path.is_file():
        return False
    try:
        meta = read_tensor(path).meta
    # read_tensor raises only AffordSimError on a corrupt file; any unreadable file is rebuilt
    except AffordSimError as err:
        log.warning("%s: unreadable, rebuilding (%s)", path, err)
        return False
    return is_current(meta, entry, seed)


def _output_dir(args: argparse.Namespace) -> Path:
    from afford_sim.io.project.catalogue import default_library_dir

    out = Path(args.output) if args.output is not None else default_library_dir()
    if out.exists() and not out.is_dir():
        raise InputFileError(f"{out}: exists and is not a folder; choose another -o", path=str(out))
    if not out.parent.is_dir():
        raise InputFileError(
            f"{out}: its folder {out.parent} does not exist; create it first", path=str(out)
        )
    out.mkdir(exist_ok=True)
    return out


def build_unit(params: Mapping[str, Any], shared: Any, group: Any) -> dict[str, bytes]:
    """Train one entry in a job unit; return ``result.json`` and, when it worked, its ``.npz``.

    The descriptor comes back as bytes (a Ray worker on another machine cannot write the
    driver's library folder); the driver publishes it atomically.
    """
    import json
    import tempfile

    entry = shared["entries"][params["name"]]
    with tempfile.TemporaryDirectory(prefix="afford-sim-build-") as tmp:
        result = build_one(entry, int(params["seed"]), tmp, int(params["field_subsample"]))
        files = {"result.json": json.dumps(result).encode("utf-8")}
        if result["ok"]:
            files["descriptor.npz"] = (Path(tmp) / f"{entry.name}.npz").read_bytes()
    return files


def _run_jobs(
    todo: list[CatalogueEntry], args: argparse.Namespace, out: Path
) -> list[dict[str, Any]]:
    """Build the entries as units of a resumable job (local processes or Ray), then publish."""
    import json
    import shutil

    from tqdm import tqdm

    from afford_sim.descriptors.library_build import library_key
    from afford_sim.jobs import ResultStore, Unit, content_key, make_runner, run_units

    params = {"seed": args.seed, "field_subsample": args.field_subsample}
    units = [Unit(content_key({**library_key(e, args.seed), **params}), e.name,
                  {"name": e.name, **params}) for e in todo]  # fmt: skip
    store = ResultStore(out / _UNITS, "build-descriptors", {"library": str(out)})
    workers = min(args.jobs, len(todo))
    bar = tqdm(total=len(todo), desc="build-descriptors", unit="entry", file=sys.stderr,
               disable=args.quiet, dynamic_ncols=True)  # fmt: skip
    try:
        run_units(units, build_unit, store, runner=make_runner(args.runner, workers, args.address),
                  shared={"entries": {e.name: e for e in todo}}, progress=bar.update)  # fmt: skip
    finally:
        bar.close()
    results = []
    for unit in units:
        result = json.loads(store.read(unit, "result.json"))
        if result["ok"]:
            _publish(out / f"{unit.label}.npz", store.read(unit, "descriptor.npz"))
        else:
            bar.write(f"afford-sim: {unit.label} failed: {result['error']}", file=sys.stderr)
        results.append(result)
    shutil.rmtree(out / _UNITS)  # every result is published (failures are retried next run)
    return results


def _publish(path: Path, data: bytes) -> None:
    from typing import BinaryIO

    from afford_sim.io.atomic import atomic_write

    def write(fh: BinaryIO) -> None:
        fh.write(data)

    atomic_write(path, write)


_UNITS = ".build-units"
"""Resumable per-entry results under the library folder, removed once published."""


def run(args: argparse.Namespace) -> int:
    """Build the library; return the exit code (1 if any entry failed)."""
    from afford_sim.descriptors.catalogue import select_entries
    from afford_sim.descriptors.library_build import FIELD_SUBSAMPLE
    from afford_sim.io.project.catalogue import default_catalogue_path, read_catalogue

    t0 = time.perf_counter()
    if args.field_subsample is None:
        args.field_subsample = FIELD_SUBSAMPLE
    path = args.catalogue if args.catalogue is not None else default_catalogue_path()
    catalogue = read_catalogue(path)
    entries = select_entries(catalogue, args.only)
    overrides = {
        k: v
        for k, v in (("n_object_points", args.object_points), ("n_scene_points", args.scene_points))
        if v is not None
    }
    entries = tuple(dataclasses.replace(e, **overrides) for e in entries)
    out = _output_dir(args)
    todo = [
        e for e in entries if args.force or not _is_current(out / f"{e.name}.npz", e, args.seed)
    ]
    skipped = len(entries) - len(todo)
    if not args.quiet:
        print(
            f"build-descriptors: {len(todo)} to build, {skipped} up to date, into {out} "
            f"(seed {args.seed}, {min(args.jobs, max(1, len(todo)))} jobs)",
            file=sys.stderr,
        )
    results = _run_jobs(todo, args, out) if todo else []
    order = {e.name: i for i, e in enumerate(entries)}
    results.sort(key=lambda r: order[r["name"]])
    for r in results:
        if r["ok"]:
            print(
                f"  {r['name']:<24} {r['time_s']:7.1f} s  {r['bytes'] / 1e6:6.2f} MB  "
                f"({r['field_points_full']:,} field points before slimming)"
            )
        else:
            print(f"  {r['name']:<24} {r['time_s']:7.1f} s  FAILED: {r['error']}")
    failed = [r["name"] for r in results if not r["ok"]]
    built = len(results) - len(failed)
    total = sum(p.stat().st_size for p in out.glob("*.npz"))
    print(
        f"built {built}, skipped {skipped}, failed {len(failed)} in {_since(t0):.1f} s; "
        f"{out} holds {total / 1e6:.1f} MB"
    )
    if failed:
        print(f"afford-sim: error: failed entries: {', '.join(failed)}", file=sys.stderr)
        return 1
    return 0
