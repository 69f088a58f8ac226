"""The one place that imports rerun-sdk; turns a missing install into a typed error.

Every module of :mod:`afford_sim.viz` takes ``rr`` and ``rrb`` from here, so a missing or broken
rerun-sdk is reported once, with the ``pip`` line that fixes it. ``import afford_sim`` never
imports this module.
"""

from __future__ import annotations

from afford_sim.errors import DependencyNotInstalled

RERUN_REQUIREMENT = "rerun-sdk==0.41.0"
"""The rerun-sdk release this package is written against (its API changes between releases)."""

try:
    import rerun as rr
    import rerun.blueprint as rrb
except ImportError as err:  # pragma: no cover - exercised by a test that hides rerun
    raise DependencyNotInstalled(
        f"afford_sim.viz needs rerun-sdk, which could not be imported ({err}); install it with "
        f'pip install "{RERUN_REQUIREMENT}" (or reinstall afford-sim: pip install -e .)'
    ) from err

__all__ = ["RERUN_REQUIREMENT", "rr", "rrb"]
