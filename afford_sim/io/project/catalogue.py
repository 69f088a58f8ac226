"""Reading the affordance catalogue file (TOML) and locating the shipped catalogue and library.

The catalogue (``descriptors/catalogue.toml``) and the built library (``descriptors/library/``)
are the checkout's top-level ``descriptors/`` folder, installed as package data; they are found
by :mod:`afford_sim.resources` (``AFFORD_SIM_DATA`` overrides them).
"""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

from afford_sim import resources
from afford_sim.descriptors.catalogue import Catalogue, parse_catalogue
from afford_sim.descriptors.catalogue_placement import PlacementTolerance
from afford_sim.errors import ConfigError, FileFormatError
from afford_sim.io._files import PathLike, require_file

__all__ = ["data_dir", "default_catalogue_path", "default_library_dir", "read_catalogue"]

_LINE = re.compile(r"at line (\d+), column (\d+)")


def data_dir() -> Path:
    """Return the shipped ``descriptors/`` folder (see :func:`afford_sim.resources.data_folder`)."""
    return resources.data_folder("descriptors")


def default_catalogue_path() -> Path:
    """Return the shipped ``descriptors/catalogue.toml``.

    Returns
    -------
    path : pathlib.Path
        The catalogue file.

    Raises
    ------
    InputFileError
        If the file is not there: pass the catalogue's path instead.
    """
    return resources.catalogue_path()


def default_library_dir() -> Path:
    """Return the shipped ``descriptors/library/`` (the build creates it if missing)."""
    return resources.library_dir()


def read_catalogue(
    path: PathLike,
    *,
    check_placements: bool = True,
    tolerance: PlacementTolerance | None = None,
) -> Catalogue:
    """Read and validate a catalogue file.

    Parameters
    ----------
    path : str or os.PathLike
        A TOML file (see :mod:`afford_sim.descriptors.catalogue` for the schema).
    check_placements : bool
        Reject placements that interpenetrate their scene object (builds every mesh once).
    tolerance : PlacementTolerance, optional
        Allowed interpenetration.

    Returns
    -------
    catalogue : Catalogue
        The validated entries.

    Raises
    ------
    InputFileError
        Missing file.
    FileFormatError
        Not UTF-8 or not valid TOML (including nesting too deep to parse and integers of over
        4300 digits); the message names the file and the line.
    ConfigError
        An invalid entry; the message names the file, the entry and the field.
    """
    p = require_file(path)
    try:
        doc = tomllib.loads(p.read_text(encoding="utf-8"))
    except UnicodeDecodeError as err:
        raise FileFormatError(
            f"{p}: not UTF-8 text ({err}); save it as UTF-8", path=str(p)
        ) from err
    except tomllib.TOMLDecodeError as err:
        m = _LINE.search(str(err))
        where = f"line {m.group(1)}, column {m.group(2)}" if m else "unknown line"
        reason = _LINE.sub("", str(err)).strip(" ()")
        raise FileFormatError(
            f"{p}:{m.group(1) if m else '?'}: invalid TOML at {where}: {reason}; fix the syntax "
            "there (strings in double quotes, one key = value per line)",
            path=str(p),
        ) from err
    except RecursionError as err:
        raise FileFormatError(
            f"{p}: expected a catalogue of flat tables, found arrays or tables nested too deeply "
            "to parse (thousands of levels); the file is corrupt: entries hold only numbers, "
            "strings and one-level tables such as placement",
            path=str(p),
        ) from err
    except ValueError as err:  # an integer beyond CPython's 4300-digit limit
        raise FileFormatError(
            f"{p}: expected TOML with ordinary numbers, found one the parser refuses ({err}); "
            "fix the number (counts are integers, lengths metres)",
            path=str(p),
        ) from err
    try:
        return parse_catalogue(doc, check_placements=check_placements, tolerance=tolerance)
    except ConfigError as err:
        raise ConfigError(f"{p}: {err}") from err
