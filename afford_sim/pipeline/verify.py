"""The verify stage: release each detected object at its pose in physics and judge it.

:func:`verify` takes the library's own types: :class:`~afford_sim.descriptors.detection.Detection`
objects straight from the detectors, or :class:`CheckRequest` for poses that come from elsewhere
(a detections file, an agent, another method), and returns one :class:`Verdict` per request, in
order. One model is compiled per distinct object and reused for every pose of it
(:meth:`afford_sim.validation.engine.Engine.checker`). Which kinds physics can judge, and what
they need (a support, a hook, a liquid source), is :data:`afford_sim.kinds.KINDS`.
"""

from __future__ import annotations

import os
import threading
from collections import deque
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from afford_sim._checks import check_pose
from afford_sim._typing import Points3, Pose
from afford_sim.errors import AffordSimError, ConfigError, InputFileError
from afford_sim.geometry.mesh import TriangleMesh
from afford_sim.kinds import checkable_kind
from afford_sim.validation.engine import CollisionScene, Engine, PoseChecker
from afford_sim.validation.result import VERDICTS, PoseValidation

if TYPE_CHECKING:
    from afford_sim.descriptors.detection import Detection
    from afford_sim.validation.criteria import FillOpening
    from afford_sim.validation.trajectory import Trajectory

__all__ = ["CheckRequest", "Verdict", "retyped", "summarise", "verify"]


@dataclass(frozen=True)
class CheckRequest:
    """One pose to check.

    Attributes
    ----------
    affordance : str
        ``"Place"``, ``"Hang"`` or ``"Fill"`` (optionally ``"-<object>"``).
    object_name : str
        A library object (:func:`afford_sim.scenes.build_object`), or a label for ``object_mesh``.
    T_world_object : (4, 4) float64
        Predicted pose, world frame (z up), metres.
    object_mesh : TriangleMesh, optional
        A closed mesh (object frame, metres) instead of the library object.
    mesh_key : str, optional
        Identity of ``object_mesh`` (e.g. its path): requests with the same key share a model.
    density_kg_m3 : float, optional
        Object density; the library object's, or ``ValidationConfig.density_kg_m3``, if absent.
    source : (3,) or (k, 3) float64, optional
        Liquid source(s) for a Fill, world frame; the scene's tap outlets if absent.
    """

    affordance: str
    object_name: str
    T_world_object: Pose
    object_mesh: TriangleMesh | None = None
    mesh_key: str | None = None
    density_kg_m3: float | None = None
    source: Points3 | None = None

    @classmethod
    def from_detection(cls, detection: Detection) -> CheckRequest:
        """Return the check of one detection (its library object at its pose)."""
        return cls(detection.affordance, detection.object_name, detection.T_world_object)


@dataclass(frozen=True)
class Verdict:
    """The physics verdict of one request.

    Attributes
    ----------
    index : int
        Position of the request in the input.
    affordance, object_name : str
        As requested.
    validation : PoseValidation
        The check's outcome (``validation.verdict``: stable, unstable, penetrating, ...).
    """

    index: int
    affordance: str
    object_name: str
    validation: PoseValidation

    @property
    def verdict(self) -> str:
        """The verdict word (``"stable"``, ``"unstable"``, ...)."""
        return self.validation.verdict

    def to_dict(self) -> dict[str, Any]:
        """Return the entry of a verdicts file (schema ``afford_sim.verdicts/1``)."""
        return {"index": self.index, "affordance": self.affordance, "object": self.object_name,
                **self.validation.to_dict()}  # fmt: skip


