"""The affordance catalogue: one declarative example interaction per affordance-object pair.

The catalogue (``descriptors/catalogue.toml`` in a checkout, read by
:func:`afford_sim.io.project.catalogue.read_catalogue`) lists, for every pair such as
``Place-bowl`` or ``Hang-mug``, the query object (a name of
:mod:`afford_sim.scenes.objects.library`),
the scene object it interacts with (a name of :mod:`afford_sim.scenes.furniture.builders`) and
where the
object is put for the training example. This module is pure: it takes the parsed TOML document
(a dict) and returns frozen dataclasses, and reads no files.

Placements (all in the scene object's frame, z up, metres):

- ``anchor``: ``{anchor = "table_top", lift_m = 0.003}``: the query's bottom-mid (centre of the
  bottom face of its bounding box) on the anchor, lifted by ``lift_m``
  (:func:`~afford_sim.descriptors.tensor.place_on_anchor`, the authors' default for Place).
- ``pose``: ``{anchor = "hook", translation_m = [x, y, z], roll_rad, pitch_rad, yaw_rad}``:
  ``T_scene_object = [R | t]`` with ``R = R_z(yaw) R_y(pitch) R_x(roll)``
  (:func:`~afford_sim.geometry.rotations.rpy_matrix`; angles default to 0). The anchor is the
  descriptor origin.

Validation names the entry and the field: unknown object, affordance, scene object or anchor,
bad numbers, and a placement whose object interpenetrates the scene object (exact intersection
volume of the two watertight meshes above ``PlacementTolerance.max_overlap_m3``). Poses and that
check live in :mod:`afford_sim.descriptors.catalogue_placement`.
"""

from __future__ import annotations

import difflib
import hashlib
import json
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any

from afford_sim.descriptors.catalogue_fields import (
    AnchorPlacement,
    Placement,
    PosePlacement,
    field_error,
    read_count,
    read_number,
    read_placement,
    read_string,
    unknown_error,
)
from afford_sim.descriptors.catalogue_placement import PlacementTolerance, check_entry, scene_anchor
from afford_sim.descriptors.tensor import TensorConfig
from afford_sim.errors import ConfigError

__all__ = [
    "AFFORDANCES",
    "CATALOGUE_FORMAT",
    "AnchorPlacement",
    "Catalogue",
    "CatalogueEntry",
    "Placement",
    "PosePlacement",
    "parse_catalogue",
    "select_entries",
]

AFFORDANCES = ("Place", "Hang", "Fill", "Sit")
"""Affordances the catalogue accepts."""
CATALOGUE_FORMAT = 1
"""Version of the catalogue file layout (the ``format`` key of the TOML file)."""

_ENTRY_KEYS = frozenset(
    {"name", "affordance", "object", "scene", "placement", "note"}
    | {"n_object_points", "n_scene_points", "clip_scale", "crop_radius_m", "source"}
)
_OVERRIDES = ("n_object_points", "n_scene_points", "clip_scale")


