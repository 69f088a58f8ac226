"""The one lookup of the data afford_sim ships (default kitchen, catalogue, library) and of caches.

The data lives in the checkout's top-level folders (house style: code in ``afford_sim/X/``, its
data in ``X/``): ``descriptors/`` (the affordance catalogue and the built library) and ``envs/``
(the default kitchen and its collision cache). ``pyproject.toml`` maps them into the package as
``afford_sim._data.descriptors`` and ``afford_sim._data.envs`` (``package-dir``), so a wheel
(``pip install .``) carries them as package data and an editable install (``pip install -e .``)
finds them in the checkout, both through :mod:`importlib.resources`; nothing here looks for the
checkout by walking up from ``__file__``.

Two environment variables override the defaults (besides ``MUJOCO_GL``, the only ones the
library reads, documented in the README):

``AFFORD_SIM_DATA``
    A folder laid out like the checkout (``descriptors/``, ``envs/``): your own catalogue,
    library or default scene instead of the shipped ones.
``AFFORD_SIM_CACHE``
    The folder for convex decompositions and reconstructions (default
    ``<tempdir>/afford_sim_coacd``).
"""

from __future__ import annotations

import importlib.resources
import os
import tempfile
from pathlib import Path
from typing import Literal

from afford_sim.errors import InputFileError

__all__ = [
    "CACHE_ENV",
    "DATA_ENV",
    "cache_dir",
    "catalogue_path",
    "data_folder",
    "default_kitchen_dir",
    "library_dir",
    "seeded_collision_cache",
    "shipped_collision_cache",
]

DATA_ENV = "AFFORD_SIM_DATA"
"""Environment variable naming a folder laid out like the checkout's data (``descriptors/``,
``envs/``) to use instead of the shipped data."""
CACHE_ENV = "AFFORD_SIM_CACHE"
"""Environment variable naming the cache folder of decompositions and reconstructions."""

DataFolder = Literal["descriptors", "envs"]


def data_folder(name: DataFolder) -> Path:
    """Return the folder of shipped data ``name`` (``"descriptors"`` or ``"envs"``).

    Parameters
    ----------
    name : {"descriptors", "envs"}
        Which data folder.

    Returns
    -------
    folder : pathlib.Path
        ``$AFFORD_SIM_DATA/<name>`` when that variable is set, else the installed package data
        (the checkout's ``<name>/`` folder for an editable install).

    Raises
    ------
    InputFileError
        If ``AFFORD_SIM_DATA`` names a folder without ``<name>/``, or the installed package has
        no data (a broken install).
    """
    override = os.environ.get(DATA_ENV)
    if override:
        folder = Path(override).expanduser() / name
        if not folder.is_dir():
            raise InputFileError(
                f"{folder}: {DATA_ENV}={override} has no {name}/ folder; point {DATA_ENV} at a "
                "folder laid out like the checkout (descriptors/, envs/) or unset it",
                path=str(folder),
            )
        return folder
    try:
        root = importlib.resources.files(f"afford_sim._data.{name}")
    except ModuleNotFoundError as err:
        raise InputFileError(
            f"afford_sim._data.{name}: the shipped {name}/ data is not installed; reinstall "
            "afford-sim (`pip install .` or `pip install -e .` from a checkout) or set "
            f"{DATA_ENV} to a folder that holds {name}/",
        ) from err
    return Path(str(root))


def _require(path: Path, what: str, remedy: str) -> Path:
    if not path.exists():
        raise InputFileError(f"{path}: {what} is not there; {remedy}", path=str(path))
    return path


def catalogue_path() -> Path:
    """Return the shipped affordance catalogue, ``descriptors/catalogue.toml``.

    Raises
    ------
    InputFileError
        If it is missing: pass the catalogue with ``--catalogue``.
    """
    return _require(
        data_folder("descriptors") / "catalogue.toml",
        "the affordance catalogue",
        "pass the file with --catalogue, or set AFFORD_SIM_DATA to a folder with descriptors/",
    )


def library_dir() -> Path:
    """Return the shipped descriptor library, ``descriptors/library/`` (built if missing)."""
    return data_folder("descriptors") / "library"


def default_kitchen_dir() -> Path:
    """Return the default kitchen, ``envs/default_kitchen/`` (``scene.xml``, ``scene.ply``, ...).

    Raises
    ------
    InputFileError
        If it is missing: pass a scene with ``--scene PATH``.
    """
    folder = data_folder("envs") / "default_kitchen"
    _require(
        folder / "scene.xml",
        "the default kitchen",
        "pass a scene with --scene PATH, or set AFFORD_SIM_DATA to a folder with "
        "envs/default_kitchen/",
    )
    return folder


def shipped_collision_cache() -> Path:
    """Return the shipped convex decompositions of the default kitchen, ``envs/collision_cache/``.

    The folder may be absent (a custom ``AFFORD_SIM_DATA``); callers treat it as empty then.
    """
    return data_folder("envs") / "collision_cache"


def cache_dir() -> Path:
    """Return the cache of decompositions and reconstructions.

    Returns
    -------
    folder : pathlib.Path
        ``$AFFORD_SIM_CACHE`` when set, else ``<tempdir>/afford_sim_coacd`` (never the shipped
        data: an installed package may be read-only). Not created here.
    """
    override = os.environ.get(CACHE_ENV)
    if override:
        return Path(override).expanduser()
    return Path(tempfile.gettempdir()) / "afford_sim_coacd"


def seeded_collision_cache() -> Path:
    """Return :func:`cache_dir`, created and seeded with the shipped decompositions.

    Files already in the cache are kept; shipped ones it lacks are copied in (the cache is
    keyed by content hash, so a copy is never stale).
    """
    import shutil

    cache = cache_dir()
    shipped = shipped_collision_cache()
    if shipped.is_dir():
        cache.mkdir(parents=True, exist_ok=True)
        for f in shipped.glob("*.npz"):
            if not (cache / f.name).exists():
                shutil.copyfile(f, cache / f.name)
    return cache
