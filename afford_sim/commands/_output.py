"""Output-path checks and argparse option types shared by the CLI commands."""

from __future__ import annotations

import argparse
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from afford_sim.errors import InputFileError

__all__ = [
    "add_allow_huge_option",
    "add_scene_options",
    "check_output_file",
    "fraction",
    "non_negative_int",
    "positive_float",
    "positive_int",
    "scene_options",
]


def check_output_file(path: str, suffix: str, force: bool) -> Path:
    """Return ``path`` after checking it can take a new output file.

    Parameters
    ----------
    path : str
        Output file named on the command line.
    suffix : str
        Required extension, e.g. ``".npz"``.
    force : bool
        Allow replacing an existing file.

    Returns
    -------
    path : pathlib.Path
        The same path.

    Raises
    ------
    InputFileError
        A wrong extension, a folder, a missing parent folder, or an existing file without
        ``force``.
    """
    p = Path(path)
    if p.suffix.lower() != suffix:
        raise InputFileError(f"{p}: output must end in {suffix}", path=str(p))
    if p.is_dir():
        raise InputFileError(f"{p}: is a folder; give a file name ending in {suffix}", path=str(p))
    if not p.parent.is_dir():
        raise InputFileError(f"{p}: folder {p.parent} does not exist; create it first", path=str(p))
    if p.exists() and not force:
        raise InputFileError(
            f"{p}: exists; pass --force to overwrite it or choose another name", path=str(p)
        )
    return p


def non_negative_int(text: str) -> int:
    """Parse a non-negative integer option (argparse ``type``)."""
    try:
        value = int(text)
    except ValueError as err:
        raise argparse.ArgumentTypeError(
            f"expected a non-negative integer, found {text!r}"
        ) from err
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected a non-negative integer, found {value}")
    return value


def positive_float(text: str) -> float:
    """Parse a positive finite number option (argparse ``type``)."""
    try:
        value = float(text)
    except ValueError as err:
        raise argparse.ArgumentTypeError(f"expected a positive number, found {text!r}") from err
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"expected a positive number, found {value}")
    return value


def device_choice(text: str) -> str:
    """Parse ``--device`` (argparse ``type``): ``cpu``, ``cuda`` or ``cuda:N``."""
    from afford_sim.gpu import is_device  # no torch import: that waits for a GPU run

    if is_device(text):
        return text
    raise argparse.ArgumentTypeError(f"expected cpu, cuda or cuda:N, found {text!r}")


def nonnegative_int(text: str) -> int:
    """Parse an integer option >= 0 (argparse ``type``): seeds, thread counts (0: per core)."""
    try:
        value = int(text)
    except ValueError as err:
        raise argparse.ArgumentTypeError(f"expected an integer >= 0, found {text!r}") from err
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected an integer >= 0, found {value}")
    return value


def positive_int(text: str) -> int:
    """Parse a positive integer option (argparse ``type``)."""
    try:
        value = int(text)
    except ValueError as err:
        raise argparse.ArgumentTypeError(f"expected a positive integer, found {text!r}") from err
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, found {value}")
    return value


def fraction(text: str) -> float:
    """Parse a fraction in (0, 1] (argparse ``type``)."""
    try:
        value = float(text)
    except ValueError as err:
        raise argparse.ArgumentTypeError(f"expected a number in (0, 1], found {text!r}") from err
    if not 0.0 < value <= 1.0:
        raise argparse.ArgumentTypeError(f"expected a fraction in (0, 1], found {value}")
    return value


def add_allow_huge_option(parser: Any) -> None:
    """Add ``--allow-huge`` (``args.allow_huge``) to a subcommand that reads geometry files.

    Pass ``allow_huge=args.allow_huge`` to :func:`afford_sim.io.read_geometry` or
    :func:`afford_sim.io.load_points`: without it they refuse coordinates beyond 1e6 m.
    """
    parser.add_argument("--allow-huge", action="store_true",
                        help="accept coordinates beyond 1e6 m in input files (refused by "
                        "default as corrupt or in the wrong units)")  # fmt: skip


def add_scene_options(parser: Any) -> None:
    """Add the options of a user's scene file: ``--up``, ``--voxel`` and ``--allow-huge``.

    :func:`scene_options` turns the parsed values into the ``SceneOptions`` of
    :func:`afford_sim.io.scene_frame.read_scene`.
    """
    from afford_sim.io.scene_frame import DEFAULT_VOXEL_M

    parser.add_argument("--up", nargs="+", default=None, metavar="X Y Z|auto",
                        help="the scene's up in file coordinates (e.g. 0 -1 0 for a camera-frame "
                        "capture), or 'auto': from the dominant supporting plane, with the "
                        "camera's -y as the prior; default: the file is z-up. Detections are "
                        "reported in the file's frame")  # fmt: skip
    parser.add_argument("--voxel", type=float, default=DEFAULT_VOXEL_M, metavar="M",
                        help="thin point clouds denser than this to one point per voxel, m "
                        f"(default {DEFAULT_VOXEL_M}; 0 keeps every point)")  # fmt: skip
    add_allow_huge_option(parser)


def scene_options(args: Any) -> Any:
    """Return the :class:`~afford_sim.io.scene_frame.SceneOptions` of :func:`add_scene_options`."""
    from afford_sim.io.scene_frame import SceneOptions, parse_up

    return SceneOptions(
        up=parse_up(args.up), voxel_m=args.voxel or None, allow_huge=args.allow_huge
    )


def add_rerun_options(parser: Any) -> None:
    """Add ``--rrd PATH`` and ``--spawn`` (rerun recording of the run) to a subcommand parser."""
    parser.add_argument("--rrd", default=None, metavar="PATH",
                        help="save a rerun recording of the run (open it with `rerun PATH`)")
    parser.add_argument("--spawn", action="store_true",
                        help="stream the run to a rerun viewer (needs a display)")


def log_run_to_rerun(
    args: Any,
    application_id: str,
    *,
    scene_points: Any,
    test_points: Any,
    detections: Sequence[Any],
    verdicts: Any = None,
    trajectories: Any = None,
) -> None:
    """Log a detection (and validation) run when ``--rrd`` or ``--spawn`` asked for it.

    Object meshes are the library objects named by the detections (others get their pose only).
    The recording file appears only when everything is logged (written atomically).
    """
    if getattr(args, "rrd", None) is None and not getattr(args, "spawn", False):
        return
    from afford_sim.scenes import build_object, object_names
    from afford_sim.viz import close_recording, log_detection_run, recording_from_args

    known = set(object_names())
    names = {getattr(d, "object_name", None) or d.get("object") for d in detections}
    meshes = {n: build_object(n) for n in names if n in known}
    rec = recording_from_args(args, application_id)
    try:
        log_detection_run(
            rec, scene_points=scene_points, test_points=test_points, detections=detections,
            meshes=meshes, verdicts=verdicts, trajectories=trajectories,
        )  # fmt: skip
    except BaseException:
        if rec is not None:
            close_recording(rec, discard=True)
        raise
    if rec is not None:
        close_recording(rec)
