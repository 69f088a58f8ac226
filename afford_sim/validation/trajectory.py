"""Optional recording of the object's motion during a pose check (for logging and plots).

A :class:`Trajectory` passed to :func:`~afford_sim.validation.settle.validate_pose_in` (or its
PyBullet twin) is filled with the object's pose every ``every_s`` of simulated time, from the
release at ``t = 0`` (the lifted start pose) through the settle and hold phases to the final
pose of the verdict. Recording only splits the engine's stepping at the sample times: the
simulation, and so the verdict, is the same with or without it. Without a trajectory
(``None``, the default) nothing is wrapped and nothing is recorded.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from afford_sim._typing import Array, Points3, Pose, Poses, Vector3
from afford_sim.errors import ConfigError
from afford_sim.validation.config import ValidationConfig

if TYPE_CHECKING:
    from afford_sim.validation.criteria import ContactForce
    from afford_sim.validation.protocol import Simulation

__all__ = ["Trajectory"]


@dataclass
class Trajectory:
    """The object's poses over simulated time, filled by a pose check (mutable).

    Attributes
    ----------
    times_s : list of float
        Simulated time of each sample, seconds from the release (0: the lifted start),
        strictly increasing.
    poses : list of (4, 4) float64
        ``T_world_object`` at each sample, world frame, metres.
    every_s : float
        Sampling interval of simulated time, seconds (rounded to whole timesteps, at least
        one). The final pose is always recorded, at whatever time the check ended.

    Notes
    -----
    A check clears the lists before it records. A ``"penetrating"`` or ``"invalid"`` start is
    not simulated and leaves both lists empty.
    """

    times_s: list[float] = field(default_factory=list)
    poses: list[Pose] = field(default_factory=list)
    every_s: float = 0.02

    def __post_init__(self) -> None:
        if not (isinstance(self.every_s, int | float) and math.isfinite(self.every_s)
                and self.every_s > 0):  # fmt: skip
            raise ConfigError(
                f"Trajectory.every_s: expected a finite interval > 0 s, found {self.every_s!r}; "
                "0.02 s (50 samples per simulated second) is a good default"
            )

    def __len__(self) -> int:
        return len(self.times_s)

    def clear(self) -> None:
        """Forget every sample (``every_s`` stays)."""
        self.times_s.clear()
        self.poses.clear()

    def append(self, time_s: float, T_world_object: Pose) -> None:
        """Record one sample (a copy of the pose)."""
        self.times_s.append(float(time_s))
        self.poses.append(np.array(T_world_object, dtype=np.float64, copy=True))

    def as_arrays(self) -> tuple[Array, Poses]:
        """Return the samples as arrays.

        Returns
        -------
        times_s : (k,) float64
            Simulated times, seconds from the release.
        poses : (k, 4, 4) float64
            ``T_world_object`` at each time (world frame, metres); ``(0, 4, 4)`` when empty.
        """
        times = np.asarray(self.times_s, dtype=np.float64).reshape(-1)
        poses = np.stack(self.poses) if self.poses else np.zeros((0, 4, 4), dtype=np.float64)
        return times, poses


class RecordingSimulation:
    """An :class:`~afford_sim.validation.protocol.Simulation` wrapper that samples the pose.

    It forwards every call to the wrapped engine and splits :meth:`step` at the sample times,
    so the wrapped engine advances by the same timesteps in the same order (both engines step
    one timestep at a time, so the motion, and the verdict, is unchanged).
    """

    def __init__(
        self, engine: Simulation, trajectory: Trajectory, config: ValidationConfig
    ) -> None:
        self._engine = engine
        self._trajectory = trajectory
        self._dt = config.timestep_s
        self._every = config.steps(trajectory.every_s)
        self._count = 0
        trajectory.clear()
        trajectory.append(0.0, engine.object_pose())

    def step(self, n: int) -> None:
        """Advance ``n`` timesteps, recording the pose at every multiple of ``every_s``."""
        while n > 0:
            m = min(n, self._every - self._count % self._every)
            self._engine.step(m)
            self._count += m
            n -= m
            if self._count % self._every == 0:
                self._record()

    def finish(self) -> None:
        """Record the final pose unless the last sample already is it."""
        if self._count > 0 and self._count % self._every != 0:
            self._record()

    @property
    def mass_kg(self) -> float:
        """The wrapped engine's object mass, kilograms."""
        return self._engine.mass_kg

    @property
    def points_object(self) -> Points3:
        """The wrapped engine's object collision vertices, object frame, metres."""
        return self._engine.points_object

    @property
    def symmetry_axes(self) -> Points3:
        """The wrapped engine's object symmetry axes, object frame."""
        return self._engine.symmetry_axes

    def set_pose(self, T_world_object: Pose) -> None:
        """Pose the wrapped engine's object (not recorded: the protocol poses before release)."""
        self._engine.set_pose(T_world_object)

    def object_pose(self) -> Pose:
        """Return the wrapped engine's object pose."""
        return self._engine.object_pose()

    def centre_of_mass(self) -> Vector3:
        """Return the wrapped engine's centre of mass."""
        return self._engine.centre_of_mass()

    def penetration(self) -> tuple[float, float]:
        """Return the wrapped engine's penetration depths."""
        return self._engine.penetration()

    def contact_forces(self) -> list[ContactForce]:
        """Return the wrapped engine's contacts and forces."""
        return self._engine.contact_forces()

    def velocities(self) -> tuple[float, float]:
        """Return the wrapped engine's speeds."""
        return self._engine.velocities()

    def divergence(self, config: ValidationConfig) -> str:
        """Return the wrapped engine's divergence message."""
        return self._engine.divergence(config)

    def touching(self) -> tuple[str, ...]:
        """Return the geoms the wrapped engine says are touching."""
        return self._engine.touching()

    def standing_on(self, T_world_object: Pose, config: ValidationConfig) -> str:
        """Return the wrapped engine's answer."""
        return self._engine.standing_on(T_world_object, config)

    def scene_below(self, origins_world: Points3, max_distance_m: float) -> Array:
        """Return the wrapped engine's distances down to the scene."""
        return self._engine.scene_below(origins_world, max_distance_m)

    def _record(self) -> None:
        self._trajectory.append(self._count * self._dt, self._engine.object_pose())
