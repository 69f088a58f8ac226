"""Baselines of AffordSim/WhatCanIDoHere-v0: a random agent and a greedy iT agent.

- random: ``env.action_space.sample()`` every step (seeded): half asks, half commits at random
  points with random affordances and orientations.
- greedy: before each commit it asks ``--asks`` random, not yet asked, upward-facing observed
  points (``obs["normals"]`` z >= 0.9; any point when none is left), then
  commits the highest-scoring (point, affordance, orientation) seen so far that it has not
  committed yet. With the default 3 commits and 8 asks it uses 27 of the 32 steps.
- greedy-place: the same asks, but it commits only Place affordances. Raw scores are not
  comparable across affordances (the library's Fill-cup scores about 0.8 on any surface, even a
  wall, so plain greedy commits Fill-cup); this one measures the ranking within one kind.

Both agents play the same rooms: episode ``e`` resets with seed ``--seed + e``. Success rate =
stable commits / commits (MuJoCo verdict ``"stable"``); return = the episode's summed reward
(ask -0.01, stable commit +1, other commit -0.5).

Usage::

    python validation/baselines.py [--episodes 20] [--asks 8] [--seed 0] [--kind KIND]
        [--out validation/results/baselines.json]

Prints a table and ends with one JSON line; writes the figures and the config atomically.
"""

from __future__ import annotations

import argparse
import json
import time
from collections import Counter
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import afford_sim
from afford_sim.envs import WHAT_CAN_I_DO_HERE_ID
from afford_sim.envs.what_can_i_do import WhatCanIDoHereEnv
from afford_sim.io.atomic import atomic_write

_ROOT = Path(__file__).resolve().parents[1]
SCHEMA = "afford_sim.baselines/1"
UP_MIN_Z = 0.9
"""Greedy agents ask points whose surface normal has at least this z (within ~26 deg of up)."""

Policy = Callable[[dict[str, np.ndarray]], np.ndarray]


class RandomAgent:
    """Uniform actions from the (seeded) action space."""

    name = "random"

    def __init__(self, env: WhatCanIDoHereEnv, seed: int) -> None:
        self.space = env.action_space
        self.space.seed(seed)

    def start(self) -> None:
        pass

    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        return np.asarray(self.space.sample())

    def observe(self, action: np.ndarray, obs: dict[str, np.ndarray]) -> None:
        pass


class GreedyAgent:
    """Ask ``k`` random points before each commit; commit the best (point, affordance, o)."""

    def __init__(
        self, env: WhatCanIDoHereEnv, seed: int, k_asks: int, kind: str | None = None
    ) -> None:
        self.n_points = env.settings.n_points
        self.k = k_asks
        self.rng = np.random.default_rng(seed)
        self.allowed = [a for a, name in enumerate(env.affordances)
                        if kind is None or name.startswith(f"{kind}-")]  # fmt: skip
        self.name = "greedy" if kind is None else f"greedy-{kind.lower()}"

    def start(self) -> None:
        self.asked: set[int] = set()
        self.committed: set[tuple[int, int]] = set()
        self.best: dict[tuple[int, int], tuple[float, int]] = {}  # (point, aff) -> (score, o)
        self.asks_since_commit = 0

    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        candidates = {k: v for k, v in self.best.items() if k not in self.committed}
        if self.asks_since_commit < self.k or not candidates:
            asked = np.fromiter(self.asked, int)
            up = np.setdiff1d(np.flatnonzero(obs["normals"][:, 2] >= UP_MIN_Z), asked)
            free = up if len(up) else np.setdiff1d(np.arange(self.n_points), asked)
            point = int(self.rng.choice(free))
            return np.array([point, 0, 0, 0])
        (point, aff), (_, o) = max(candidates.items(), key=lambda kv: kv[1][0])
        return np.array([point, 1, aff, o])

    def observe(self, action: np.ndarray, obs: dict[str, np.ndarray]) -> None:
        point, mode, aff, _ = (int(v) for v in action)
        if mode == 1:
            self.committed.add((point, aff))
            self.asks_since_commit = 0
            return
        self.asked.add(point)
        self.asks_since_commit += 1
        scores = obs["scores"]
        for a in self.allowed:
            o = int(scores[a].argmax())
            self.best[(point, a)] = (float(scores[a, o]), o)


