"""A real RL client on the env: stable-baselines3 PPO trains a few hundred steps and completes."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from afford_sim.envs.what_can_i_do import WhatCanIDoHereEnv


@pytest.mark.slow
def test_ppo_multi_input_policy_learns_256_steps():
    sb3 = pytest.importorskip("stable_baselines3", reason='pip install -e ".[rl]"')
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = WhatCanIDoHereEnv(
        kind="office", affordances=["Place-book", "Place-bowl"], n_points=256,
        surface_density_m2=20_000.0,
    )
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sb3_check_env(env, warn=True)
    # SB3 only recommends flattening the (N, 3) point arrays; MultiInputPolicy flattens them itself
    assert all("unconventional shape" in str(w.message) for w in caught), caught
    model = sb3.PPO("MultiInputPolicy", env, n_steps=64, batch_size=32, seed=0, device="cpu")
    model.learn(total_timesteps=256)
    assert model.num_timesteps >= 256
    obs, _ = env.reset(seed=0)
    action, _ = model.predict(obs, deterministic=True)
    assert env.action_space.contains(np.asarray(action))
    env.close()
