"""Opening and closing recordings: an explicit ``rr.RecordingStream``, never the global one.

A recording saved to ``rrd_path`` is written to a hidden temporary file beside it
(``.<name>.<random>.tmp``) and moved over ``rrd_path`` by :func:`close_recording`, so the
``.rrd`` appears only once it is complete (as every file afford_sim writes, see
:mod:`afford_sim.io.atomic`). Use the :func:`recording` context manager, or call
:func:`close_recording` yourself; a recording that is never closed leaves only its temporary
file.

``--spawn`` starts the native viewer (``rerun``), which needs a display; on a headless machine
save with ``--rrd`` and open the file elsewhere (``rerun demo.rrd``).
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import os
import secrets
import threading
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from afford_sim.errors import ConfigError, InputFileError
from afford_sim.viz._rerun import rr
from afford_sim.viz.blueprint import WORLD, default_blueprint

__all__ = [
    "DEFAULT_APPLICATION_ID",
    "DEFAULT_VIEWER_PORT",
    "add_rerun_arguments",
    "close_recording",
    "open_recording",
    "recording",
    "recording_from_args",
]

log = logging.getLogger(__name__)

DEFAULT_APPLICATION_ID = "afford-sim"
"""Application id of afford-sim recordings (the viewer keeps one layout per application id)."""
DEFAULT_VIEWER_PORT = 9876
"""gRPC port of a spawned viewer (rerun's default)."""
_CLOSE_FLUSH_TIMEOUT_S = 30.0
"""How long :func:`close_recording` waits for queued data to reach the sinks, seconds."""


@dataclass(frozen=True)
class _Pending:
    """Where an open recording writes, and where its file goes on close."""

    recording: rr.RecordingStream
    temp_path: Path | None
    rrd_path: Path | None


_OPEN: dict[int, _Pending] = {}
"""Open recordings by ``id(recording)``; the entry keeps the stream alive until it is closed."""
_OPEN_LOCK = threading.Lock()


def _temp_beside(target: Path) -> Path:
    """Return a fresh hidden temporary name in the folder of ``target`` (no existing file)."""
    for _ in range(100):
        tmp = target.with_name(f".{target.name}.{secrets.token_hex(6)}.tmp")
        if not tmp.exists():
            return tmp
    raise InputFileError(
        f"{target}: could not find a free temporary name beside it; remove stale '.*.tmp' files "
        "from the folder",
        path=str(target),
    )


def _checked_target(rrd_path: str | os.PathLike[str]) -> Path:
    target = Path(rrd_path)
    if target.is_dir():
        raise InputFileError(
            f"{target}: expected a file name for the recording, found a folder; pass e.g. "
            f"{target / 'run.rrd'}",
            path=str(target),
        )
    if not target.parent.is_dir():
        raise InputFileError(
            f"{target}: cannot save the recording, the folder {target.parent.absolute()} does not "
            "exist; create it first",
            path=str(target),
        )
    return target


def open_recording(
    application_id: str = DEFAULT_APPLICATION_ID,
    *,
    rrd_path: str | os.PathLike[str] | None = None,
    spawn: bool = False,
    recording_id: str | None = None,
    port: int = DEFAULT_VIEWER_PORT,
) -> rr.RecordingStream:
    """Open a recording that saves to an ``.rrd`` file and/or streams to a spawned viewer.

    The recording is never made the global (default) recording, so two recordings never mix.
    It starts with ``ViewCoordinates.RIGHT_HAND_Z_UP`` logged statically on ``world`` and the
    :func:`~afford_sim.viz.blueprint.default_blueprint` sent as the active and default layout.

    Parameters
    ----------
    application_id : str
        Rerun application id; the viewer keeps one layout per id.
    rrd_path : str or os.PathLike, optional
        File to save to. It appears only when :func:`close_recording` runs (atomic); an
        existing file there is then replaced.
    spawn : bool
        Start a native viewer (needs a display) and stream to it.
    recording_id : str, optional
        Recording id; recordings with the same id merge in the viewer. Random if omitted.
    port : int
        gRPC port of the spawned viewer.

    Returns
    -------
    recording : rerun.RecordingStream
        The open recording; finish it with :func:`close_recording`.

    Raises
    ------
    ConfigError
        Neither ``rrd_path`` nor ``spawn`` was given.
    InputFileError
        ``rrd_path`` is a folder or its folder does not exist.
    """
    if rrd_path is None and not spawn:
        raise ConfigError(
            "open_recording: expected somewhere to record to, found neither rrd_path nor "
            "spawn=True; pass rrd_path='run.rrd' and/or spawn=True (CLI: --rrd PATH or --spawn)"
        )
    target = None if rrd_path is None else _checked_target(rrd_path)
    temp = None if target is None else _temp_beside(target)
    rec = rr.RecordingStream(application_id, recording_id=recording_id)
    sinks: list[rr.FileSink | rr.GrpcSink] = []
    try:
        if spawn:
            rec.spawn(port=port, connect=False)
            sinks.append(rr.GrpcSink(f"rerun+http://127.0.0.1:{port}/proxy"))
        if temp is not None:
            sinks.append(rr.FileSink(str(temp)))
        rec.set_sinks(*sinks)
        rec.send_blueprint(default_blueprint(), make_active=True, make_default=True)
        rec.log(WORLD, rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    except BaseException:
        with contextlib.suppress(Exception):
            rec.disconnect()
        if temp is not None:
            with contextlib.suppress(FileNotFoundError):
                temp.unlink()
        raise
    with _OPEN_LOCK:
        _OPEN[id(rec)] = _Pending(rec, temp, target)
    log.debug("opened recording %s -> %s (spawn=%s)", rec.get_recording_id(), target, spawn)
    return rec


def close_recording(recording: rr.RecordingStream, *, discard: bool = False) -> Path | None:
    """Flush and finish a recording from :func:`open_recording`; move its file into place.

    Parameters
    ----------
    recording : rerun.RecordingStream
        A recording returned by :func:`open_recording`.
    discard : bool
        Remove the temporary file instead of moving it to ``rrd_path`` (after an error, so no
        partial recording is left).

    Returns
    -------
    rrd_path : pathlib.Path or None
        The saved file, or None when nothing was saved (viewer only, or ``discard``).

    Raises
    ------
    ConfigError
        ``recording`` was not opened by :func:`open_recording` or is already closed.
    """
    with _OPEN_LOCK:
        pending = _OPEN.pop(id(recording), None)
    if pending is None or pending.recording is not recording:
        raise ConfigError(
            "close_recording: expected a recording opened by open_recording() and not yet "
            "closed, found one that is unknown or already closed; close each recording once"
        )
    try:
        recording.flush(timeout_sec=_CLOSE_FLUSH_TIMEOUT_S)
    except RuntimeError as err:  # a viewer that went away must not lose the file
        log.warning("rerun: could not flush every sink (%s); the file is kept", err)
    recording.disconnect()
    if pending.temp_path is None or pending.rrd_path is None:
        return None
    if discard:
        with contextlib.suppress(FileNotFoundError):
            pending.temp_path.unlink()
        return None
    os.replace(pending.temp_path, pending.rrd_path)
    log.info("saved rerun recording %s", pending.rrd_path)
    return pending.rrd_path


@contextlib.contextmanager
def recording(
    application_id: str = DEFAULT_APPLICATION_ID,
    *,
    rrd_path: str | os.PathLike[str] | None = None,
    spawn: bool = False,
    recording_id: str | None = None,
) -> Iterator[rr.RecordingStream]:
    """Open a recording for a ``with`` block; closed on exit, discarded if the block raises.

    Parameters
    ----------
    application_id, rrd_path, spawn, recording_id
        As for :func:`open_recording`.

    Yields
    ------
    recording : rerun.RecordingStream
        The open recording.
    """
    rec = open_recording(
        application_id, rrd_path=rrd_path, spawn=spawn, recording_id=recording_id
    )
    try:
        yield rec
    except BaseException:
        close_recording(rec, discard=True)
        raise
    close_recording(rec)


def add_rerun_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``--rrd PATH`` and ``--spawn`` to a command's parser.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        Parser of a command that can log to rerun.
    """
    group = parser.add_argument_group("rerun recording")
    group.add_argument(
        "--rrd",
        metavar="PATH",
        default=None,
        help="save a rerun recording of the run to PATH (open it with `rerun PATH`)",
    )
    group.add_argument(
        "--spawn",
        action="store_true",
        help="open the rerun viewer and stream the run to it (needs a display)",
    )


def recording_from_args(
    args: argparse.Namespace, application_id: str = DEFAULT_APPLICATION_ID
) -> rr.RecordingStream | None:
    """Open the recording that ``--rrd`` / ``--spawn`` ask for.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed arguments of a parser given to :func:`add_rerun_arguments`.
    application_id : str
        Rerun application id.

    Returns
    -------
    recording : rerun.RecordingStream or None
        An open recording (close it with :func:`close_recording`), or None when neither flag
        was given.
    """
    rrd = getattr(args, "rrd", None)
    spawn = bool(getattr(args, "spawn", False))
    if rrd is None and not spawn:
        return None
    return open_recording(application_id, rrd_path=rrd, spawn=spawn)
