"""Physics validation of predicted poses in MuJoCo (layer above geometry and scenes).

Importing this package imports numpy only; mujoco, trimesh and coacd load inside the functions
that need them. It never imports :mod:`afford_sim.descriptors`.
"""

from afford_sim.validation.batch import validate_poses_in
from afford_sim.validation.config import ValidationConfig
from afford_sim.validation.mujoco_scene import PhysicsScene
from afford_sim.validation.mujoco_scene import build_physics_scene
from afford_sim.validation.mujoco_scene import scene_pieces
from afford_sim.validation.result import PoseValidation
from afford_sim.validation.scan_check import ScanChecker
from afford_sim.validation.scan_patch import ScanPatchConfig
from afford_sim.validation.scene_input import read_scene_pieces
from afford_sim.validation.settle import validate_pose
from afford_sim.validation.settle import validate_pose_in
from afford_sim.validation.support import infer_support
from afford_sim.validation.trajectory import Trajectory

__all__ = [
    "PhysicsScene",
    "PoseValidation",
    "ScanChecker",
    "ScanPatchConfig",
    "Trajectory",
    "ValidationConfig",
    "build_physics_scene",
    "infer_support",
    "read_scene_pieces",
    "scene_pieces",
    "validate_pose",
    "validate_pose_in",
    "validate_poses_in",
]
