"""Settings of :class:`~afford_sim.envs.what_can_i_do.WhatCanIDoHereEnv`, checked once."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from afford_sim.errors import ConfigError

__all__ = ["EnvSettings"]


@dataclass(frozen=True)
class EnvSettings:
    """The env's numbers, checked once (every field is a keyword of the env).

    Attributes
    ----------
    n_points : int
        Scene points in the observation (``N``).
    n_crop : int
        Rows of the crop around the last asked point (``M``).
    surface_density_m2 : float
        Points per square metre of the surface sampled inside the crop ball of an ask, the cloud
        the scores are computed on (the library was trained at about 10^5).
    commit_budget : int
        Commits per episode; the episode terminates when they are used.
    max_steps : int
        Steps per episode; the episode truncates after this many.
    ask_cost : float
        Reward of an ask is ``-ask_cost``.
    reward_stable : float
        Reward of a commit judged ``"stable"``.
    reward_failed : float
        Reward of any other commit (``"unstable"``, ``"penetrating"``, ``"invalid"``).
    render_width, render_height : int
        Size of ``render()`` pictures, pixels.
    """

    n_points: int = 2048
    n_crop: int = 256
    surface_density_m2: float = 100_000.0
    commit_budget: int = 3
    max_steps: int = 32
    ask_cost: float = 0.01
    reward_stable: float = 1.0
    reward_failed: float = -0.5
    render_width: int = 320
    render_height: int = 240

    def __post_init__(self) -> None:
        for name in ("n_points", "n_crop", "commit_budget", "max_steps",
                     "render_width", "render_height"):  # fmt: skip
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 1:
                raise ConfigError(f"{name}: expected a positive integer, found {value!r}")
        d = self.surface_density_m2
        if isinstance(d, bool) or not isinstance(d, int | float) or not np.isfinite(d) or d <= 0:
            raise ConfigError(
                f"surface_density_m2: expected a finite density > 0 points/m^2, found {d!r}; "
                "the library was trained at about 1e5"
            )
        for name in ("ask_cost", "reward_stable", "reward_failed"):
            value = getattr(self, name)
            if not isinstance(value, int | float) or not np.isfinite(value):
                raise ConfigError(f"{name}: expected a finite number, found {value!r}")
