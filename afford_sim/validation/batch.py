"""Many pose checks in one compiled model, on several threads.

:func:`validate_poses_in` runs :func:`~afford_sim.validation.settle.validate_pose_in` for a batch
of poses, spreading them over ``threads`` threads that each own a copy of the compiled model and
an ``MjData`` (:meth:`~afford_sim.validation.mujoco_scene.PhysicsScene.with_new_data`; a check
switches its model's no-slip solver as its contacts come and go). MuJoCo
releases the GIL inside ``mj_step``, which is most of a check's time (about 87 % on a
kitchen), so threads scale like processes without their start-up, model compile or pickling.
Every check starts from ``mj_resetData``, so a verdict does not depend on which thread ran it
or what that thread ran before: the results equal the serial loop's, in order.
"""

from __future__ import annotations

import os
import queue
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from afford_sim._typing import Points3, Pose
from afford_sim.errors import ConfigError, ShapeError
from afford_sim.validation.config import ValidationConfig
from afford_sim.validation.criteria import FillOpening
from afford_sim.validation.mujoco_scene import PhysicsScene
from afford_sim.validation.result import PoseValidation
from afford_sim.validation.settle import affordance_kind, apply_options, validate_pose_in

__all__ = ["validate_poses_in"]


def validate_poses_in(
    physics: PhysicsScene,
    poses: Sequence[Pose] | np.ndarray,
    affordances: str | Sequence[str],
    config: ValidationConfig | None = None,
    *,
    supports: Sequence[str | None] | None = None,
    sources_world: Points3 | None = None,
    fill_opening: FillOpening | None = None,
    threads: int = 1,
) -> list[PoseValidation]:
    """Validate many poses of the model's object, optionally on several threads.

    Parameters
    ----------
    physics : PhysicsScene
        The compiled scene and object; its own ``data`` is used by the first thread.
    poses : (k, 4, 4) float64 or sequence of (4, 4) float64
        Predicted ``T_world_object`` poses, world frame, metres.
    affordances : str or sequence of str
        One affordance for all poses, or one per pose (``"Place"``, ``"Hang"``, ``"Fill"``).
    config : ValidationConfig, optional
        Tolerances and physics settings (applied to the model once, before the threads copy it).
    supports : sequence of (str or None), optional
        One support per pose (``None``: inferred); all inferred by default.
    sources_world : (k, 3) float64, optional
        Tap outlets for every Fill pose (world frame, metres); without any a Fill is
        ``"not_checkable"``.
    fill_opening : FillOpening, optional
        The object's opening for every Fill pose (object frame); estimated from its rim when
        absent (which can find a pitcher's handle instead).
    threads : int
        Threads to use; 0 means one per CPU core. One thread runs the plain serial loop.

    Returns
    -------
    results : list of PoseValidation
        One per pose, in order, equal to :func:`validate_pose_in`'s.

    Raises
    ------
    ShapeError, FrameError, ConfigError
        As :func:`validate_pose_in` (the first failing pose's error), and on mismatched lengths.
    """
    config = config or ValidationConfig()
    k = len(poses)
    kinds = [affordances] * k if isinstance(affordances, str) else list(affordances)
    wanted = [None] * k if supports is None else list(supports)
    if len(kinds) != k or len(wanted) != k:
        raise ShapeError(
            f"validate_poses_in: expected one affordance and one support per pose ({k} poses), "
            f"found {len(kinds)} affordances and {len(wanted)} supports; pass equal-length "
            "sequences or a single affordance string",
            name="affordances",
        )
    for a in set(kinds):
        affordance_kind(a)  # fail before any work
    if isinstance(threads, bool) or not isinstance(threads, int) or threads < 0:
        raise ConfigError(f"threads: expected an integer >= 0 (0: one per core), found {threads!r}")
    n_threads = min(max(1, threads or (os.cpu_count() or 1)), max(1, k))
    apply_options(physics.model, config)
    if n_threads == 1:
        return [validate_pose_in(physics, T, a, config, support=s, sources_world=sources_world,
                                 fill_opening=fill_opening)
                for T, a, s in zip(poses, kinds, wanted, strict=True)]  # fmt: skip

    views: queue.SimpleQueue[PhysicsScene] = queue.SimpleQueue()
    views.put(physics)
    for _ in range(n_threads - 1):
        views.put(physics.with_new_data())

    def check(i: int) -> PoseValidation:
        view = views.get()
        try:
            return validate_pose_in(view, poses[i], kinds[i], config, support=wanted[i],
                                    sources_world=sources_world,
                                    fill_opening=fill_opening)  # fmt: skip
        finally:
            views.put(view)

    with ThreadPoolExecutor(max_workers=n_threads, thread_name_prefix="afford-sim-physics") as ex:
        return list(ex.map(check, range(k)))
