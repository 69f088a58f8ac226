"""Deep 3D saliency (it-method.md §5): m-PointNet++ on CPU torch, data set, back-projection.

Importing this package does not import torch; the torch-based modules (``ops``, ``network``,
``training``) import it on first use and raise
:class:`~afford_sim.errors.DependencyNotInstalled` when it is missing. ``dataset`` and
``backprojection`` are pure numpy.
"""

from afford_sim.saliency.network import PAPER_NETWORK
from afford_sim.saliency.network import SMALL_NETWORK
from afford_sim.saliency.network import NetworkConfig
from afford_sim.saliency.network import build_network

__all__ = [
    "PAPER_NETWORK",
    "SMALL_NETWORK",
    "NetworkConfig",
    "build_network",
]
