"""Registration of the gymnasium envs: plain register calls in ``afford_sim.envs``, no import hook.

Each check runs in a fresh interpreter, since what is registered depends on what was imported
first; none builds an env (the env tests in test_what_can_i_do.py do).
"""

from __future__ import annotations

import json
import subprocess
import sys
import warnings
from pathlib import Path

import gymnasium as gym

from afford_sim.envs import ENV_IDS, WHAT_CAN_I_DO_HERE_ID, register_envs

PACKAGE_ROOT = Path(__file__).resolve().parents[2] / "afford_sim"
ENTRY_POINT = "afford_sim.envs.what_can_i_do:WhatCanIDoHereEnv"


def _run(code: str) -> object:
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, timeout=120).stdout  # fmt: skip
    return json.loads(out.strip().splitlines()[-1])


def _report(env_id: str = WHAT_CAN_I_DO_HERE_ID) -> str:
    """Source printing what the fresh process registered and loaded, as JSON."""
    return (
        "import json, sys\n"
        "reg = sys.modules.get('gymnasium.envs.registration')\n"
        f"spec = reg.registry.get({env_id!r}) if reg else None\n"
        "print(json.dumps({\n"
        "    'entry_point': spec.entry_point if spec else None,\n"
        "    'max_episode_steps': spec.max_episode_steps if spec else None,\n"
        "    'loaded': [m for m in ('gymnasium', 'afford_sim', 'afford_sim.envs', 'mujoco',\n"
        "                           'afford_sim.envs.what_can_i_do') if m in sys.modules],\n"
        "}))\n"
    )


def test_import_afford_sim_envs_registers_by_string_entry_point():
    got = _run("import afford_sim.envs\n" + _report())
    assert got == {
        "entry_point": ENTRY_POINT, "max_episode_steps": 32,
        "loaded": ["gymnasium", "afford_sim", "afford_sim.envs"],  # neither MuJoCo nor the env
    }  # fmt: skip


def test_import_afford_sim_imports_neither_gymnasium_nor_the_envs():
    got = _run("import afford_sim\n" + _report())
    assert got == {"entry_point": None, "max_episode_steps": None, "loaded": ["afford_sim"]}


def test_import_gymnasium_alone_does_not_import_afford_sim():
    # gymnasium 1.x has no plugin entry points and afford_sim installs no import hook
    got = _run("import gymnasium\n" + _report())
    assert got == {"entry_point": None, "max_episode_steps": None, "loaded": ["gymnasium"]}


def test_import_afford_sim_after_gymnasium_registers():
    got = _run("import gymnasium, afford_sim\n" + _report())
    assert isinstance(got, dict) and got["entry_point"] == ENTRY_POINT


def test_module_prefix_forms_find_the_spec_in_a_fresh_process():
    # _find_spec is the first step of gymnasium.make: import the module before ':', look up the id
    got = _run(
        "import json, sys\n"
        "from gymnasium.envs.registration import _find_spec\n"
        "out = [_find_spec(m + ':AffordSim/WhatCanIDoHere-v0').entry_point\n"
        "       for m in ('afford_sim', 'afford_sim.envs')]\n"
        "print(json.dumps(out + ['mujoco' in sys.modules]))\n"
    )
    assert got == [ENTRY_POINT, ENTRY_POINT, False]


def test_register_envs_again_is_silent_and_changes_nothing():
    before = {env_id: gym.spec(env_id) for env_id in ENV_IDS}
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # gymnasium warns when an id is overridden
        register_envs()
    assert WHAT_CAN_I_DO_HERE_ID in ENV_IDS
    assert all(gym.spec(env_id) is spec for env_id, spec in before.items())


def test_no_import_hooks_in_the_package():
    hooked = [
        str(path.relative_to(PACKAGE_ROOT.parent))
        for path in sorted(PACKAGE_ROOT.rglob("*.py"))
        if "meta_path" in path.read_text(encoding="utf-8")
    ]
    assert hooked == [], "register envs with plain gymnasium.register calls, not an import hook"
