"""The result folder of a job: one complete folder per unit, or none.

Layout of ``root``::

    manifest.json           job name, meta (the job's parameters), units: key -> label, status
    units/<key>/            one folder per finished unit: the work function's files ...
    units/<key>/.done.json  ... and, written last, every file's sha256 and size
    units/.tmp-<key>-<hex>/ a unit being written (removed by clean_partial when stale)

A unit folder is built under a temporary name and moved into place with :func:`os.replace`, so a
kill at any moment leaves either the whole folder or none. :meth:`ResultStore.done` checks the
files against ``.done.json``; a folder that does not match is removed, so the unit is redone.
The unit folders are the truth; the manifest is a summary for people and tools, rewritten
atomically (at most every ``manifest_interval_s`` seconds while a job runs, and at the end).
One driver at a time may use a root.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import secrets
import shutil
import time
from collections.abc import Collection, Iterable, Mapping
from pathlib import Path
from typing import Any

from afford_sim.errors import ConfigError, FileFormatError, InputFileError
from afford_sim.io.atomic import atomic_open
from afford_sim.jobs.units import Unit, canonical_json

__all__ = ["DONE_NAME", "MANIFEST_NAME", "ResultStore"]

log = logging.getLogger(__name__)

MANIFEST_NAME = "manifest.json"
"""The job's manifest, in the root."""
DONE_NAME = ".done.json"
"""The completion record of a unit folder, written last."""
_TMP_PREFIX = ".tmp-"


