"""Commits and pictures of :class:`~afford_sim.envs.what_can_i_do.WhatCanIDoHereEnv`.

A commit drops a library object at a pose in MuJoCo through the one engine interface
(:func:`afford_sim.validation.engine.make_engine`): one checker, i.e. one compiled model, per
(scene, object), built on the object's first commit and reused for every later one (each check
starts from a reset state).
The last committed model keeps its settled state for :meth:`CommitPhysics.render`, which draws it
with ``mujoco.Renderer`` from a fixed overview camera. mujoco is imported inside methods only, so
making an env never loads it.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from afford_sim._typing import Array, Points3, Pose
from afford_sim.errors import DependencyNotInstalled
from afford_sim.validation.config import ValidationConfig
from afford_sim.validation.mujoco_scene import PhysicsScene
from afford_sim.validation.result import PoseValidation

__all__ = ["CommitPhysics", "OverviewCamera"]

log = logging.getLogger(__name__)

_GL_REMEDY = (
    "set MUJOCO_GL=egl before the first `import mujoco` and install the system packages "
    "libegl1 libegl-mesa0 libgl1-mesa-dri libgbm1 libopengl0"
)

_OBJECT_RGBA = (0.95, 0.45, 0.1, 1.0)
"""Colour of the committed object in pictures (orange)."""
_SCENE_RGBA = (0.75, 0.75, 0.72, 1.0)
"""Colour of the scene in pictures (light grey)."""

_PARKED_Z_M = -100.0
"""Height the object waits at before the first commit (out of the overview camera's view), m."""


class OverviewCamera:
    """A fixed free camera looking into the room from its open front (``-y``), slightly above.

    Parameters
    ----------
    lo, hi : (3,) float64
        Corners of the scene's bounding box, world frame, metres.
    azimuth_deg, elevation_deg : float
        MuJoCo free-camera angles, degrees (edge values for ``mjvCamera``).
    """

    def __init__(
        self, lo: Array, hi: Array, azimuth_deg: float = 90.0, elevation_deg: float = -35.0
    ) -> None:
        centre = (lo + hi) / 2
        self.lookat = np.array([centre[0], centre[1], lo[2] + 0.3 * (hi[2] - lo[2])])
        self.distance_m = 1.3 * float(np.max(hi - lo))
        self.azimuth_deg = azimuth_deg
        self.elevation_deg = elevation_deg

    def mjv_camera(self) -> Any:
        """Return the ``mujoco.MjvCamera`` of this view."""
        import mujoco

        cam = mujoco.MjvCamera()
        cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        cam.lookat[:] = self.lookat
        cam.distance = self.distance_m
        cam.azimuth = self.azimuth_deg
        cam.elevation = self.elevation_deg
        return cam


class CommitPhysics:
    """MuJoCo models of one scene, one per committed object, and their renderers.

    Parameters
    ----------
    pieces_fn : callable
        Returns the scene's static convex pieces (geom name -> (n, 3) world vertices, metres);
        called on the first model build.
    object_mesh_fn : callable
        Object name -> closed :class:`~afford_sim.geometry.mesh.TriangleMesh` in its object frame.
    config : ValidationConfig
        Physics settings and verdict tolerances.
    """

    def __init__(
        self,
        pieces_fn: Callable[[], dict[str, Points3]],
        object_mesh_fn: Callable[[str], Any],
        config: ValidationConfig,
    ) -> None:
        self._pieces_fn = pieces_fn
        self._object_mesh_fn = object_mesh_fn
        self.config = config
        self.sources_world: Points3 | None = None
        """Tap outlets of the scene, (k, 3) world frame, metres: what a Fill commit is judged
        under (``None``: none known, every Fill commit is "not_checkable")."""
        self._checkers: dict[str, Any] = {}
        self._renderers: dict[str, Any] = {}
        self.last_object: str | None = None

    def _checker(self, object_name: str) -> Any:
        """Return the MuJoCo pose checker of ``object_name`` in this scene (compiled once)."""
        if object_name not in self._checkers:
            from afford_sim.validation.engine import CollisionScene, make_engine

            scene = CollisionScene(pieces=self._pieces_fn())
            self._checkers[object_name] = make_engine("mujoco", self.config).checker(
                scene, self._object_mesh_fn(object_name)
            )
        return self._checkers[object_name]

    def model(self, object_name: str) -> PhysicsScene:
        """Return the compiled scene with ``object_name`` as its free body (built once)."""
        physics: PhysicsScene = self._checker(object_name).physics
        return physics

    def commit(self, object_name: str, T_world_object: Pose, affordance: str) -> PoseValidation:
        """Drop ``object_name`` at ``T_world_object`` (4, 4) and judge it for ``affordance``."""
        checker = self._checker(object_name)
        verdict: PoseValidation = checker.check(T_world_object, affordance,
                                                sources_world=self.sources_world)  # fmt: skip
        self.last_object = object_name
        return verdict

    def render(
        self, camera: OverviewCamera, width: int, height: int, fallback_object: str
    ) -> NDArray[np.uint8]:
        """Draw the last committed object at its settled pose (none parked in view before).

        Parameters
        ----------
        camera : OverviewCamera
            The fixed view.
        width, height : int
            Image size, pixels.
        fallback_object : str
            Object whose model draws the scene before the first commit (parked out of view).

        Returns
        -------
        image : (height, width, 3) uint8
            RGB picture.

        Raises
        ------
        DependencyNotInstalled
            If no OpenGL context can be made (the message says what to install or set).
        """
        import mujoco

        name = self.last_object or fallback_object
        physics = self.model(name)
        if self.last_object is None:
            T = np.eye(4)
            T[2, 3] = _PARKED_Z_M
            physics.set_pose(T)
            mujoco.mj_forward(physics.model, physics.data)
        renderer = self._renderers.get(name)
        if renderer is None:
            renderer = self._open_renderer(physics, width, height)
            self._renderers[name] = renderer
        renderer.update_scene(physics.data, camera=camera.mjv_camera())
        return np.asarray(renderer.render(), dtype=np.uint8).copy()

    @staticmethod
    def _open_renderer(physics: PhysicsScene, width: int, height: int) -> Any:
        import mujoco

        if not os.environ.get("MUJOCO_GL") and not os.environ.get("DISPLAY"):
            # MuJoCo would fall back to GLFW, which aborts the whole process without a display.
            raise DependencyNotInstalled(
                f"render_mode='rgb_array': no OpenGL backend (MUJOCO_GL is unset and there is "
                f"no display); {_GL_REMEDY}"
            )
        model = physics.model  # colours and light only: the physics is untouched
        model.geom_rgba[: physics.n_scene_geoms] = _SCENE_RGBA
        model.geom_rgba[physics.n_scene_geoms :] = _OBJECT_RGBA
        model.vis.headlight.ambient[:] = 0.35
        model.vis.headlight.diffuse[:] = 0.6
        vis = model.vis.global_
        vis.offwidth = max(int(vis.offwidth), width)
        vis.offheight = max(int(vis.offheight), height)
        try:
            return mujoco.Renderer(physics.model, height, width)
        except Exception as err:
            raise DependencyNotInstalled(
                f"render_mode='rgb_array': MuJoCo could not open an OpenGL context ({err}); "
                f"{_GL_REMEDY}"
            ) from err

    def close(self) -> None:
        """Close every renderer and drop the models (safe to call twice)."""
        for renderer in self._renderers.values():
            renderer.close()
        self._renderers.clear()
        for checker in self._checkers.values():
            checker.close()
        self._checkers.clear()
        self.last_object = None
