"""afford-sim: simulation-validated affordance detection with interaction tensors."""

from afford_sim._version import __version__

__all__ = ["__version__"]
