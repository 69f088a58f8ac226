"""The gymnasium env ``AffordSim/WhatCanIDoHere-v0``: ask the interaction tensor, then commit.

The env holds only the RL glue (dm_control's Physics/Task split): the scores come from
:func:`afford_sim.descriptors.multi_detection.score_multi`, the verdicts of commits from
:mod:`afford_sim.validation` (through :mod:`afford_sim.envs._env_physics`), the scenes and the
descriptor from :mod:`afford_sim.envs._env_scene` and :mod:`afford_sim.envs._env_files`. Making
the env never imports MuJoCo; the first commit (or render) does.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Sequence
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from afford_sim._typing import Array, Points3
from afford_sim.descriptors.multi_detection import MultiDetectionConfig, score_multi
from afford_sim.envs._env_files import load_fixed_scene, scene_options
from afford_sim.envs._env_physics import CommitPhysics, OverviewCamera
from afford_sim.envs._env_scene import (
    DEFAULT_AFFORDANCES,
    EnvScene,
    affordance_object,
    check_kind,
    generated_bounds,
    generated_env_scene,
    load_built_descriptor,
    load_descriptor,
)
from afford_sim.envs._env_settings import EnvSettings
from afford_sim.errors import ConfigError
from afford_sim.geometry.neighbours import SceneIndex
from afford_sim.scenes.rooms.generate import SCENE_KINDS
from afford_sim.validation.config import ValidationConfig

__all__ = ["EnvSettings", "WhatCanIDoHereEnv"]

log = logging.getLogger(__name__)

ObsType = dict[str, Any]
"""Observation: str -> float32 array (see the class docstring)."""
ASK, DO = 0, 1
"""The two modes of an action."""


class WhatCanIDoHereEnv(gym.Env[ObsType, NDArray[np.int64]]):
    """Find what can be done in a room: ask the interaction tensor where, then commit in MuJoCo.

    ## Description

    Each episode is a room: a procedural kitchen, living room or office drawn from the reset
    seed (:func:`afford_sim.scenes.rooms.generate.generate_scene`), or a fixed scene file. The
    agent sees
    a fixed-size sample of the room's surface points. At any point it may **ask** what the
    agglomerated interaction tensor of a set of library affordances (default ``Place-bowl``,
    ``Place-mug``, ``Place-book``, ``Hang-mug``, ``Fill-cup``) scores there, for every affordance
    and each of 8 yaw orientations, at a small cost; or **do**: commit one affordance and
    orientation at a point. A commit drops the library object at the descriptor's pose
    (``T_world_object``) in MuJoCo and pays off if the object settles and holds there
    (:func:`afford_sim.validation.validate_pose_in`). An ask is scored on the room's surface
    inside the descriptor's crop ball, sampled at ``surface_density_m2`` (about the library's
    training density; a whole room that dense would be millions of points). Scores are raw iT
    scores and know no inside from outside: the underside of the floor slab scores like a floor,
    so the observation carries the surface normals too.

    ## Action Space

    ``MultiDiscrete([N, 2, n_aff, 8])`` (int64): ``(point, mode, affordance, orientation)``.

    | Num | Action      | Values           | Meaning                                             |
    |-----|-------------|------------------|-----------------------------------------------------|
    | 0   | point       | 0 .. N-1         | index into ``obs["points"]``                        |
    | 1   | mode        | 0 ask, 1 do      | score the point, or commit there                    |
    | 2   | affordance  | 0 .. n_aff-1     | index into ``env.affordances`` (do only)            |
    | 3   | orientation | 0 .. 7           | yaw ``o * pi/4`` rad about +z (do only)             |

    An action outside the space raises :class:`afford_sim.errors.ConfigError`.

    ## Observation Space

    A ``Dict`` of float32 ``Box`` es (world frame: z up, the room's floor at z = 0):

    | Key            | Shape      | Min .. Max         | Unit | Meaning                          |
    |----------------|------------|--------------------|------|----------------------------------|
    | `points`       | (N, 3)     | scene box +- 0.5 m | m    | surface points, world frame      |
    | `normals`      | (N, 3)     | -1 .. 1            | -    | unit surface normals at `points` |
    | `crop`         | (M, 3)     | -r .. r            | m    | points within r of the last ask, |
    |                |            |                    |      | relative to it, zero-padded      |
    | `crop_mask`    | (M,)       | 0 .. 1             | -    | 1 for the rows of `crop` in use  |
    | `scores`       | (n_aff, 8) | 0 .. 1             | -    | iT scores of the last ask        |
    | `last_point`   | (3,)       | scene box +- 0.5 m | m    | the last asked point, world      |
    | `commits_left` | (1,)       | 0 .. commit_budget | -    | commits still allowed            |
    | `steps_left`   | (1,)       | 0 .. max_steps     | -    | steps before truncation          |

    ``r`` is the descriptor's crop radius (``env.descriptor.crop_radius_m``, half the largest
    query-object diagonal). The scene box is that of every generated room, or of the scene file.
    Before the first ask `crop`, `crop_mask` and `scores` are zero and `last_point` is the
    centre of the scene box; a do changes none of them.

    ## Rewards

    - ask: ``-ask_cost`` (default -0.01).
    - do: ``reward_stable`` (default +1) if the verdict is ``"stable"``, else ``reward_failed``
      (default -0.5). ``info["verdict"]`` holds the verdict (:meth:`PoseValidation.to_dict`) and
      ``info["T_world_object"]`` the committed pose (4 x 4 nested list, metres).

    ## Starting State

    A new room (or a fresh sample of the fixed scene) per reset, drawn from ``self.np_random``:
    the same seed gives the same room, points and observation.

    ## Episode End

    1. Termination: the commit budget (default 3) is used.
    2. Truncation: ``max_steps`` steps (default 32; registered with the same
       ``max_episode_steps``: pass both when you change it).

    ## Arguments

    | Parameter       | Type          | Default               | Description                        |
    |-----------------|---------------|-----------------------|------------------------------------|
    | `render_mode`   | str or None   | None                  | None or "rgb_array"                |
    | `kind`          | str or None   | None                  | room kind; None draws one of       |
    |                 |               |                       | kitchen, living, office per reset  |
    | `scene_path`    | str or None   | None                  | fixed scene: a `scene generate`    |
    |                 |               |                       | folder, a mesh or a point-cloud    |
    |                 |               |                       | scan (PLY/PCD/NPZ; see below)      |
    | `scene_up`      | str, 3 floats | None                  | a scan's up in file coordinates,   |
    |                 | or None       |                       | or "auto" (its supporting plane);  |
    |                 |               |                       | the env works in the z-up frame    |
    | `scene_voxel_m` | float or None | None                  | thin a scan to this voxel, m       |
    | `affordances`   | list of str   | the five above        | library names (Place/Hang/Fill)    |
    | `library_dir`   | str or None   | descriptors/library   | folder of the library `.npz` files |
    | `descriptor_path` | str or None | None                  | a built multi-affordance `.npz`    |
    |                 |               |                       | (e.g. the saliency descriptor)     |
    |                 |               |                       | instead of agglomerating the       |
    |                 |               |                       | library; its own threshold         |
    | `n_points`      | int           | 2048                  | N                                  |
    | `n_crop`        | int           | 256                   | M                                  |
    | `surface_density_m2` | float    | 100000                | points/m^2 scored against          |
    | `commit_budget` | int           | 3                     | commits per episode                |
    | `max_steps`     | int           | 32                    | steps per episode                  |
    | `ask_cost`      | float         | 0.01                  | cost of an ask                     |
    | `reward_stable` | float         | 1.0                   | reward of a stable commit          |
    | `reward_failed` | float         | -0.5                  | reward of any other commit         |
    | `render_width`, `render_height` | int | 320, 240      | picture size, pixels               |

    Every argument is JSON-serialisable. A point-cloud scan is observed through its own points
    (no resampling; its normals from the file, or fitted and turned toward its centre) and an ask
    is scored on its points inside the crop ball; commits are checked on its reconstructed surface
    (open3d, the ``recon`` extra; cached).

    ```python
    >>> import afford_sim.envs, gymnasium as gym
    >>> env = gym.make("AffordSim/WhatCanIDoHere-v0", kind="kitchen")
    >>> obs, info = env.reset(seed=0)
    >>> obs, reward, terminated, truncated, info = env.step([0, 0, 0, 0])  # ask at point 0
    ```

    ## Version History

    * v0: Initial version. (Later, compatible: `scene_up` and `scene_voxel_m` for scans; their
      defaults keep the v0 behaviour.)
    """

    metadata: dict[str, Any] = {"render_modes": ["rgb_array"], "render_fps": 4}  # noqa: RUF012

    def __init__(
        self,
        render_mode: str | None = None,
        *,
        kind: str | None = None,
        scene_path: str | None = None,
        scene_up: str | Sequence[float] | None = None,
        scene_voxel_m: float | None = None,
        affordances: Sequence[str] = DEFAULT_AFFORDANCES,
        library_dir: str | None = None,
        descriptor_path: str | None = None,
        n_points: int = 2048,
        n_crop: int = 256,
        surface_density_m2: float = 100_000.0,
        commit_budget: int = 3,
        max_steps: int = 32,
        ask_cost: float = 0.01,
        reward_stable: float = 1.0,
        reward_failed: float = -0.5,
        render_width: int = 320,
        render_height: int = 240,
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ConfigError(
                f"render_mode: expected None or one of {self.metadata['render_modes']}, found "
                f"{render_mode!r}"
            )
        if kind is not None and scene_path is not None:
            raise ConfigError(
                f"kind={kind!r} and scene_path={scene_path!r}: expected at most one; kind draws "
                "a procedural room, scene_path reads a fixed one"
            )
        self.render_mode = render_mode
        self.settings = EnvSettings(
            n_points, n_crop, surface_density_m2, commit_budget, max_steps, ask_cost, reward_stable,
            reward_failed, render_width, render_height,
        )  # fmt: skip
        self.kind = check_kind(kind)
        self.affordances: tuple[str, ...] = tuple(str(a) for a in affordances)
        if descriptor_path is not None and library_dir is not None:
            raise ConfigError(
                f"library_dir={library_dir!r} and descriptor_path={descriptor_path!r}: expected "
                "at most one; descriptor_path is a built descriptor, library_dir the iTs to "
                "agglomerate"
            )
        threshold = MultiDetectionConfig().threshold
        if descriptor_path is None:
            self.descriptor = load_descriptor(self.affordances, library_dir)
        else:
            self.descriptor, threshold = load_built_descriptor(self.affordances, descriptor_path)
        self._objects = [affordance_object(a)[1] for a in self.affordances]
        self._fixed = None
        if scene_path is not None:
            self._fixed = load_fixed_scene(scene_path, scene_options(scene_up, scene_voxel_m))
        lo, hi = self._fixed.bounds() if self._fixed is not None else generated_bounds()
        self._centre = ((lo + hi) / 2).astype(np.float32)
        self.detection_config = MultiDetectionConfig(threshold=threshold)
        self.validation_config = ValidationConfig()

        s, n_aff, n_o = self.settings, len(self.affordances), self.descriptor.n_orientations
        r = np.float32(self.descriptor.crop_radius_m) + np.float32(1e-3)
        lo32, hi32 = lo.astype(np.float32), hi.astype(np.float32)
        self.observation_space = spaces.Dict({
            "points": spaces.Box(np.tile(lo32, (s.n_points, 1)), np.tile(hi32, (s.n_points, 1)),
                                 dtype=np.float32),
            "normals": spaces.Box(-1.0, 1.0, (s.n_points, 3), dtype=np.float32),
            "crop": spaces.Box(-r, r, (s.n_crop, 3), dtype=np.float32),
            "crop_mask": spaces.Box(0.0, 1.0, (s.n_crop,), dtype=np.float32),
            "scores": spaces.Box(0.0, 1.0, (n_aff, n_o), dtype=np.float32),
            "last_point": spaces.Box(lo32, hi32, dtype=np.float32),
            "commits_left": spaces.Box(0.0, float(s.commit_budget), (1,), dtype=np.float32),
            "steps_left": spaces.Box(0.0, float(s.max_steps), (1,), dtype=np.float32),
        })  # fmt: skip
        self.action_space = spaces.MultiDiscrete(
            np.array([s.n_points, 2, n_aff, n_o], dtype=np.int64), dtype=np.int64
        )
        self.scene: EnvScene | None = None
        self._physics: CommitPhysics | None = None
        self._episode_key = 0
        self._reset_state()

    # -- state ---------------------------------------------------------------------------------

    def _reset_state(self) -> None:
        s = self.settings
        self._points = np.zeros((s.n_points, 3), dtype=np.float32)
        self._normals = np.zeros((s.n_points, 3), dtype=np.float32)
        self._crop = np.zeros((s.n_crop, 3), dtype=np.float32)
        self._crop_mask = np.zeros(s.n_crop, dtype=np.float32)
        self._scores = np.zeros((len(self.affordances), self.descriptor.n_orientations),
                                dtype=np.float32)  # fmt: skip
        self._last_point = self._centre.copy()
        self._commits_left = s.commit_budget
        self._steps = 0

    def _observation(self) -> ObsType:
        s = self.settings
        return {
            "points": self._points.copy(),
            "normals": self._normals.copy(),
            "crop": self._crop.copy(),
            "crop_mask": self._crop_mask.copy(),
            "scores": self._scores.copy(),
            "last_point": self._last_point.copy(),
            "commits_left": np.array([self._commits_left], dtype=np.float32),
            "steps_left": np.array([s.max_steps - self._steps], dtype=np.float32),
        }

    def _new_physics(self, pieces_fn: Callable[[], dict[str, Points3]]) -> CommitPhysics:
        from afford_sim.scenes import build_object

        return CommitPhysics(pieces_fn, build_object, self.validation_config)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[ObsType, dict[str, Any]]:
        """Start an episode in a new room (``options`` is unused)."""
        super().reset(seed=seed)
        rng = self.np_random
        n_points = self.settings.n_points
        if self._fixed is not None:
            self.scene = self._fixed.episode(rng, n_points)
            # the scene geometry is the same every episode: keep the compiled models
            self._physics = self._physics or self._new_physics(self._fixed.pieces_fn)
            self._physics.last_object = None
            self._physics.sources_world = self._fixed.sources
        else:
            kind = self.kind or SCENE_KINDS[int(rng.integers(len(SCENE_KINDS)))]
            self.scene = generated_env_scene(kind, rng, n_points)
            if self._physics is not None:
                self._physics.close()
            self._physics = self._new_physics(self.scene.physics_pieces)
            taps = self.scene.annotations.taps if self.scene.annotations is not None else ()
            self._physics.sources_world = np.array([t.point for t in taps]).reshape(-1, 3)
        self._episode_key = int(rng.integers(2**63))
        self._reset_state()
        self._points = self.scene.points.astype(np.float32)
        self._normals = np.clip(self.scene.normals, -1.0, 1.0).astype(np.float32)
        return self._observation(), {"scene": self.scene.label}

    # -- actions -------------------------------------------------------------------------------

    def _parse_action(self, action: object) -> tuple[int, int, int, int]:
        arr = np.asarray(action)
        if arr.shape != self.action_space.shape or not self.action_space.contains(arr):
            raise ConfigError(
                f"action: expected (point, mode, affordance, orientation) in {self.action_space} "
                f"(integers, each below its bound), found {action!r}; sample one with "
                "env.action_space.sample()"
            )
        point, mode, aff, o = (int(v) for v in arr)
        return point, mode, aff, o

    def neighbourhood(self, point_index: int) -> Points3:
        """Return the cloud an ask at observed point ``point_index`` is scored on.

        The scene surface inside the descriptor's crop ball around the point, sampled at
        ``surface_density_m2``; the same (episode, point) always gives the same cloud.

        Returns
        -------
        points : (n, 3) float64
            World frame, metres.
        """
        if self.scene is None:
            raise ConfigError("neighbourhood: the env has no episode yet; call reset() first")
        rng = np.random.default_rng([self._episode_key, int(point_index)])
        return self.scene.sampler.sample(self.scene.points[point_index],
                                         self.descriptor.crop_radius_m,
                                         self.settings.surface_density_m2, rng)  # fmt: skip

    def _ask(self, index: int) -> float:
        assert self.scene is not None
        point = self.scene.points[index]
        near = self.neighbourhood(index)
        if len(near):
            scores = score_multi(SceneIndex(near), point[None], self.descriptor,
                                 self.detection_config)[0]  # fmt: skip
        else:  # a point of a degenerate triangle only
            scores = np.zeros(self._scores.shape)
        self._scores = np.clip(scores, 0.0, 1.0).astype(np.float32)
        s = self.settings
        rows = near[np.random.default_rng([self._episode_key, index, 1]).permutation(len(near))]
        rows = rows[: s.n_crop]
        self._crop = np.zeros((s.n_crop, 3), dtype=np.float32)
        self._crop[: len(rows)] = rows - point
        self._crop_mask = np.zeros(s.n_crop, dtype=np.float32)
        self._crop_mask[: len(rows)] = 1.0
        self._last_point = point.astype(np.float32)
        return -s.ask_cost

    def _do(self, point: Array, aff: int, o: int, info: dict[str, Any]) -> float:
        assert self._physics is not None
        kind = affordance_object(self.affordances[aff])[0]
        T = self.descriptor.object_pose(aff, point, o)
        verdict = self._physics.commit(self._objects[aff], T, kind)
        self._commits_left -= 1
        info["verdict"] = verdict.to_dict()
        info["T_world_object"] = T.tolist()
        s = self.settings
        return s.reward_stable if verdict.stable else s.reward_failed

    def step(
        self, action: NDArray[np.int64]
    ) -> tuple[ObsType, SupportsFloat, bool, bool, dict[str, Any]]:
        """Ask or commit at a point (see the class docstring)."""
        index, mode, aff, o = self._parse_action(action)
        if self.scene is None:
            raise ConfigError("step: the env has no episode yet; call reset() first")
        if self._commits_left == 0 or self._steps >= self.settings.max_steps:
            raise ConfigError("step: the episode has ended; call reset() before stepping again")
        point = self.scene.points[index]
        info: dict[str, Any] = {
            "mode": "do" if mode == DO else "ask",
            "point": point.tolist(),
            "affordance": self.affordances[aff],
            "orientation": o,
        }
        reward = self._do(point, aff, o, info) if mode == DO else self._ask(index)
        self._steps += 1
        terminated = self._commits_left == 0
        truncated = not terminated and self._steps >= self.settings.max_steps
        return self._observation(), float(reward), terminated, truncated, info

    # -- rendering -----------------------------------------------------------------------------

    def render(self) -> NDArray[np.uint8] | None:
        """Return the room and the last committed object at its settled pose (rgb_array)."""
        if self.render_mode is None:
            return None
        if self._physics is None:
            raise ConfigError("render: the env has no episode yet; call reset() first")
        assert self.scene is not None
        lo, hi = self.scene.extent()  # frame the episode's room, not the largest possible one
        s = self.settings
        return self._physics.render(OverviewCamera(lo, hi), s.render_width,
                                    s.render_height, self._objects[0])  # fmt: skip

    def close(self) -> None:
        """Close the renderers and drop the MuJoCo models (safe to call twice)."""
        if self._physics is not None:
            self._physics.close()
            self._physics = None
