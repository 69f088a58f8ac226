"""All-or-nothing file writes.

Every writer in :mod:`afford_sim.io` goes through :func:`atomic_write`: the bytes go to a
temporary file in the destination's folder, which is flushed, synced and then moved over the
destination with :func:`os.replace`. A writer that fails half way leaves no partial file and
never destroys the file that was there before.
"""

from __future__ import annotations

import contextlib
import logging
import os
import secrets
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path
from typing import BinaryIO

from afford_sim.errors import InputFileError
from afford_sim.io._files import PathLike

__all__ = ["atomic_open", "atomic_write", "atomic_write_all"]

log = logging.getLogger(__name__)

_MAX_NAME_TRIES = 100
"""How many random temporary names to try before giving up (collisions are astronomically rare)."""


def _create_temp(target: Path) -> tuple[int, Path]:
    # O_EXCL guards against clobbering; mode 0o666 lets the process umask decide permissions,
    # as a plain open() would (tempfile.mkstemp would force 0o600).
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_BINARY", 0)
    for _ in range(_MAX_NAME_TRIES):
        tmp = target.with_name(f".{target.name}.{secrets.token_hex(6)}.tmp")
        try:
            return os.open(tmp, flags, 0o666), tmp
        except FileExistsError:
            continue
    raise InputFileError(
        f"{target}: could not create a temporary file beside it after {_MAX_NAME_TRIES} tries; "
        "remove stale '.*.tmp' files from the folder",
        path=str(target),
    )


@contextlib.contextmanager
def atomic_open(path: PathLike) -> Iterator[BinaryIO]:
    """Open a binary file for writing that appears at ``path`` only when the block succeeds.

    Parameters
    ----------
    path : str or os.PathLike
        Destination file. Its folder must exist.

    Yields
    ------
    handle : BinaryIO
        Handle of the temporary file; write bytes to it.

    Raises
    ------
    InputFileError
        If the destination folder does not exist or is not writable.

    Notes
    -----
    If the block raises, the temporary file is removed and the exception propagates; an existing
    file at ``path`` is left untouched.
    """
    target = Path(path)
    folder = target.parent
    if not folder.is_dir():
        raise InputFileError(
            f"{target}: cannot write, the folder {folder.absolute()} does not exist; create it "
            "first (Path.mkdir(parents=True))",
            path=str(target),
        )
    try:
        fd, tmp = _create_temp(target)
    except PermissionError as err:
        raise InputFileError(
            f"{target}: cannot write into {folder.absolute()} (permission denied); choose a "
            "writable folder",
            path=str(target),
        ) from err
    try:
        with os.fdopen(fd, "wb") as handle:
            yield handle
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
    log.debug("wrote %s", target)


def atomic_write(path: PathLike, write_fn: Callable[[BinaryIO], None]) -> None:
    """Write a file atomically with a callback.

    Parameters
    ----------
    path : str or os.PathLike
        Destination file. Its folder must exist.
    write_fn : callable
        Called once with a binary handle; writes the whole file content to it.

    Raises
    ------
    InputFileError
        If the destination folder does not exist or is not writable.

    Notes
    -----
    Any exception from ``write_fn`` propagates after the temporary file is removed; the
    destination is then either absent or still holds its previous content.
    """
    with atomic_open(path) as handle:
        write_fn(handle)


def atomic_write_all(contents: Mapping[Path, bytes]) -> None:
    """Write a set of files that belong together: all contents first, then every rename.

    Each file is written to a temporary file beside it, flushed and synced; only when all of
    them are on disk are they moved into place, in the order given (put the file that vouches
    for the others last, e.g. a manifest with their hashes). A failure before the renames
    leaves every old file as it was; only a kill during the renames themselves (microseconds)
    can leave a mix, which a manifest written last lets a reader detect.

    Parameters
    ----------
    contents : mapping of pathlib.Path to bytes
        Destination file and its bytes. Their folders must exist.

    Raises
    ------
    InputFileError
        If a destination folder does not exist or is not writable.
    """
    temps: list[tuple[Path, Path]] = []
    try:
        for target, data in contents.items():
            target = Path(target)
            if not target.parent.is_dir():
                raise InputFileError(
                    f"{target}: cannot write, the folder {target.parent.absolute()} does not "
                    "exist; create it first (Path.mkdir(parents=True))",
                    path=str(target),
                )
            fd, tmp = _create_temp(target)
            temps.append((tmp, target))
            with os.fdopen(fd, "wb") as handle:
                handle.write(data)
                handle.flush()
                os.fsync(handle.fileno())
        for tmp, target in temps:
            os.replace(tmp, target)
    except BaseException:
        for tmp, _ in temps:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(tmp)
        raise
