"""Output-path checks and argparse option types shared by the CLI commands."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from afford_sim.errors import InputFileError

__all__ = ["check_output_file", "fraction", "non_negative_int", "positive_float", "positive_int"]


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
