"""The outcome of validating one predicted pose: a value, never an exception (house rule 13)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

__all__ = ["VERDICTS", "PoseValidation", "Verdict"]

Verdict = Literal["stable", "unstable", "penetrating", "invalid", "not_checkable"]
"""``stable``: the pose holds; ``unstable``: it moved, fell or lost its support;
``penetrating``: the predicted pose is inside a closed solid of the scene, or inside a scanned
surface deeper than the release lift can free (not simulated); ``invalid``: the simulation
diverged or MuJoCo raised a warning, so nothing can be said about the pose; ``not_checkable``:
the affordance cannot be judged with what is known (a Fill without a source of liquid; not
simulated). Only ``stable`` is a success."""

VERDICTS: tuple[str, ...] = ("stable", "unstable", "penetrating", "invalid", "not_checkable")
"""Every verdict, in order of the :data:`Verdict` literal."""


@dataclass(frozen=True)
class PoseValidation:
    """Result of :func:`~afford_sim.validation.settle.validate_pose`.

    Attributes
    ----------
    verdict : {"stable", "unstable", "penetrating", "invalid", "not_checkable"}
        The outcome (see :data:`Verdict`).
    reason : str
        One line saying why, naming the criterion that failed.
    translation_m : float
        Distance of the final pose from the predicted pose in the support plane (x, y),
        combined with any vertical offset outside ``[0, release_lift_m]`` above the predicted
        height (see :func:`~afford_sim.validation.protocol.settled_error`), metres (the
        penetration depth for ``"penetrating"``; NaN for ``"invalid"`` when the state is not
        finite).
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
    release_lift_m : float
        Lift along +z that freed the predicted pose from a scanned surface before the release,
        metres (0 when it started free; the lift tried when ``"penetrating"``).
    final_speed_m_s : float
        Linear speed at the end of the hold, m/s (NaN when there was no hold).
    support_force_ratio : float
        Upward component of the support's contact forces over the object's weight at the end
        of the hold (NaN when there was no hold).
    footprint_distance_m : float
        Distance of the centre of mass outside the convex hull of the support's contacts, seen
        from above, at the end of the hold, metres (0 inside; NaN when there was no hold).
    unsupported_fraction : float
        Place: share of the footprint with no support under it at the end of the hold
        (:func:`~afford_sim.validation.criteria.unsupported_fraction`; NaN when not measured).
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
    release_lift_m: float = 0.0
    final_speed_m_s: float = float("nan")
    support_force_ratio: float = float("nan")
    footprint_distance_m: float = float("nan")
    unsupported_fraction: float = float("nan")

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
            ``max_penetration_m``, ``support`` (``None`` when any geom would do),
            ``support_inferred``, ``release_lift_m``, ``final_speed_m_s``,
            ``support_force_ratio``, ``footprint_distance_m`` and ``unsupported_fraction``;
            non-finite numbers become
            ``None``.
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
            "release_lift_m": num(self.release_lift_m),
            "final_speed_m_s": num(self.final_speed_m_s),
            "support_force_ratio": num(self.support_force_ratio),
            "footprint_distance_m": num(self.footprint_distance_m),
            "unsupported_fraction": num(self.unsupported_fraction),
        }
