"""The PyBullet world of a pose check: static convex scene pieces and one free object.

Split from :mod:`afford_sim.validation.bullet` (which re-exports everything here and holds the
check itself); see there for how the model differs from MuJoCo's.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from pathlib import Path
from types import ModuleType, TracebackType

import numpy as np

from afford_sim._checks import check_points
from afford_sim._typing import Points3, Pose
from afford_sim.errors import ConfigError, DependencyNotInstalled, SimulationError
from afford_sim.geometry.mesh import TriangleMesh
from afford_sim.geometry.rotations import matrix_to_quat, quat_to_matrix
from afford_sim.validation.config import ValidationConfig
from afford_sim.validation.rigid_body import collision_pieces, mass_properties, object_symmetry
from afford_sim.validation.support import SceneHulls

__all__ = ["CONTACT_MARGIN_M", "BulletScene", "build_bullet_scene", "require_pybullet"]

log = logging.getLogger(__name__)

CONTACT_MARGIN_M = 0.002
"""Distance under which closest points count as touching (Bullet's contact processing margin is
of this order); not a validation tolerance, only the range of ``getClosestPoints`` queries."""


_AWAY_M = 1000.0
"""How far up the object is moved while rays are cast under it, metres."""
_COLLISION_MARGIN_M = 1e-4
"""Bullet pads every convex shape by its collision margin (default 1 mm); a thin pad keeps the
contact geometry within 0.2 mm of MuJoCo's, and :meth:`BulletScene.closest` adds both pads back
so its distances are those between the true surfaces."""



def _obj_text(pieces: list[Points3]) -> str:
    """Wavefront OBJ of convex pieces: one object (``o``) per piece, its hull's triangles."""
    from scipy.spatial import ConvexHull

    out, offset = [], 1
    for k, v in enumerate(pieces):
        faces = ConvexHull(v).simplices + offset
        out.append(f"o piece{k}\n")
        out.extend(f"v {x:.9g} {y:.9g} {z:.9g}\n" for x, y, z in v)
        out.extend(f"f {a} {b} {c}\n" for a, b, c in faces)
        offset += len(v)
    return "".join(out)


def _create_object(p: ModuleType, client: int, pieces: list[Points3], mass_kg: float) -> int:
    """Create the object as one rigid body whose collision is a compound of all its pieces.

    The pieces (inertial frame, metres) go to PyBullet as one OBJ file with an object per
    piece, which it reads as a compound of convex hulls, of any number (the file is deleted
    once read). The two other ways drop shapes without a word: ``createMultiBody`` keeps 127
    links (one piece per link lost every piece past the 128th: a 278-piece cap lost half its
    rim and tipped 5.8 deg on a flat floor where MuJoCo held it level) and
    ``createCollisionShapeArray`` keeps 16 shapes; a URDF takes any number, but its hulls keep
    a 1 mm collision margin that ``changeDynamics`` cannot thin. Every piece's presence is
    checked.
    """
    import tempfile

    with tempfile.TemporaryDirectory(prefix="afford-sim-bullet-") as tmp:
        path = Path(tmp) / "object.obj"
        path.write_text(_obj_text(pieces), encoding="ascii")
        shape = p.createCollisionShape(p.GEOM_MESH, fileName=str(path), physicsClientId=client)
    if shape < 0:
        raise SimulationError(
            f"PyBullet rejected the object's {len(pieces)} convex pieces; check the mesh"
        )
    body = int(p.createMultiBody(mass_kg, shape, -1, physicsClientId=client))
    kept = len(p.getCollisionShapeData(body, -1, physicsClientId=client))
    if kept != len(pieces):
        raise SimulationError(
            f"PyBullet kept {kept} of the object's {len(pieces)} convex pieces; expected all"
        )
    return body


def require_pybullet() -> ModuleType:
    """Return the ``pybullet`` module.

    Raises
    ------
    DependencyNotInstalled
        If pybullet is not installed; the message gives the pip line.
    """
    try:
        import pybullet
    except ImportError as err:
        raise DependencyNotInstalled(
            "the bullet engine needs pybullet, which is not installed; run "
            '`pip install "afford-sim[bullet]"` (or `pip install "pybullet>=3.2.7"`)'
        ) from err
    return pybullet


