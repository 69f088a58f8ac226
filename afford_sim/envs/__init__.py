"""The gymnasium env for agents (the simulated RGB-D scanner lives in :mod:`afford_sim.sensing`).

This layer may import MuJoCo (lazily, inside the functions that need them); the core layers
(geometry, scenes, descriptors) never do.

Importing this package registers afford_sim's gymnasium envs with plain ``gymnasium.register``
calls: after ``import afford_sim.envs``, ``gymnasium.make("AffordSim/WhatCanIDoHere-v0")`` works,
and so does ``gymnasium.make("afford_sim.envs:AffordSim/WhatCanIDoHere-v0")`` in a fresh process
(gymnasium imports the module named before the ``:``). It imports gymnasium (a hard dependency,
about 0.2 s) but neither MuJoCo nor the env modules: the entry points are strings, resolved by
``gymnasium.make``. ``import afford_sim`` does not import gymnasium; it imports this package only
when gymnasium is already imported, so that ``gymnasium.make("afford_sim:<id>")`` works too.

gymnasium 1.x has no plugin mechanism (the ``gymnasium.envs`` entry-point group of gymnasium
0.26-0.29 was removed in 1.0), so ``import gymnasium`` alone does not register these envs.
"""

from __future__ import annotations

import gymnasium

__all__ = [
    "ENV_IDS",
    "WHAT_CAN_I_DO_HERE_ID",
    "register_envs",
]

WHAT_CAN_I_DO_HERE_ID = "AffordSim/WhatCanIDoHere-v0"
"""Id of :class:`~afford_sim.envs.what_can_i_do.WhatCanIDoHereEnv`."""

ENV_IDS: tuple[str, ...] = (WHAT_CAN_I_DO_HERE_ID,)
"""Every env id afford_sim registers."""


def register_envs() -> None:
    """Register every afford_sim env with gymnasium; ids already registered are left as they are.

    Called when this package is imported; calling it again does nothing.
    """
    if WHAT_CAN_I_DO_HERE_ID not in gymnasium.registry:
        gymnasium.register(
            id=WHAT_CAN_I_DO_HERE_ID,
            entry_point="afford_sim.envs.what_can_i_do:WhatCanIDoHereEnv",
            max_episode_steps=32,  # = the env's default max_steps
        )


register_envs()
