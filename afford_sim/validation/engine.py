"""One physics-engine interface over MuJoCo and PyBullet: ``make_engine(name).checker(...)``.

Everything above the validation layer (the pipeline, the commands, the envs, the evaluation)
checks poses through this interface and never names an engine's own functions:

>>> engine = make_engine("mujoco")                                     # doctest: +SKIP
>>> checker = engine.checker(CollisionScene(pieces=pieces), bowl)      # doctest: +SKIP
>>> checker.check(T_world_bowl, "Place").verdict                       # doctest: +SKIP
'stable'

A :class:`CollisionScene` says what the object collides with: static convex pieces (a generated
room's ``scene.xml``, a decomposed closed mesh), static concave meshes (PyBullet only: scans
collided as triangle meshes) or a scan (each pose on a height-field patch fitted around it,
:class:`~afford_sim.validation.scan_check.ScanChecker`). A checker holds one compiled model per
(scene, object) and is reused for every pose of that object; the verdict rules are the same in
both engines (:func:`afford_sim.validation.protocol.check_pose`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import TracebackType
from typing import TYPE_CHECKING, Any, Protocol

from afford_sim._typing import Points3, Pose
from afford_sim.errors import ConfigError
from afford_sim.geometry.mesh import TriangleMesh
from afford_sim.validation.config import ValidationConfig
from afford_sim.validation.criteria import FillOpening
from afford_sim.validation.result import PoseValidation
from afford_sim.validation.trajectory import Trajectory

if TYPE_CHECKING:
    from afford_sim.validation.scan_check import ScanCloud

__all__ = ["ENGINES", "CollisionScene", "Engine", "PoseChecker", "make_engine"]

ENGINES: tuple[str, ...] = ("mujoco", "bullet")
"""Names :func:`make_engine` accepts (``"bullet"`` needs the ``bullet`` extra)."""


@dataclass(frozen=True)
class CollisionScene:
    """What the query object collides with, world frame (z up), metres.

    Attributes
    ----------
    pieces : mapping of str to (n, 3) float64
        Static convex pieces by name (hull points).
    concave : mapping of str to TriangleMesh, optional
        Static concave meshes collided as triangle meshes (PyBullet only).
    scan : ScanCloud, optional
        A scan; when given, each pose is checked on a height-field patch of it and ``pieces``
        and ``concave`` are ignored.
    sources_world : (k, 3) float64, optional
        The scene's liquid sources (tap outlets) for Fill.
    """

    pieces: Mapping[str, Points3] = field(default_factory=dict)
    concave: Mapping[str, TriangleMesh] | None = None
    scan: ScanCloud | None = None
    sources_world: Points3 | None = None

    @property
    def description(self) -> str:
        """How the scene is collided, in words."""
        if self.scan is not None:
            n = len(self.scan.points_world)
            return f"the scan as local height-field patches ({n:,} points)"
        if self.concave:
            return f"{len(self.concave)} concave scan meshes"
        return f"{len(self.pieces)} scene pieces"


class PoseChecker(Protocol):
    """Checks poses of one object in one scene (one compiled model, reused)."""

    def check(
        self,
        T_world_object: Pose,
        affordance: str,
        *,
        sources_world: Points3 | None = None,
        fill_opening: FillOpening | None = None,
        trajectory: Trajectory | None = None,
    ) -> PoseValidation:
        """Release the object at ``T_world_object`` (world frame), settle, hold and judge it."""
        ...

    def check_many(
        self,
        poses: Sequence[Pose],
        affordance: str,
        *,
        sources_world: Points3 | None = None,
        fill_opening: FillOpening | None = None,
        threads: int = 1,
    ) -> list[PoseValidation]:
        """Check many poses of the object, in order (MuJoCo spreads them over ``threads``)."""
        ...

    def close(self) -> None:
        """Free the engine's resources (idempotent)."""
        ...


class Engine(Protocol):
    """A physics engine: builds pose checkers."""

    @property
    def name(self) -> str:
        """``"mujoco"`` or ``"bullet"``."""
        ...

    def checker(
        self,
        scene: CollisionScene,
        object_mesh: TriangleMesh,
        *,
        density_kg_m3: float | None = None,
    ) -> PoseChecker:
        """Compile the scene with one closed query object (object frame, metres)."""
        ...


class _Closing:
    """Context-manager support and the serial ``check_many`` shared by the checkers."""

    def check(self, T_world_object: Pose, affordance: str, *, sources_world: Points3 | None = None,
              fill_opening: FillOpening | None = None,
              trajectory: Trajectory | None = None) -> PoseValidation:  # fmt: skip
        raise NotImplementedError

    def check_many(self, poses: Sequence[Pose], affordance: str, *,
                   sources_world: Points3 | None = None,
                   fill_opening: FillOpening | None = None,
                   threads: int = 1) -> list[PoseValidation]:  # fmt: skip
        return [self.check(T, affordance, sources_world=sources_world, fill_opening=fill_opening)
                for T in poses]  # fmt: skip

    def close(self) -> None:
        """Free nothing (the MuJoCo model is garbage-collected)."""

    def __enter__(self) -> _Closing:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()