@dataclass(frozen=True)
class CatalogueEntry:
    """One example interaction of the catalogue.

    Attributes
    ----------
    name : str
        ``"<Affordance>-<object>"``, e.g. ``"Place-bowl"``.
    affordance : str
        One of :data:`AFFORDANCES`.
    object_name : str
        Query object, a name of :func:`afford_sim.scenes.object_names`.
    scene : str
        Scene object, a name of :func:`afford_sim.scenes.furniture_names`.
    placement : AnchorPlacement or PosePlacement
        Where the object is for the example.
    n_object_points : int
        Points sampled on the query object's surface (100 000, the authors').
    n_scene_points : int
        Points sampled on the scene object's surface (300 000, the authors').
    clip_scale : float
        Clipping sphere factor of the bisector (2.0).
    crop_radius_m : float or None
        Scene crop radius about the anchor, metres (:attr:`TensorConfig.crop_radius_m`);
        ``None``, the default, is the authors' half query diagonal. The Fill entries set it so
        that the crop reaches the tap outlet.
    source : str or None
        Anchor of the scene object where the interaction's source is (``"tap_outlet"`` for
        Fill): half the keypoints and their weight then face it (the ``source`` of
        :func:`~afford_sim.descriptors.tensor.compute_interaction_tensor`); ``None`` for the
        other affordances.
    note : str
        Free text: why the placement is what it is.
    """

    name: str
    affordance: str
    object_name: str
    scene: str
    placement: Placement
    n_object_points: int = 100_000
    n_scene_points: int = 300_000
    clip_scale: float = 2.0
    note: str = ""
    crop_radius_m: float | None = None
    source: str | None = None

    def tensor_config(self) -> TensorConfig:
        """Training parameters of this entry."""
        if isinstance(self.placement, AnchorPlacement):
            return TensorConfig(
                clip_scale=self.clip_scale,
                lift_m=self.placement.lift_m,
                crop_radius_m=self.crop_radius_m,
            )
        return TensorConfig(clip_scale=self.clip_scale, crop_radius_m=self.crop_radius_m)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict of every field (``placement`` as a dict with its ``kind``)."""
        out = asdict(self)
        out["object"] = out.pop("object_name")
        if "translation_m" in out["placement"]:
            out["placement"]["translation_m"] = list(out["placement"]["translation_m"])
        return out

    def content_hash(self) -> str:
        """SHA-256 (hex) of every field but ``note``: equal hashes train equal descriptors."""
        doc = self.to_dict()
        doc.pop("note")
        for key in ("crop_radius_m", "source"):  # keeps the hashes of entries from before them
            if doc[key] is None:
                doc.pop(key)
        text = json.dumps(doc, sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode("utf-8")).hexdigest()


@dataclass(frozen=True)
class Catalogue:
    """An ordered, name-unique set of catalogue entries.

    Attributes
    ----------
    entries : tuple of CatalogueEntry
        The entries in file order.
    """

    entries: tuple[CatalogueEntry, ...]

    def __len__(self) -> int:
        return len(self.entries)

    def __iter__(self) -> Iterator[CatalogueEntry]:
        return iter(self.entries)

    def names(self) -> list[str]:
        """Entry names in file order."""
        return [e.name for e in self.entries]

    def get(self, name: str) -> CatalogueEntry:
        """Return the entry called ``name`` (see :func:`select_entries` for the errors)."""
        return select_entries(self, [name])[0]


def _entry(table: object, index: int, defaults: Mapping[str, Any]) -> CatalogueEntry:
    label = f"#{index + 1}"
    if not isinstance(table, Mapping):
        raise ConfigError(f"catalogue entry {label}: expected a table ([[entry]]), found {table!r}")
    if isinstance(table.get("name"), str):
        label = f"{table['name']!r} (#{index + 1})"
    extra = set(table) - _ENTRY_KEYS
    if extra:
        raise field_error(
            label, sorted(extra)[0], f"unknown field; allowed: {', '.join(sorted(_ENTRY_KEYS))}"
        )
    name = read_string(table, "name", label)
    affordance = read_string(table, "affordance", label)
    if affordance not in AFFORDANCES:
        raise unknown_error(label, "affordance", "affordance", affordance, AFFORDANCES)
    object_name = read_string(table, "object", label)
    if name != f"{affordance}-{object_name}":
        raise field_error(
            label,
            "name",
            f"expected '{affordance}-{object_name}' (affordance-object), found {name!r}",
        )
    scene = read_string(table, "scene", label)
    if "placement" not in table:
        raise field_error(
            label, "placement", "missing; give {anchor = ..., lift_m = ...} or a pose"
        )
    placement = read_placement(table["placement"], label)
    merged = {k: table.get(k, defaults.get(k)) for k in _OVERRIDES}
    overrides: dict[str, Any] = {}
    for k in ("n_object_points", "n_scene_points"):
        if merged[k] is not None:
            overrides[k] = read_count(merged[k], label, k)
    if merged["clip_scale"] is not None:
        overrides["clip_scale"] = read_number(
            merged["clip_scale"], label, "clip_scale", positive=True
        )
    if table.get("source") is not None:
        overrides["source"] = read_string(table, "source", label)
    if table.get("crop_radius_m") is not None:
        overrides["crop_radius_m"] = read_number(
            table["crop_radius_m"], label, "crop_radius_m", positive=True
        )
    note = table.get("note", "")
    if not isinstance(note, str):
        raise field_error(label, "note", f"expected a string, found {note!r}")
    return CatalogueEntry(name, affordance, object_name, scene, placement, note=note, **overrides)


def parse_catalogue(
    doc: Mapping[str, Any],
    *,
    check_placements: bool = True,
    tolerance: PlacementTolerance | None = None,
) -> Catalogue:
    """Build and validate a catalogue from its parsed TOML document.

    Parameters
    ----------
    doc : Mapping
        ``{"format": 1, "defaults": {...}, "entry": [{...}, ...]}`` (the TOML file's tables).
    check_placements : bool
        Also build every entry's meshes and reject interpenetrating placements (about 20 ms
        per entry); ``False`` checks fields and names only.
    tolerance : PlacementTolerance, optional
        Allowed interpenetration.

    Returns
    -------
    catalogue : Catalogue
        The entries in document order.

    Raises
    ------
    ConfigError
        Any invalid field; the message names the entry and the field.
    """
    from afford_sim.scenes import object_names

    version = doc.get("format")
    if version != CATALOGUE_FORMAT:
        raise ConfigError(
            f"catalogue field 'format': expected {CATALOGUE_FORMAT}, found {version!r}; "
            f"start the file with `format = {CATALOGUE_FORMAT}`"
        )
    defaults = doc.get("defaults", {})
    if not isinstance(defaults, Mapping) or set(defaults) - set(_OVERRIDES):
        raise ConfigError(
            f"catalogue table 'defaults': expected keys among {', '.join(_OVERRIDES)}, found "
            f"{defaults!r}"
        )
    tables = doc.get("entry")
    if not isinstance(tables, list) or not tables:
        raise ConfigError("catalogue: no entries; add [[entry]] tables")
    entries: list[CatalogueEntry] = []
    seen: dict[str, int] = {}
    for i, table in enumerate(tables):
        entry = _entry(table, i, defaults)
        if entry.name in seen:
            raise field_error(
                f"{entry.name!r} (#{i + 1})", "name", f"duplicate of entry #{seen[entry.name] + 1}"
            )
        seen[entry.name] = i
        if entry.object_name not in object_names():
            raise unknown_error(
                repr(entry.name), "object", "object", entry.object_name, object_names()
            )
        scene_anchor(entry)
        if check_placements:
            check_entry(entry, tolerance)
        entries.append(entry)
    return Catalogue(tuple(entries))


def select_entries(catalogue: Catalogue, names: Sequence[str] | None) -> tuple[CatalogueEntry, ...]:
    """Entries by name, in the order given (duplicates dropped); all entries for ``None``.

    Parameters
    ----------
    catalogue : Catalogue
        The catalogue.
    names : sequence of str or None
        Entry names such as ``"Place-bowl"``.

    Returns
    -------
    entries : tuple of CatalogueEntry
        The selected entries.

    Raises
    ------
    ConfigError
        An unknown name; the message lists close matches.
    """
    if names is None:
        return catalogue.entries
    by_name = {e.name: e for e in catalogue.entries}
    out: list[CatalogueEntry] = []
    for name in dict.fromkeys(names):
        if name not in by_name:
            close = difflib.get_close_matches(name, list(by_name), n=5, cutoff=0.6)
            hint = (
                f"close matches: {', '.join(close)}"
                if close
                else "list the names with `afford-sim catalogue`"
            )
            raise ConfigError(f"unknown catalogue entry {name!r}; {hint}")
        out.append(by_name[name])
    return tuple(out)
