"""The outcome of validating one predicted pose: a value, never an exception (house rule 13)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

__all__ = ["VERDICTS", "PoseValidation", "Verdict"]

Verdict = Literal["stable", "unstable", "penetrating", "invalid"]
"""``stable``: the pose holds; ``unstable``: it moved, fell or lost its support;
``penetrating``: the predicted pose interpenetrates the scene (not simulated); ``invalid``: the
simulation diverged or MuJoCo raised a warning, so nothing can be said about the pose."""

VERDICTS: tuple[str, ...] = ("stable", "unstable", "penetrating", "invalid")
"""Every verdict, in order of the :data:`Verdict` literal."""


@dataclass(frozen=True)
class PoseValidation:
    """Result of :func:`~afford_sim.validation.settle.validate_pose`.

    Attributes
    ----------
    verdict : {"stable", "unstable", "penetrating", "invalid"}
        The outcome (see :data:`Verdict`).
    reason : str
        One line saying why, naming the criterion that failed.
    translation_m : float
        Distance of the final pose from the predicted pose, metres (the penetration depth for
        ``"penetrating"``; NaN for ``"invalid"`` when the state is not finite).
    rotation_rad : float
        Rotation angle of the final pose relative to the predicted pose, radians.
    settle_time_s : float
        Simulated time until the object came to rest, seconds (the settle limit if it never
        did; 0 when nothing was simulated).
    hold_translation_m : float
        Drift during the hold phase, metres (0 if there was none).
    hold_rotation_rad : float
        Rotation during the hold phase, radians.
    contacts : tuple of str
        Sorted names of the scene geoms touching the object at the end.
    max_penetration_m : float
        Deepest contact at the predicted pose, metres (0 when nothing touches).
    support : str
        The scene part (or geom name) that had to carry the object; ``""`` when any
        scene geom would do (none given and none could be inferred).
    support_inferred : bool
        Whether ``support`` was inferred from the predicted pose (no support was given; see
        :func:`~afford_sim.validation.support.infer_support`).
    """

    verdict: Verdict
    reason: str
    translation_m: float = 0.0
    rotation_rad: float = 0.0
    settle_time_s: float = 0.0
    hold_translation_m: float = 0.0
    hold_rotation_rad: float = 0.0
    contacts: tuple[str, ...] = ()
    max_penetration_m: float = 0.0
    support: str = ""
    support_inferred: bool = False

    def __post_init__(self) -> None:
        if self.verdict not in VERDICTS:
            raise ValueError(f"verdict: expected one of {VERDICTS}, found {self.verdict!r}")

    @property
    def stable(self) -> bool:
        """Whether the verdict is ``"stable"``."""
        return self.verdict == "stable"

    @property
    def rotation_deg(self) -> float:
        """``rotation_rad`` in degrees (for reports)."""
        return math.degrees(self.rotation_rad)

    def to_dict(self) -> dict[str, object]:
        """Return a JSON-ready summary.

        Returns
        -------
        summary : dict
            ``stable``, ``verdict``, ``reason``, ``translation_m``, ``rotation_deg``,
            ``settle_time_s``, ``hold_translation_m``, ``hold_rotation_deg``, ``contacts``,
            ``max_penetration_m``, ``support`` (``None`` when any geom would do) and
            ``support_inferred``; non-finite numbers become ``None``.
        """

        def num(x: float) -> float | None:
            return float(x) if math.isfinite(x) else None

        return {
            "stable": self.stable,
            "verdict": self.verdict,
            "reason": self.reason,
            "translation_m": num(self.translation_m),
            "rotation_deg": num(self.rotation_deg),
            "settle_time_s": num(self.settle_time_s),
            "hold_translation_m": num(self.hold_translation_m),
            "hold_rotation_deg": num(math.degrees(self.hold_rotation_rad)),
            "contacts": list(self.contacts),
            "max_penetration_m": num(self.max_penetration_m),
            "support": self.support or None,
            "support_inferred": self.support_inferred,
        }
