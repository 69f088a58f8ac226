"""Units of work and the content keys that name them.

A :class:`Unit` is one independent piece of a long job (one scan chunk to detect on, one object
of a descriptor library to build). Its :attr:`Unit.key` is a content key: a hash of everything
that decides its result, so that a changed parameter gives a new key (the unit is redone) and an
unchanged one the same key (the unit is skipped on resume).
"""

from __future__ import annotations

import hashlib
import json
import re
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from afford_sim.errors import ConfigError

__all__ = ["KEY_LENGTH", "Unit", "canonical_json", "content_key"]

KEY_LENGTH = 32
"""Hex digits of a content key (128 bits of sha256: collisions are out of reach)."""

_KEY_RE = re.compile(rf"[0-9a-f]{{{KEY_LENGTH}}}")


def canonical_json(value: Any, *, name: str = "value") -> str:
    """Serialise a JSON-able value to its one canonical text.

    Parameters
    ----------
    value : Any
        Nested dicts, lists, tuples, strings, ints, finite floats, bools and ``None``.
    name : str
        Name of the value in error messages.

    Returns
    -------
    text : str
        Keys sorted, no spaces, ASCII only; tuples appear as lists.

    Raises
    ------
    ConfigError
        If ``value`` holds anything JSON cannot carry (a numpy scalar or array, a set, a path,
        NaN or infinity).
    """
    try:
        return json.dumps(value, sort_keys=True, separators=(",", ":"), allow_nan=False)
    except (TypeError, ValueError) as err:
        raise ConfigError(
            f"{name} must be JSON-able (dicts with str keys, lists, str, int, finite float, bool, "
            f"None); got {type(value).__name__} that fails with: {err}. Convert numpy values with "
            ".item() or .tolist(), paths with str(), and replace NaN/inf by None"
        ) from err


def content_key(parts: Mapping[str, Any]) -> str:
    """Hash everything that decides a unit's result into its key.

    Parameters
    ----------
    parts : mapping of str to Any
        JSON-able description of the unit: input file hashes, parameters, code version. The
        order of dict entries does not matter.

    Returns
    -------
    key : str
        The first :data:`KEY_LENGTH` hex digits of the sha256 of :func:`canonical_json`.

    Raises
    ------
    ConfigError
        If ``parts`` is not JSON-able.
    """
    text = canonical_json(parts, name="content_key parts")
    return hashlib.sha256(text.encode("ascii")).hexdigest()[:KEY_LENGTH]


@dataclass(frozen=True)
class Unit:
    """One independent piece of work of a job.

    Attributes
    ----------
    key : str
        Content key (:func:`content_key`), :data:`KEY_LENGTH` lowercase hex digits; names the
        unit's result folder.
    label : str
        Human-readable name for logs and errors, e.g. ``"kitchen5.ply points 0-199"``.
    params : mapping of str to Any
        JSON-able; everything the work function needs.
    group : str or None
        Units with the same group share one object made by ``prepare_group`` (e.g. the chunks of
        one scene share the loaded scene). ``None``: no shared object.
    group_params : mapping of str to Any or None
        JSON-able; what ``prepare_group`` needs. Units of one group must carry equal values.
    """

    key: str
    label: str
    params: Mapping[str, Any]
    group: str | None = None
    group_params: Mapping[str, Any] | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.key, str) or not _KEY_RE.fullmatch(self.key):
            raise ConfigError(
                f"Unit {self.label!r}: key must be {KEY_LENGTH} lowercase hex digits (it names a "
                f"folder); got {self.key!r}. Build it with content_key(...)"
            )