def _wxyz_to_xyzw(q: np.ndarray) -> list[float]:
    return [float(q[1]), float(q[2]), float(q[3]), float(q[0])]


class BulletScene:
    """A PyBullet world holding static scene pieces and one free query object.

    Attributes
    ----------
    client : int
        The ``p.DIRECT`` physics client id.
    body : int
        Body id of the free object.
    scene_bodies : dict of int to str
        Body id -> name of each static scene piece.
    mass_kg : float
        Object mass, kilograms.
    com_object : (3,) float64
        Centre of mass in the object frame (the body's link frame is at the centre of mass, on
        the principal axes; :meth:`set_pose` and :meth:`object_pose` convert).
    points_object : (n, 3) float64
        Vertices of the object's collision pieces, object frame, metres.
    surface_names : frozenset of str
        Scene pieces that are scanned surfaces (the concave meshes): a pose starting in them
        is lifted out instead of being ``"penetrating"``.
    """

    def __init__(
        self,
        p: ModuleType,
        client: int,
        body: int,
        scene_bodies: dict[int, str],
        mass_kg: float,
        T_object_inertial: Pose,
        points_object: Points3,
        pieces_world: Mapping[str, Points3] | None = None,
        surface_names: frozenset[str] = frozenset(),
        symmetry_axes: Points3 | None = None,
    ) -> None:
        self.p = p
        self.symmetry_axes = np.zeros((0, 3)) if symmetry_axes is None else symmetry_axes
        self.client = client
        self.body = body
        self.scene_bodies = scene_bodies
        self.mass_kg = mass_kg
        self._T_object_inertial = T_object_inertial
        self._T_inertial_object = np.linalg.inv(T_object_inertial)
        self.points_object = points_object
        self.pieces_world: Mapping[str, Points3] = dict(pieces_world or {})
        self.surface_names = surface_names
        self._hulls: SceneHulls | None = None

    @property
    def com_object(self) -> np.ndarray:
        """Centre of mass of the object, object frame, metres."""
        return np.asarray(self._T_object_inertial[:3, 3], dtype=np.float64)

    @property
    def hulls(self) -> SceneHulls:
        """Face planes of the scene pieces for support inference (built on first use).

        Concave pieces (``concave_pieces``) enter as their convex hulls, so an inferred
        support may be one whose hull, not its surface, lies below or nearest.
        """
        if self._hulls is None:
            self._hulls = SceneHulls.from_pieces(self.pieces_world)
        return self._hulls

    def __enter__(self) -> BulletScene:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    def close(self) -> None:
        """Disconnect the physics client (idempotent)."""
        if self.client >= 0 and self.p.isConnected(self.client):
            self.p.disconnect(self.client)
        self.client = -1

    def set_pose(self, T_world_object: Pose) -> None:
        """Put the object at ``T_world_object`` at rest."""
        T_wi = T_world_object @ self._T_object_inertial
        self.p.resetBasePositionAndOrientation(
            self.body, T_wi[:3, 3].tolist(), _wxyz_to_xyzw(matrix_to_quat(T_wi[:3, :3])),
            physicsClientId=self.client,
        )  # fmt: skip
        self.p.resetBaseVelocity(self.body, [0, 0, 0], [0, 0, 0], physicsClientId=self.client)

    def object_pose(self) -> Pose:
        """Return ``T_world_object`` of the current state, (4, 4) float64."""
        pos, xyzw = self.p.getBasePositionAndOrientation(self.body, physicsClientId=self.client)
        q = np.array([xyzw[3], xyzw[0], xyzw[1], xyzw[2]], dtype=np.float64)
        T_wi = np.eye(4)
        norm = float(np.linalg.norm(q))
        T_wi[:3, :3] = quat_to_matrix(q / norm) if norm > 0 else np.full((3, 3), np.nan)
        T_wi[:3, 3] = pos
        return T_wi @ self._T_inertial_object

    def velocities(self) -> tuple[float, float]:
        """Linear (m/s) and angular (rad/s) speed of the object."""
        lin, ang = self.p.getBaseVelocity(self.body, physicsClientId=self.client)
        return float(np.linalg.norm(lin)), float(np.linalg.norm(ang))

    def step(self, n: int) -> None:
        """Advance ``n`` steps."""
        for _ in range(n):
            self.p.stepSimulation(physicsClientId=self.client)

    def contacts(self) -> list[tuple[str, np.ndarray, np.ndarray]]:
        """Return the contacts of the last step: (scene name, point, force on the object).

        The point is on the scene piece (world frame, metres); the force is the whole contact
        force the piece exerts on the object, normal and friction (world frame, newtons).
        """
        out = []
        for c in self.p.getContactPoints(bodyA=self.body, physicsClientId=self.client):
            name = self.scene_bodies.get(int(c[2]))
            if name is None:
                continue
            # c[7]: normal on B (scene) towards A (object), c[9] its force; c[10]-c[13]: the
            # two friction forces and directions, given for the body of the lower id (measured:
            # with this sign a box at rest on a slope, or squeezed between two pieces, gets
            # contact forces summing to its weight, straight up, whichever body came first)
            friction = float(c[10]) * np.array(c[11]) + float(c[12]) * np.array(c[13])
            sign = 1.0 if self.body < int(c[2]) else -1.0
            force = float(c[9]) * np.array(c[7]) + sign * friction
            out.append((name, np.array(c[6], dtype=np.float64), force.astype(np.float64)))
        return out

    def scene_below(self, origins_world: np.ndarray, max_distance_m: float) -> np.ndarray:
        """Distance straight down from each (m, 3) origin to a scene body, metres (inf: none).

        The object is moved out of the rays' way while they are cast (a ray cast cannot skip
        a body), then put back with its velocity.
        """
        p, c = self.p, self.client
        origins = np.asarray(origins_world, dtype=np.float64).reshape(-1, 3)
        out = np.full(len(origins), np.inf)
        if not len(origins):
            return out
        pos, orn = p.getBasePositionAndOrientation(self.body, physicsClientId=c)
        lin, ang = p.getBaseVelocity(self.body, physicsClientId=c)
        p.resetBasePositionAndOrientation(self.body, [pos[0], pos[1], pos[2] + _AWAY_M], orn,
                                          physicsClientId=c)  # fmt: skip
        try:
            ends = origins - np.array([0.0, 0.0, max_distance_m])
            hits = p.rayTestBatch(origins.tolist(), ends.tolist(), physicsClientId=c)
        finally:
            p.resetBasePositionAndOrientation(self.body, pos, orn, physicsClientId=c)
            p.resetBaseVelocity(self.body, lin, ang, physicsClientId=c)
        for i, hit in enumerate(hits):
            if int(hit[0]) in self.scene_bodies:
                out[i] = float(hit[2]) * max_distance_m
        return out

    def closest(self, distance_m: float) -> list[tuple[str, float, float, float]]:
        """Return the scene points within ``distance_m`` of the object.

        Each is (scene name, signed distance, contact z, z of the normal pushing on the object).
        """
        out = []
        for bid, name in self.scene_bodies.items():
            for c in self.p.getClosestPoints(self.body, bid, distance_m,
                                             physicsClientId=self.client):  # fmt: skip
                # c[7]: normal on B (scene) pointing towards A (object)
                distance = float(c[8]) + 2.0 * _COLLISION_MARGIN_M
                out.append((name, distance, float(c[5][2]), float(c[7][2])))
        return out


