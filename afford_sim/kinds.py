"""The one table of affordance kinds: what each needs from a scene and whether physics judges it.

An affordance name is ``"<Kind>"`` or ``"<Kind>-<object>"`` (``"Place"``, ``"Hang-mug"``). The
kind decides which physical check applies (:mod:`afford_sim.validation`) and what the scene must
offer for it:

=========  ==========  ===========  =========  ==================================================
kind       checkable   support      hook       source
=========  ==========  ===========  =========  ==================================================
Place      yes         a surface    -          -
Hang       yes         -            hook/rail  -
Fill       yes         a surface    -          liquid source above (a tap outlet), else
                                               ``"not_checkable"``
Sit        no          a seat       -          -
others     no          -            -          -
=========  ==========  ===========  =========  ==================================================

Every module that asks "can physics judge this?" or "does this kind need a source?" asks this
table; nothing restates the list.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from afford_sim.errors import ConfigError

__all__ = ["CHECKABLE_KINDS", "KINDS", "AffordanceKind", "checkable_kind", "kind_name", "kind_of"]


@dataclass(frozen=True)
class AffordanceKind:
    """What one kind of affordance needs and how it is judged.

    Attributes
    ----------
    name : str
        Capitalised kind (``"Place"``), the prefix of affordance names.
    checkable : bool
        Whether a physics check exists (the object is released at the pose and must settle).
    needs_support : bool
        The object must rest on a scene surface (the support is inferred or given).
    needs_hook : bool
        The object must hang from a thin scene part (hook, rail, peg).
    needs_source : bool
        A liquid source above the opening is required; without one the check is
        ``"not_checkable"``.
    """

    name: str
    checkable: bool
    needs_support: bool = False
    needs_hook: bool = False
    needs_source: bool = False

    @property
    def key(self) -> CheckableKind:
        """Lower-case name the validation protocol switches on (checkable kinds only)."""
        if not self.checkable:
            raise ConfigError(f"{self.name}: no physical check for this kind")
        return self.name.lower()  # type: ignore[return-value]


CheckableKind = Literal["place", "hang", "fill"]
"""Lower-case names of the kinds with a physical check."""

KINDS: dict[str, AffordanceKind] = {
    k.name: k
    for k in (
        AffordanceKind("Place", checkable=True, needs_support=True),
        AffordanceKind("Hang", checkable=True, needs_hook=True),
        AffordanceKind("Fill", checkable=True, needs_support=True, needs_source=True),
        AffordanceKind("Sit", checkable=False, needs_support=True),
    )
}
"""Known kinds by capitalised name; any other kind is known to have no physical check."""

CHECKABLE_KINDS: tuple[str, ...] = tuple(k.name for k in KINDS.values() if k.checkable)
"""Kinds physics can judge, capitalised: ``("Place", "Hang", "Fill")``."""


def kind_name(affordance: str) -> str:
    """Return the capitalised kind of an affordance name (``"hang-mug"`` -> ``"Hang"``)."""
    head = str(affordance).split("-", 1)[0].strip()
    return head[:1].upper() + head[1:].lower()


def kind_of(affordance: str) -> AffordanceKind:
    """Return the kind of an affordance name; unknown kinds are not checkable and need nothing."""
    name = kind_name(affordance)
    return KINDS.get(name, AffordanceKind(name, checkable=False))


def checkable_kind(affordance: str) -> AffordanceKind:
    """Return the kind of an affordance that physics can judge.

    Raises
    ------
    ConfigError
        If the kind has no physical check, naming the kinds that have one.
    """
    kind = kind_of(affordance)
    if not kind.checkable:
        raise ConfigError(
            f"affordance: expected one of {_words(CHECKABLE_KINDS)} (optionally "
            f"'-<object>'), found {affordance!r}; other affordances have no physical check yet"
        )
    return kind


def _words(names: tuple[str, ...]) -> str:
    """Join names as words: ``("a", "b", "c")`` -> ``"a, b or c"``."""
    return names[0] if len(names) == 1 else f"{', '.join(names[:-1])} or {names[-1]}"
