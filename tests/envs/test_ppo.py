"""A real RL client on the env: stable-baselines3 PPO trains a few hundred steps and completes."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from afford_sim.envs.what_can_i_do import WhatCanIDoHereEnv


@pytest.mark.slow
def test_ppo_multi_input_policy_trains_256_steps():
    # A smoke test that SB3 PPO runs on the env: it checks the env, the step count and that the
    # policy predicts valid actions, not that the policy improves (256 steps are too few).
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


_EGL_THEN_PPO = """
import numpy as np
from afford_sim.envs.what_can_i_do import WhatCanIDoHereEnv
env = WhatCanIDoHereEnv(kind="office", affordances=["Place-book"], n_points=128,
                        surface_density_m2=10_000.0, render_mode="rgb_array")
env.reset(seed=0)
frame = env.render()
assert frame is not None and frame.ndim == 3 and frame.any(), "EGL rendered nothing"
import torch
import stable_baselines3 as sb3
model = sb3.PPO("MultiInputPolicy", env, n_steps=32, batch_size=16, seed=0, device="cpu")
model.learn(total_timesteps=32)
print("cuda build" if torch.version.cuda else "cpu build", model.num_timesteps)
"""


@pytest.mark.slow
@pytest.mark.render
def test_egl_rendering_then_torch_training_in_one_process():
    """The combination that segfaulted with a CUDA torch (triton's import after EGL rendering)."""
    import os
    import subprocess
    import sys

    pytest.importorskip("stable_baselines3", reason='pip install -e ".[rl]"')
    env = {**os.environ, "MUJOCO_GL": "egl"}
    run = subprocess.run(
        [sys.executable, "-c", _EGL_THEN_PPO], env=env, capture_output=True, text=True, timeout=300
    )
    assert run.returncode == 0, (
        f"exit {run.returncode} (a negative code is a signal: -11 a segfault, as a CUDA torch "
        f"gives; install the CPU build with `pip install torch==2.13.0`)\n{run.stderr[-3000:]}"
    )
    assert run.stdout.split()[-1] == "32"
    assert "cpu build" in run.stdout, "torch is a CUDA build: install `pip install torch==2.13.0`"