def build_bullet_scene(
    pieces_world: Mapping[str, Points3],
    object_mesh: TriangleMesh,
    config: ValidationConfig | None = None,
    *,
    density_kg_m3: float | None = None,
    cache_dir: str | Path | None = None,
    concave_pieces: Mapping[str, TriangleMesh] | None = None,
) -> BulletScene:
    """Build the PyBullet world of a scene and a query object.

    Parameters
    ----------
    pieces_world : mapping of str to (n, 3) float64
        Static convex scene pieces by name, world frame, metres.
    object_mesh : TriangleMesh
        Closed query object in its object frame, metres.
    config : ValidationConfig, optional
        Physics settings.
    density_kg_m3 : float, optional
        Object density; ``config.density_kg_m3`` by default.
    cache_dir : str or Path, optional
        Cache of convex decompositions.
    concave_pieces : mapping of str to TriangleMesh, optional
        Static concave meshes (world frame), collided as triangle meshes: scanned surfaces
        (a pose starting in them is lifted out, not ``"penetrating"``).

    Returns
    -------
    scene : BulletScene
        The world with the object at the origin.

    Raises
    ------
    DependencyNotInstalled
        Without pybullet.
    ShapeError
        Bad piece arrays or an object with no volume.
    ConfigError
        A non-positive density.
    SimulationError
        If PyBullet rejects a collision shape.
    """
    p = require_pybullet()
    config = config or ValidationConfig()
    density = config.density_kg_m3 if density_kg_m3 is None else float(density_kg_m3)
    if not (np.isfinite(density) and density > 0):
        raise ConfigError(
            f"density_kg_m3: expected a finite density > 0 kg/m^3, found {density_kg_m3!r}; "
            "water is 1000, ceramic about 2400"
        )
    pieces = {str(n): check_points(v, f"pieces_world[{n!r}]", min_count=4)
              for n, v in pieces_world.items()}  # fmt: skip
    mass, com, inertia = mass_properties(object_mesh, density)
    object_pieces = collision_pieces(object_mesh, config, cache_dir)
    evals, evecs = np.linalg.eigh(0.5 * (inertia + inertia.T))
    if np.linalg.det(evecs) < 0:
        evecs[:, 0] *= -1.0
    T_object_inertial = np.eye(4)
    T_object_inertial[:3, :3], T_object_inertial[:3, 3] = evecs, com
    T_inertial_object = np.linalg.inv(T_object_inertial)

    client = p.connect(p.DIRECT)
    try:
        p.setGravity(0, 0, -9.81, physicsClientId=client)
        p.setPhysicsEngineParameter(fixedTimeStep=config.timestep_s, numSubSteps=0,
                                    numSolverIterations=100, physicsClientId=client)  # fmt: skip
        lateral, spinning, rolling = config.friction
        scene_bodies: dict[int, str] = {}

        def add_static(name: str, shape: int) -> None:
            if shape < 0:
                raise SimulationError(
                    f"PyBullet rejected the collision shape of scene piece {name!r}; check "
                    "that it spans a volume"
                )
            bid = p.createMultiBody(0.0, shape, -1, physicsClientId=client)
            p.changeDynamics(bid, -1, lateralFriction=lateral, spinningFriction=spinning,
                             rollingFriction=rolling, collisionMargin=_COLLISION_MARGIN_M,
                             physicsClientId=client)  # fmt: skip
            scene_bodies[bid] = name

        for name, verts in pieces.items():
            add_static(name, p.createCollisionShape(p.GEOM_MESH, vertices=verts.tolist(),
                                                    physicsClientId=client))  # fmt: skip
        for name, mesh in (concave_pieces or {}).items():
            add_static(name, p.createCollisionShape(
                p.GEOM_MESH, vertices=mesh.vertices.tolist(), indices=mesh.faces.ravel().tolist(),
                flags=p.GEOM_FORCE_CONCAVE_TRIMESH, physicsClientId=client))  # fmt: skip
        local = [v @ T_inertial_object[:3, :3].T + T_inertial_object[:3, 3] for v in object_pieces]
        body = _create_object(p, client, local, mass)
        p.changeDynamics(body, -1, lateralFriction=lateral, spinningFriction=spinning,
                         rollingFriction=rolling, collisionMargin=_COLLISION_MARGIN_M,
                         physicsClientId=client)  # fmt: skip
        p.changeDynamics(
            body, -1, localInertiaDiagonal=np.maximum(evals, 1e-12).tolist(),
            linearDamping=0.0, angularDamping=0.0, physicsClientId=client,
        )  # fmt: skip
    except BaseException:
        p.disconnect(client)
        raise
    points = np.concatenate(object_pieces)
    hull_pieces = {**pieces, **{n: m.vertices for n, m in (concave_pieces or {}).items()}}
    return BulletScene(p, client, body, scene_bodies, mass, T_object_inertial, points,
                       hull_pieces, frozenset(concave_pieces or {}),
                       object_symmetry(object_mesh))  # fmt: skip


