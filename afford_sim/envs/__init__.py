"""Environments and simulators: gymnasium envs and simulated RGB-D scans (MuJoCo).

This layer may import MuJoCo (lazily, inside the functions that need them); the core layers
(geometry, scenes, descriptors) never do. Importing this package imports neither gymnasium nor
MuJoCo: the env classes live in their own modules, registered by string entry point
(:func:`~afford_sim.envs.registration.register_envs`, called by ``import afford_sim``).
"""

from afford_sim.envs.registration import ENV_IDS
from afford_sim.envs.registration import WHAT_CAN_I_DO_HERE_ID
from afford_sim.envs.registration import register_envs

__all__ = [
    "ENV_IDS",
    "WHAT_CAN_I_DO_HERE_ID",
    "register_envs",
]
