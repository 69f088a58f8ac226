"""Physics validation of predicted poses in MuJoCo (layer above geometry and scenes).

Importing this package imports numpy only; mujoco, trimesh and coacd load inside the functions
that need them. It never imports :mod:`afford_sim.descriptors`.
"""

from afford_sim.validation.config import ValidationConfig
from afford_sim.validation.mujoco_scene import PhysicsScene
from afford_sim.validation.mujoco_scene import build_physics_scene
from afford_sim.validation.mujoco_scene import scene_pieces
from afford_sim.validation.result import PoseValidation
from afford_sim.validation.settle import validate_pose
from afford_sim.validation.settle import validate_pose_in

__all__ = [
    "PhysicsScene",
    "PoseValidation",
    "ValidationConfig",
    "build_physics_scene",
    "scene_pieces",
    "validate_pose",
    "validate_pose_in",
]