class _ScanPoseChecker(_Closing):
    def __init__(self, checker: Any) -> None:
        self._checker = checker

    def check(self, T_world_object: Pose, affordance: str, *, sources_world: Points3 | None = None,
              fill_opening: FillOpening | None = None,
              trajectory: Trajectory | None = None) -> PoseValidation:  # fmt: skip
        result: PoseValidation = self._checker.check(
            T_world_object, affordance, sources_world=sources_world, fill_opening=fill_opening,
            trajectory=trajectory,
        )
        return result

    def close(self) -> None:
        self._checker.close()


class _MujocoPoseChecker(_Closing):
    def __init__(self, physics: Any, config: ValidationConfig) -> None:
        self._physics = physics
        self._config = config

    @property
    def physics(self) -> Any:
        """The compiled :class:`~afford_sim.validation.mujoco_scene.PhysicsScene` (to render it)."""
        return self._physics

    def check(self, T_world_object: Pose, affordance: str, *, sources_world: Points3 | None = None,
              fill_opening: FillOpening | None = None,
              trajectory: Trajectory | None = None) -> PoseValidation:  # fmt: skip
        from afford_sim.validation.settle import validate_pose_in

        return validate_pose_in(self._physics, T_world_object, affordance, self._config,
                                sources_world=sources_world, fill_opening=fill_opening,
                                trajectory=trajectory)  # fmt: skip

    def check_many(self, poses: Sequence[Pose], affordance: str, *,
                   sources_world: Points3 | None = None,
                   fill_opening: FillOpening | None = None,
                   threads: int = 1) -> list[PoseValidation]:  # fmt: skip
        from afford_sim.validation.batch import validate_poses_in

        return validate_poses_in(self._physics, list(poses), affordance, self._config,
                                 sources_world=sources_world, fill_opening=fill_opening,
                                 threads=threads)  # fmt: skip


class _BulletPoseChecker(_Closing):
    def __init__(self, scene: Any, config: ValidationConfig) -> None:
        self._scene = scene
        self._config = config

    def check(self, T_world_object: Pose, affordance: str, *, sources_world: Points3 | None = None,
              fill_opening: FillOpening | None = None,
              trajectory: Trajectory | None = None) -> PoseValidation:  # fmt: skip
        from afford_sim.validation.bullet import validate_pose_bullet_in

        return validate_pose_bullet_in(self._scene, T_world_object, affordance, self._config,
                                       sources_world=sources_world, fill_opening=fill_opening,
                                       trajectory=trajectory)  # fmt: skip

    def close(self) -> None:
        close = getattr(self._scene, "close", None)
        if close is not None:
            close()


@dataclass(frozen=True)
class _Engine:
    name: str
    config: ValidationConfig
    cache_dir: str | Path | None

    def checker(
        self,
        scene: CollisionScene,
        object_mesh: TriangleMesh,
        *,
        density_kg_m3: float | None = None,
    ) -> PoseChecker:
        if scene.scan is not None:
            from afford_sim.validation.scan_check import ScanChecker

            return _ScanPoseChecker(ScanChecker(scene.scan, object_mesh, self.config,
                                                engine=self.name, density_kg_m3=density_kg_m3,
                                                cache_dir=self.cache_dir))  # fmt: skip
        if self.name == "bullet":
            from afford_sim.validation.bullet_scene import build_bullet_scene

            world = build_bullet_scene(scene.pieces, object_mesh, self.config,
                                       density_kg_m3=density_kg_m3, cache_dir=self.cache_dir,
                                       concave_pieces=scene.concave)  # fmt: skip
            return _BulletPoseChecker(world, self.config)
        if scene.concave:
            raise ConfigError(
                "engine mujoco: expected convex scene pieces, found concave meshes (a scan "
                "collided as triangles); use make_engine('bullet'), or pass the scan's points "
                "as CollisionScene(scan=...) to check each pose on a height-field patch"
            )
        from afford_sim.validation.mujoco_scene import build_physics_scene

        physics = build_physics_scene(scene.pieces, object_mesh, self.config,
                                      density_kg_m3=density_kg_m3,
                                      cache_dir=self.cache_dir)  # fmt: skip
        return _MujocoPoseChecker(physics, self.config)


def make_engine(
    name: str = "mujoco",
    config: ValidationConfig | None = None,
    *,
    cache_dir: str | Path | None = None,
) -> Engine:
    """Return the physics engine ``name`` (``"mujoco"`` or ``"bullet"``).

    Parameters
    ----------
    name : {"mujoco", "bullet"}
        The engine. PyBullet needs the ``bullet`` extra; its absence is reported here, before
        any work.
    config : ValidationConfig, optional
        Tolerances and physics settings of every check.
    cache_dir : str or Path, optional
        Cache of the query objects' convex decompositions.

    Raises
    ------
    ConfigError
        An unknown engine name.
    DependencyNotInstalled
        ``"bullet"`` without pybullet installed.
    """
    if name not in ENGINES:
        raise ConfigError(
            f"engine: expected one of {', '.join(ENGINES)}, found {name!r}; pick one of those"
        )
    if name == "bullet":
        from afford_sim.validation.bullet_scene import require_pybullet

        require_pybullet()
    return _Engine(name, config or ValidationConfig(), cache_dir)
