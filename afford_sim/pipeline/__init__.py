"""The main job's home: ``load_scene -> prepare -> detect -> verify -> report``.

Each stage takes and returns the library's own types, so the demo, the CLI commands, the gym env,
the batch runner and the evaluation scripts compose the same functions:

>>> import numpy as np                                                        # doctest: +SKIP
>>> from afford_sim.pipeline import load_scene, prepare, library_descriptor, detect, verify
>>> from afford_sim.validation.engine import make_engine
>>> scene = load_scene("table.pcd", np.random.default_rng(0), 300)
>>> prepared = prepare(scene)
>>> result = detect(prepared, library_descriptor())
>>> verdicts = verify(result.detections[:8], scene.collision(), make_engine("mujoco"))

- :func:`~afford_sim.pipeline.scene.load_scene` ->
  :class:`~afford_sim.pipeline.scene.ObservedScene`
- :func:`~afford_sim.pipeline.detect.prepare` -> :class:`~afford_sim.pipeline.detect.PreparedScene`
- :func:`~afford_sim.pipeline.detect.detect` ->
  :class:`~afford_sim.descriptors.detection.DetectionResult`
- :func:`~afford_sim.pipeline.verify.verify` -> list of :class:`~afford_sim.pipeline.verify.Verdict`
- :mod:`~afford_sim.pipeline.report`: the demo's files; :mod:`~afford_sim.pipeline.batch`: one
  unit of a batch run (``afford-sim batch``, :mod:`afford_sim.jobs`).

Importing this package imports numpy only; the stages import what they need when they run.
"""

from afford_sim.pipeline.detect import PreparedScene
from afford_sim.pipeline.detect import choose_checks
from afford_sim.pipeline.detect import detect
from afford_sim.pipeline.detect import library_descriptor
from afford_sim.pipeline.detect import prepare
from afford_sim.pipeline.scene import ObservedScene
from afford_sim.pipeline.scene import load_scene
from afford_sim.pipeline.verify import CheckRequest
from afford_sim.pipeline.verify import Verdict
from afford_sim.pipeline.verify import summarise
from afford_sim.pipeline.verify import verify

__all__ = [
    "CheckRequest",
    "ObservedScene",
    "PreparedScene",
    "Verdict",
    "choose_checks",
    "detect",
    "library_descriptor",
    "load_scene",
    "prepare",
    "summarise",
    "verify",
]
