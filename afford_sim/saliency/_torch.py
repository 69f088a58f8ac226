"""The one place that imports torch for :mod:`afford_sim.saliency` (an optional extra).

torch is imported lazily through :func:`require_torch`, so that ``import afford_sim.saliency``
works without it and a missing install gives the ``pip install`` line instead of a bare
``ModuleNotFoundError``.
"""

from __future__ import annotations

from types import ModuleType

from afford_sim.errors import DependencyNotInstalled

__all__ = ["TORCH_INSTALL", "require_torch"]

TORCH_INSTALL = (
    'pip install torch==2.13.0 --index-url https://download.pytorch.org/whl/cpu '
    '(or pip install "afford-sim[saliency]")'
)
"""The install line given when torch is missing (the CPU build is enough)."""


def require_torch() -> ModuleType:
    """Return the ``torch`` module, or raise :class:`DependencyNotInstalled` with the remedy."""
    try:
        import torch
    except ImportError as err:
        raise DependencyNotInstalled(
            f"the saliency network needs torch, which is not installed; {TORCH_INSTALL}"
        ) from err
    return torch
