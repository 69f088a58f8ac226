"""afford-sim: simulation-validated affordance detection with interaction tensors.

Importing ``afford_sim`` loads numpy and scipy only; heavy dependencies are imported lazily by
the modules that need them.
"""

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

# gymnasium envs: registered now, or when gymnasium is first imported (string entry points)
from afford_sim.envs.registration import register_envs

register_envs()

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
