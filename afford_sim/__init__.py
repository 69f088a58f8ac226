"""afford-sim: simulation-validated affordance detection with interaction tensors.

Importing ``afford_sim`` loads numpy and scipy only; heavy dependencies are imported lazily by
the modules that need them.
"""

import sys

from afford_sim._version import __version__

# training one interaction tensor
from afford_sim.descriptors.tensor import InteractionTensor
from afford_sim.descriptors.tensor import TensorConfig
from afford_sim.descriptors.tensor import compute_interaction_tensor
from afford_sim.descriptors.tensor import place_on_anchor

# detection
from afford_sim.descriptors.detection import Detection
from afford_sim.descriptors.detection import DetectionConfig
from afford_sim.descriptors.detection import DetectionResult
from afford_sim.descriptors.detection import detect_affordance
from afford_sim.descriptors.detection import select_test_points
from afford_sim.geometry.neighbours import SceneIndex

# physics validation (MuJoCo is imported only when a check runs)
from afford_sim.validation.config import ValidationConfig
from afford_sim.validation.result import PoseValidation
from afford_sim.validation.settle import validate_pose

# gymnasium envs: ``import afford_sim.envs`` registers them. It imports gymnasium, so it is
# imported here only when gymnasium already is, as when gymnasium.make("afford_sim:<id>")
# imports this package (no import hook: plain register calls, string entry points).
if "gymnasium" in sys.modules:
    from afford_sim import envs  # noqa: F401

__all__ = [
    "Detection",
    "DetectionConfig",
    "DetectionResult",
    "InteractionTensor",
    "PoseValidation",
    "SceneIndex",
    "TensorConfig",
    "ValidationConfig",
    "__version__",
    "compute_interaction_tensor",
    "detect_affordance",
    "place_on_anchor",
    "select_test_points",
    "validate_pose",
]
