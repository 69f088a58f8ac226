"""Reading the affordance catalogue file (TOML) and locating the checkout's data folder.

The catalogue lives in the top-level ``descriptors/`` folder of a checkout
(``descriptors/catalogue.toml``), beside the built library ``descriptors/library/``. That folder
is data, not part of the ``afford_sim`` package, so it is found relative to the package:
``Path(afford_sim.__file__).parents[1] / "descriptors"``. This works from a checkout installed
in editable mode (``pip install -e .``, as the README does); elsewhere pass the paths explicitly
(``--catalogue``, ``-o``).
"""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

from afford_sim.descriptors.catalogue import Catalogue, PlacementTolerance, parse_catalogue
from afford_sim.errors import ConfigError, FileFormatError, InputFileError
from afford_sim.io._files import PathLike, require_file

__all__ = ["data_dir", "default_catalogue_path", "default_library_dir", "read_catalogue"]

_LINE = re.compile(r"at line (\d+), column (\d+)")


def data_dir() -> Path:
    """Return the checkout's top-level ``descriptors/`` folder (absent outside a checkout)."""
    import afford_sim

    return Path(afford_sim.__file__).resolve().parents[1] / "descriptors"


def default_catalogue_path() -> Path:
    """Return ``descriptors/catalogue.toml`` of the checkout ``afford_sim`` was imported from.

    Returns
    -------
    path : pathlib.Path
        The catalogue file.

    Raises
    ------
    InputFileError
        If the file is not there (a non-editable install): pass the catalogue's path instead.
    """
    path = data_dir() / "catalogue.toml"
    if not path.is_file():
        raise InputFileError(
            f"{path}: the affordance catalogue is not there; it ships in the checkout's "
            "descriptors/ folder, so install afford-sim from a checkout with `pip install -e .` "
            "or pass the file with --catalogue",
            path=str(path),
        )
    return path


def default_library_dir() -> Path:
    """Return ``descriptors/library/`` of the checkout (the build creates it if missing)."""
    return data_dir() / "library"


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
        Not UTF-8 or not valid TOML; the message names the file and the line.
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
    try:
        return parse_catalogue(doc, check_placements=check_placements, tolerance=tolerance)
    except ConfigError as err:
        raise ConfigError(f"{p}: {err}") from err