def _sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with path.open("rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def _fsync_dir(folder: Path) -> None:
    fd = os.open(folder, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _check_name(unit: Unit, name: object) -> str:
    if not isinstance(name, str) or not name or name.startswith(".") or "/" in name or "\\" in name:
        raise ConfigError(
            f"unit {unit.label!r}: result file names must be plain names not starting with '.' "
            f"(e.g. 'detections.json'); got {name!r}. Rename it in the work function"
        )
    return name


class ResultStore:
    """The result folder of one job.

    Parameters
    ----------
    root : pathlib.Path
        Folder of the job's results; created if missing.
    job : str
        Name of the job (e.g. ``"batch-detect"``).
    meta : mapping of str to Any
        JSON-able parameters of the whole job. A root made with other ``job`` or ``meta`` is
        refused, so that results of different parameters never mix.
    manifest_interval_s : float
        Least time between two manifest rewrites while units arrive, seconds.

    Raises
    ------
    InputFileError
        If ``root`` holds another job's manifest, or files but no manifest.
    FileFormatError
        If the manifest cannot be parsed.
    ConfigError
        If ``meta`` is not JSON-able.
    """

    def __init__(
        self,
        root: Path,
        job: str,
        meta: Mapping[str, Any],
        *,
        manifest_interval_s: float = 1.0,
    ) -> None:
        self.root = Path(root)
        self.job = job
        self.meta: dict[str, Any] = json.loads(canonical_json(dict(meta), name="job meta"))
        self.manifest_interval_s = manifest_interval_s
        self._units: dict[str, dict[str, str]] = {}
        self._last_manifest = 0.0
        self._dirty = False
        self._open()
        self.units_dir.mkdir(parents=True, exist_ok=True)

    @property
    def units_dir(self) -> Path:
        """Folder holding one folder per finished unit."""
        return self.root / "units"

    @property
    def manifest_path(self) -> Path:
        """The manifest file."""
        return self.root / MANIFEST_NAME

    def _open(self) -> None:
        path = self.manifest_path
        if path.is_file():
            self._check_manifest(self._read_manifest())
            return
        if self.root.is_dir() and any(self.root.iterdir()):
            raise InputFileError(
                f"{self.root}: expected an empty folder or a job folder with {MANIFEST_NAME}; "
                "found other files. Choose another output folder (--out)",
                path=str(self.root),
            )
        self.root.mkdir(parents=True, exist_ok=True)
        self._write_manifest()

    def _read_manifest(self) -> dict[str, Any]:
        path = self.manifest_path
        try:
            manifest = json.loads(path.read_text(encoding="utf-8"))
            if not isinstance(manifest, dict) or "job" not in manifest:
                raise ValueError("no 'job' field")
        except (ValueError, UnicodeDecodeError) as err:
            raise FileFormatError(
                f"{path}: expected a job manifest (JSON with job, meta, units); it cannot be "
                f"read ({err}). Choose another output folder (--out) or delete this one",
                path=str(path),
            ) from err
        return manifest

    def _check_manifest(self, manifest: dict[str, Any]) -> None:
        old_job, old_meta = manifest.get("job"), manifest.get("meta", {})
        if old_job != self.job or old_meta != self.meta:
            changed = sorted(
                k
                for k in set(old_meta) | set(self.meta)
                if old_meta.get(k, "<absent>") != self.meta.get(k, "<absent>")
            )
            raise InputFileError(
                f"{self.root}: holds results of job {old_job!r} with other parameters "
                f"(differing: {', '.join(changed) or 'job name'}); this run is job {self.job!r} "
                f"with {canonical_json(self.meta)}. Choose another output folder (--out), or "
                "pass the same parameters as before to resume",
                path=str(self.root),
            )
        units = manifest.get("units", {})
        self._units = {k: dict(v) for k, v in units.items()} if isinstance(units, dict) else {}

    def _write_manifest(self) -> None:
        manifest = {"job": self.job, "meta": self.meta, "units": self._units}
        text = json.dumps(manifest, indent=1, sort_keys=True) + "\n"
        with atomic_open(self.manifest_path) as handle:
            handle.write(text.encode("utf-8"))
        self._last_manifest = time.monotonic()
        self._dirty = False

    def flush(self) -> None:
        """Write the manifest now if it changed since it was last written."""
        if self._dirty:
            self._write_manifest()

    def register(self, units: Iterable[Unit], pending: Collection[str] | None = None) -> None:
        """List units in the manifest as ``pending`` or ``done``.

        Parameters
        ----------
        units : iterable of Unit
            Units of the job; the manifest keeps entries of earlier runs too.
        pending : collection of str or None
            Keys known not to be done (as :meth:`done` found them); ``None`` checks each folder.
        """
        for unit in units:
            if pending is None:
                is_done = self.done(unit, remove_bad=False)
            else:
                is_done = unit.key not in pending
            self._units[unit.key] = {
                "label": unit.label,
                "status": "done" if is_done else "pending",
            }
        self._write_manifest()

    def path(self, unit: Unit, name: str) -> Path:
        """Path of one result file of a unit.

        Parameters
        ----------
        unit : Unit
            The unit.
        name : str
            File name as the work function returned it.

        Returns
        -------
        path : pathlib.Path
            ``root/units/<key>/<name>`` (it exists only once the unit is done).
        """
        return self.units_dir / unit.key / name

    def read(self, unit: Unit, name: str) -> bytes:
        """Read one result file of a finished unit.

        Parameters
        ----------
        unit : Unit
            The unit.
        name : str
            File name as the work function returned it.

        Returns
        -------
        data : bytes
            The file's bytes.

        Raises
        ------
        InputFileError
            If the unit has no such file (not done yet, or the work function made no file of
            that name).
        """
        path = self.path(unit, name)
        if not path.is_file():
            raise InputFileError(
                f"{path}: expected result {name!r} of unit {unit.label!r}; the file is not there. "
                "Run the job (run_units) until the unit is done, or check the file name",
                path=str(path),
            )
        return path.read_bytes()

    def done(self, unit: Unit, *, remove_bad: bool = True) -> bool:
        """Whether a unit's folder is complete and intact.

        Parameters
        ----------
        unit : Unit
            The unit.
        remove_bad : bool
            Remove a folder that fails the check (missing ``.done.json``, a file missing, of
            another size or hash), so that the unit is redone.

        Returns
        -------
        done : bool
            True when every file listed in ``.done.json`` is there with its size and sha256.
        """
        folder = self.units_dir / unit.key
        if not folder.is_dir():
            return False
        problem = self._check_folder(folder)
        if problem is None:
            return True
        log.warning("unit %s (%s): %s; it will be redone", unit.label, folder, problem)
        if remove_bad:
            shutil.rmtree(folder, ignore_errors=True)
        return False

    @staticmethod
    def _check_folder(folder: Path) -> str | None:
        try:
            record = json.loads((folder / DONE_NAME).read_text(encoding="utf-8"))
            files = record["files"]
        except FileNotFoundError:
            return f"no {DONE_NAME} (incomplete folder)"
        except (ValueError, KeyError, TypeError, UnicodeDecodeError) as err:
            return f"unreadable {DONE_NAME} ({err})"
        for name, entry in files.items():
            path = folder / name
            if not path.is_file():
                return f"file {name} is missing"
            if path.stat().st_size != entry["size"]:
                return f"file {name} has {path.stat().st_size} bytes, expected {entry['size']}"
            if _sha256(path) != entry["sha256"]:
                return f"file {name} does not match its sha256 (altered or corrupt)"
        return None

    def write(self, unit: Unit, files: Mapping[str, bytes]) -> None:
        """Store a unit's result files, all or nothing.

        Parameters
        ----------
        unit : Unit
            The unit.
        files : mapping of str to bytes
            File name to content, as the work function returned them.

        Raises
        ------
        ConfigError
            If a name is not a plain file name or a content is not bytes.
        """
        checked = {_check_name(unit, name): _check_bytes(unit, name, data)
                   for name, data in files.items()}  # fmt: skip
        tmp = self.units_dir / f"{_TMP_PREFIX}{unit.key}-{secrets.token_hex(4)}"
        tmp.mkdir(parents=True)
        try:
            self._fill(tmp, checked)
            final = self.units_dir / unit.key
            if final.exists():
                shutil.rmtree(final)
            os.replace(tmp, final)
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise
        _fsync_dir(self.units_dir)
        self._units[unit.key] = {"label": unit.label, "status": "done"}
        self._dirty = True
        if time.monotonic() - self._last_manifest >= self.manifest_interval_s:
            self._write_manifest()

    @staticmethod
    def _fill(tmp: Path, files: Mapping[str, bytes]) -> None:
        record: dict[str, dict[str, Any]] = {}
        for name, data in files.items():
            with (tmp / name).open("wb") as handle:
                handle.write(data)
                handle.flush()
                os.fsync(handle.fileno())
            record[name] = {"sha256": hashlib.sha256(data).hexdigest(), "size": len(data)}
        text = json.dumps({"files": record}, indent=1, sort_keys=True)
        with (tmp / DONE_NAME).open("wb") as handle:
            handle.write(text.encode("utf-8"))
            handle.flush()
            os.fsync(handle.fileno())
        _fsync_dir(tmp)

    def clean_partial(self) -> int:
        """Remove the temporary folders of units whose writing was cut off.

        Returns
        -------
        n_removed : int
            How many ``units/.tmp-*`` folders were removed.
        """
        stale = [p for p in self.units_dir.glob(f"{_TMP_PREFIX}*") if p.is_dir()]
        for folder in stale:
            shutil.rmtree(folder, ignore_errors=True)
        if stale:
            log.info("removed %d partial unit folders from %s", len(stale), self.units_dir)
        return len(stale)


def _check_bytes(unit: Unit, name: str, data: object) -> bytes:
    if not isinstance(data, (bytes, bytearray, memoryview)):
        raise ConfigError(
            f"unit {unit.label!r}: result {name!r} must be bytes (e.g. json.dumps(...).encode() "
            f"or an npz written to io.BytesIO); got {type(data).__name__}. Fix the work function"
        )
    return bytes(data)