def play(env: WhatCanIDoHereEnv, agent: Any, episodes: int, seed: int) -> dict[str, Any]:
    """Run ``episodes`` episodes; return the agent's figures."""
    returns, steps, commits = [], [], 0
    verdicts: Counter[str] = Counter()
    by_aff: dict[str, Counter[str]] = {a: Counter() for a in env.affordances}
    t0 = time.perf_counter()
    for e in range(episodes):
        obs, _ = env.reset(seed=seed + e)
        agent.start()
        total, n, done = 0.0, 0, False
        while not done:
            action = agent.act(obs)
            obs, reward, terminated, truncated, info = env.step(action)
            agent.observe(action, obs)
            total += float(reward)
            n += 1
            done = terminated or truncated
            if info["mode"] == "do":
                commits += 1
                verdict = info["verdict"]["verdict"]
                verdicts[verdict] += 1
                by_aff[info["affordance"]][verdict] += 1
        returns.append(total)
        steps.append(n)
    elapsed = time.perf_counter() - t0
    stable = verdicts["stable"]
    return {
        "episodes": episodes,
        "commits": commits,
        "stable_commits": stable,
        "success_rate": stable / commits if commits else None,
        "mean_return": float(np.mean(returns)),
        "std_return": float(np.std(returns)),
        "mean_steps": float(np.mean(steps)),
        "verdicts": dict(verdicts),
        "by_affordance": {a: dict(c) for a, c in by_aff.items()},
        "time_s": round(elapsed, 2),
        "steps_per_s": round(sum(steps) / elapsed, 2),
    }


def _write_json(path: Path, doc: dict[str, Any]) -> None:
    data = (json.dumps(doc, indent=1) + "\n").encode("utf-8")
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write(path, lambda handle: handle.write(data))


def main(argv: Sequence[str] | None = None) -> dict[str, Any]:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--asks", type=int, default=8, help="greedy: asks before each commit")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--kind", choices=("kitchen", "living", "office"), default=None)
    parser.add_argument("--out", type=Path, default=_ROOT / "validation/results/baselines.json")
    args = parser.parse_args(argv)

    env_kwargs: dict[str, Any] = {"kind": args.kind}
    env = gym.make(WHAT_CAN_I_DO_HERE_ID, **env_kwargs)
    unwrapped = env.unwrapped
    assert isinstance(unwrapped, WhatCanIDoHereEnv)
    config = {
        "env_id": WHAT_CAN_I_DO_HERE_ID, "env_kwargs": env_kwargs,
        "affordances": list(unwrapped.affordances), "episodes": args.episodes,
        "greedy_asks": args.asks, "seed": args.seed,
        "episode_seeds": [args.seed, args.seed + args.episodes - 1],
        "afford_sim_version": afford_sim.__version__,
    }  # fmt: skip
    print("config:", json.dumps(config))
    t0 = time.perf_counter()
    agents = [
        RandomAgent(unwrapped, args.seed),
        GreedyAgent(unwrapped, args.seed, args.asks),
        GreedyAgent(unwrapped, args.seed, args.asks, kind="Place"),
    ]
    results = {}
    for agent in agents:
        results[agent.name] = play(unwrapped, agent, args.episodes, args.seed)
        r = results[agent.name]
        print(f"{agent.name}: {r['stable_commits']}/{r['commits']} stable commits, "
              f"return {r['mean_return']:.3f} ({r['time_s']} s)")  # fmt: skip
    env.close()
    total_s = time.perf_counter() - t0

    print(f"\n{'agent':16} {'episodes':>8} {'commits':>8} {'stable':>7} {'success':>8} "
          f"{'return':>14} {'steps':>6} {'time s':>7}")  # fmt: skip
    for name, r in results.items():
        rate = "-" if r["success_rate"] is None else f"{r['success_rate']:.3f}"
        print(f"{name:16} {r['episodes']:8d} {r['commits']:8d} {r['stable_commits']:7d} "
              f"{rate:>8} {r['mean_return']:7.3f} ± {r['std_return']:4.2f} "
              f"{r['mean_steps']:6.1f} {r['time_s']:7.1f}")  # fmt: skip
    rates = {name: r["success_rate"] for name, r in results.items()}
    rand = rates["random"]
    ratios = {n: (v / rand if rand and v is not None else None) for n, v in rates.items()}
    print("success rate / random's: " + ", ".join(
        f"{n} {'-' if v is None else f'{v:.2f}'}" for n, v in ratios.items()))  # fmt: skip
    for name, r in results.items():
        print(f"  {name} by affordance: {json.dumps(r['by_affordance'])}")

    doc = {"schema": SCHEMA, "config": config, "agents": results, "time_s": round(total_s, 1)}
    _write_json(args.out, doc)
    print(f"wrote {args.out}")
    summary: dict[str, Any] = {f"{n}_success_rate": v for n, v in rates.items()}
    summary |= {f"{n}_over_random": v for n, v in ratios.items() if n != "random"}
    summary |= {f"{n}_mean_return": r["mean_return"] for n, r in results.items()}
    summary |= {"episodes": args.episodes, "seed": args.seed, "time_s": round(total_s, 1)}
    print(json.dumps(summary))
    return doc


if __name__ == "__main__":
    main()