def summarise(verdicts: Sequence[Verdict] | Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Count verdicts per verdict word and per affordance."""
    by_verdict = dict.fromkeys(VERDICTS, 0)
    by_affordance: dict[str, dict[str, int]] = {}
    for v in verdicts:
        if isinstance(v, Verdict):
            word, aff = v.verdict, v.affordance
        else:
            word, aff = v["verdict"], v["affordance"]
        by_verdict[word] += 1
        counts = by_affordance.setdefault(aff, dict.fromkeys(VERDICTS, 0))
        counts[word] += 1
    return {"n": len(verdicts), "by_verdict": by_verdict, "by_affordance": by_affordance}


def retyped(err: AffordSimError, message: str) -> AffordSimError:
    """Return an error of the type of ``err`` with a new message, on one line."""
    message = " ".join(message.split())
    new: AffordSimError
    try:
        if isinstance(err, InputFileError):
            new = type(err)(message, path=err.path)
        else:
            new = type(err)(message)
    except TypeError:  # an unusual constructor: fall back on the base class
        new = AffordSimError(message)
    return new


def _library_object(name: str) -> tuple[TriangleMesh, float | None, FillOpening | None]:
    """Mesh, density and opening (its ``"cavity"`` part) of a library object."""
    from afford_sim.scenes import build_object, object_spec
    from afford_sim.validation.criteria import FillOpening

    spec = object_spec(name)
    part = spec.parts.get("cavity")
    opening = None if part is None else FillOpening(np.asarray(part.center, float), part.radius)
    return build_object(name), spec.density_kg_m3, opening


@dataclass
class _Model:
    checker: PoseChecker
    opening: FillOpening | None


def _model(request: CheckRequest, scene: CollisionScene, engine: Engine) -> _Model:
    if request.object_mesh is not None:  # a user's mesh: the rim is estimated from its shape
        return _Model(engine.checker(scene, request.object_mesh,
                                     density_kg_m3=request.density_kg_m3), None)  # fmt: skip
    mesh, density, opening = _library_object(request.object_name)
    rho = request.density_kg_m3 if request.density_kg_m3 is not None else density
    return _Model(engine.checker(scene, mesh, density_kg_m3=rho), opening)


def verify(
    requests: Iterable[CheckRequest | Detection],
    scene: CollisionScene,
    engine: Engine,
    *,
    on_verdict: Callable[[Verdict], None] | None = None,
    trajectories: dict[int, Trajectory] | None = None,
    threads: int = 1,
) -> list[Verdict]:
    """Check every request in order; ``on_verdict`` sees each verdict as it is computed.

    Parameters
    ----------
    requests : iterable of CheckRequest or Detection
        The poses. An iterable that raises part-way (a file entry that does not parse) stops
        the run with the verdicts before it already passed to ``on_verdict``.
    scene : CollisionScene
        What the objects collide with, and the scene's liquid sources.
    engine : Engine
        From :func:`afford_sim.validation.engine.make_engine`.
    on_verdict : callable, optional
        Called with each verdict as soon as it exists (write it, count it, show progress).
    trajectories : dict, optional
        When given, the object's pose over simulation time of request ``i`` is recorded into
        ``trajectories[i]`` (an :class:`~afford_sim.validation.Trajectory`).
    threads : int
        Checks run at once (0: one per CPU core). MuJoCo releases the GIL inside ``mj_step``,
        most of a check's time, so threads scale; each thread compiles its own models and every
        check starts from a reset state, so the verdicts, their order and ``on_verdict``'s calls
        equal the serial run's. PyBullet does not release the GIL: with it, checks run serially.

    Raises
    ------
    AffordSimError
        Of the type of the underlying problem, its message naming the request index.
    """
    from afford_sim.descriptors.detection import Detection

    if isinstance(threads, bool) or not isinstance(threads, int) or threads < 0:
        raise ConfigError(f"threads: expected an integer >= 0 (0: one per core), found {threads!r}")
    n_threads = max(1, threads or (os.cpu_count() or 1))
    if engine.name != "mujoco":
        n_threads = 1

    def as_request(item: CheckRequest | Detection) -> CheckRequest:
        return CheckRequest.from_detection(item) if isinstance(item, Detection) else item

    verdicts: list[Verdict] = []

    def deliver(verdict: Verdict) -> None:
        verdicts.append(verdict)
        if on_verdict is not None:
            on_verdict(verdict)

    if n_threads == 1:
        models: dict[tuple[str, str], _Model] = {}
        try:
            for i, item in enumerate(requests):
                deliver(_check_one(i, as_request(item), scene, engine, models, trajectories))
        finally:
            for m in models.values():
                m.checker.close()
    else:
        _verify_threaded(requests, as_request, scene, engine, trajectories, n_threads, deliver)
    return verdicts


_LOOKAHEAD = 16
"""Checks in flight or queued per thread while the oldest is awaited (its verdict is delivered
first): a long check (the hat's 1.2 s among 0.1 s ones) then no longer idles the other threads,
as it did with 2 (0.36 s of the demo's 3.2 s of physics, timed ad hoc per check)."""


def _verify_threaded(
    requests: Iterable[CheckRequest | Detection],
    as_request: Callable[[Any], CheckRequest],
    scene: CollisionScene,
    engine: Engine,
    trajectories: dict[int, Trajectory] | None,
    n_threads: int,
    deliver: Callable[[Verdict], None],
) -> None:
    """:func:`verify` on a thread pool: per-thread models, verdicts delivered in input order."""
    local = threading.local()
    caches: list[dict[tuple[str, str], _Model]] = []
    lock = threading.Lock()

    def run(i: int, req: CheckRequest) -> Verdict:
        models = getattr(local, "models", None)
        if models is None:
            models = local.models = {}
            with lock:
                caches.append(models)
        return _check_one(i, req, scene, engine, models, trajectories)

    pending: deque[Future[Verdict]] = deque()
    try:
        with ThreadPoolExecutor(n_threads, thread_name_prefix="afford-sim-verify") as pool:
            try:
                for i, item in enumerate(requests):
                    pending.append(pool.submit(run, i, as_request(item)))
                    while pending and (pending[0].done() or len(pending) > _LOOKAHEAD * n_threads):
                        verdict = pending[0].result()  # a failed check raises while still queued
                        pending.popleft()
                        deliver(verdict)
            finally:  # a request that does not parse: the verdicts before it still count
                while pending:
                    future = pending.popleft()
                    try:
                        verdict = future.result()
                    except BaseException:
                        for rest in pending:
                            rest.cancel()
                        raise
                    deliver(verdict)
    finally:
        for models in caches:
            for m in models.values():
                m.checker.close()


def _check_one(
    i: int,
    req: CheckRequest,
    scene: CollisionScene,
    engine: Engine,
    models: dict[tuple[str, str], _Model],
    trajectories: dict[int, Trajectory] | None,
) -> Verdict:
    try:
        T = check_pose(req.T_world_object, "pose")
        checkable_kind(req.affordance)
        key = ("mesh", req.mesh_key or str(id(req.object_mesh))) if req.object_mesh is not None \
            else ("name", req.object_name)  # fmt: skip
        if key not in models:
            models[key] = _model(req, scene, engine)
        model = models[key]
        trajectory = None
        if trajectories is not None:
            from afford_sim.validation.trajectory import Trajectory

            trajectory = trajectories[i] = Trajectory()
        source = scene.sources_world if req.source is None else req.source
        result = model.checker.check(T, req.affordance, sources_world=source,
                                     fill_opening=model.opening, trajectory=trajectory)  # fmt: skip
    except AffordSimError as err:
        raise retyped(err, f"detection {i} ({req.object_name}): {err}") from err
    return Verdict(i, req.affordance, req.object_name, result)
