"""Registration of afford_sim's gymnasium envs by string entry point.

``import afford_sim`` calls :func:`register_envs`, after which
``gymnasium.make("AffordSim/WhatCanIDoHere-v0")`` works; so does
``gymnasium.make("afford_sim:AffordSim/WhatCanIDoHere-v0")`` in a fresh process (gymnasium imports
``afford_sim`` first). The entry point is a string, so neither imports the env module, MuJoCo or
anything heavy before ``make``.

``import afford_sim`` must not import gymnasium itself (house style: the facade loads numpy and
scipy only; gymnasium costs about 0.2 s). So when gymnasium is not imported yet,
:func:`register_envs` leaves a one-shot import hook on ``sys.meta_path`` that registers the envs
right after gymnasium's own module has run, and removes itself. When gymnasium is already
imported it registers at once.
"""

from __future__ import annotations

import importlib.abc
import importlib.util
import sys
from collections.abc import Sequence
from importlib.machinery import ModuleSpec
from types import ModuleType
from typing import Any

__all__ = ["ENV_IDS", "WHAT_CAN_I_DO_HERE_ID", "register_envs"]

WHAT_CAN_I_DO_HERE_ID = "AffordSim/WhatCanIDoHere-v0"
"""Id of :class:`~afford_sim.envs.what_can_i_do.WhatCanIDoHereEnv`."""

_ENVS: dict[str, dict[str, Any]] = {
    WHAT_CAN_I_DO_HERE_ID: {
        "entry_point": "afford_sim.envs.what_can_i_do:WhatCanIDoHereEnv",
        "max_episode_steps": 32,  # = the env's default max_steps
    },
}
"""Id -> keyword arguments of ``gymnasium.register``."""

ENV_IDS: tuple[str, ...] = tuple(_ENVS)
"""Every env id afford_sim registers."""


def _register_with(gym: ModuleType) -> None:
    for env_id, kwargs in _ENVS.items():
        if env_id not in gym.registry:
            gym.register(id=env_id, **kwargs)


class _RegisteringLoader(importlib.abc.Loader):
    """Runs gymnasium's own loader, then registers the envs, then steps out of the way."""

    def __init__(self, loader: importlib.abc.Loader) -> None:
        self._loader = loader

    def create_module(self, spec: ModuleSpec) -> ModuleType | None:
        return self._loader.create_module(spec)

    def exec_module(self, module: ModuleType) -> None:
        # put the real loader back first, so gymnasium's module looks as if imported normally
        module.__loader__ = self._loader
        if module.__spec__ is not None:
            module.__spec__.loader = self._loader
        self._loader.exec_module(module)
        _register_with(module)


class _RegisterOnImport(importlib.abc.MetaPathFinder):
    """One-shot finder: wraps the loader of the first ``gymnasium`` import, then leaves."""

    def find_spec(
        self, fullname: str, path: Sequence[str] | None, target: ModuleType | None = None
    ) -> ModuleSpec | None:
        if fullname != "gymnasium":
            return None
        if self in sys.meta_path:
            sys.meta_path.remove(self)
        spec = importlib.util.find_spec(fullname)  # the remaining finders do the finding
        if spec is not None and spec.loader is not None:
            spec.loader = _RegisteringLoader(spec.loader)
        return spec


def register_envs() -> None:
    """Register every afford_sim env with gymnasium (idempotent).

    Registers at once when gymnasium is imported, otherwise right after its first import; does
    nothing (and fails nothing) when gymnasium is not installed.
    """
    gym = sys.modules.get("gymnasium")
    if gym is not None and hasattr(gym, "register"):
        _register_with(gym)
    elif not any(isinstance(f, _RegisterOnImport) for f in sys.meta_path):
        sys.meta_path.insert(0, _RegisterOnImport())
