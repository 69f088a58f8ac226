"""CoACD in a child process, so that its assertion failures cannot abort ours.

CoACD 1.0 aborts the whole process (a C++ ``assert``, SIGABRT) on some inputs: the library's
``hat`` dies in ``TriangleIntersects::isect2`` (``Assertion d0 != d1``) with every seed. A crash
of a library must not end a validation run and lose its verdicts, so each decomposition runs in a
fresh interpreter (``python -m afford_sim.validation._coacd_runner``, mesh in and pieces out as
npz over pipes; not multiprocessing, whose spawn re-runs an unguarded ``__main__`` script). When
the child dies, the next attempt of :data:`ATTEMPTS` is tried (manifold preprocessing off, then
the vertices moved by a seeded 1 micrometre jitter, far below any physical tolerance), and when
all fail, :class:`~afford_sim.errors.SimulationError` names the mesh and what was tried.
"""

from __future__ import annotations

import logging
import subprocess
import sys
from typing import Any

import numpy as np
from numpy.typing import NDArray

from afford_sim._typing import Array
from afford_sim.errors import SimulationError

__all__ = ["ATTEMPTS", "run_coacd_isolated"]

log = logging.getLogger(__name__)

ATTEMPTS: tuple[tuple[str, dict[str, Any], float], ...] = (
    ("default", {}, 0.0),
    ("preprocess off", {"preprocess_mode": "off"}, 0.0),
    ("1 um vertex jitter", {}, 1e-6),
)
"""(label, extra CoACD keywords, vertex jitter in metres) tried in order."""


def _serve() -> None:
    """Child side: read the mesh and settings from stdin, write the pieces to stdout (npz)."""
    import io
    import json
    import os

    import coacd

    # CoACD's assertion message on a crash is expected and handled by the parent: keep it quiet
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 2)
    with np.load(io.BytesIO(sys.stdin.buffer.read())) as data:
        vertices, faces = data["vertices"], data["faces"]
        kwargs = json.loads(str(data["kwargs"]))
    coacd.set_log_level("error")
    parts = coacd.run_coacd(coacd.Mesh(vertices, faces), **kwargs)
    out = io.BytesIO()
    np.savez(out, *[np.asarray(v, dtype=np.float64) for v, _ in parts])
    sys.stdout.buffer.write(out.getvalue())


def _attempt(
    vertices: Array, faces: NDArray[np.integer], kwargs: dict[str, Any]
) -> list[Array] | None:
    """Run one decomposition in a fresh interpreter; None when it crashed."""
    import io
    import json

    request = io.BytesIO()
    np.savez(request, vertices=vertices, faces=faces, kwargs=np.array(json.dumps(kwargs)))
    done = subprocess.run(
        [sys.executable, "-m", "afford_sim.validation._coacd_runner"],
        input=request.getvalue(), capture_output=True, check=False,
    )  # fmt: skip
    if done.returncode != 0:
        return None
    with np.load(io.BytesIO(done.stdout)) as data:
        return [data[k] for k in sorted(data.files, key=lambda s: int(s.rsplit("_", 1)[1]))]


def run_coacd_isolated(
    vertices: Array,
    faces: NDArray[np.integer],
    coacd_kwargs: dict[str, Any],
    *,
    label: str = "mesh",
) -> tuple[Array, ...]:
    """Decompose a mesh with CoACD in a child process, retrying after a crash.

    Parameters
    ----------
    vertices : (n, 3) float64
        Mesh vertices, metres.
    faces : (m, 3) int
        Triangles.
    coacd_kwargs : dict
        Keyword arguments of ``coacd.run_coacd`` (threshold, seed, search settings).
    label : str
        Name of the mesh in the error message.

    Returns
    -------
    pieces : tuple of (k_i, 3) float64
        Vertices of each convex piece, metres.

    Raises
    ------
    SimulationError
        When every attempt crashed.
    """
    tried = []
    for name, extra, jitter in ATTEMPTS:
        v = np.asarray(vertices, dtype=np.float64)
        if jitter > 0:
            v = v + np.random.default_rng(0).normal(scale=jitter, size=v.shape)
        parts = _attempt(v, np.asarray(faces, dtype=np.int64), {**coacd_kwargs, **extra})
        if parts is not None:
            return tuple(parts)
        tried.append(name)
        log.warning("%s: CoACD crashed (%s); trying the next setting", label, name)
    raise SimulationError(
        f"{label}: CoACD crashed on every attempt ({', '.join(tried)}); the mesh is probably "
        "degenerate (coplanar overlapping triangles): repair it (e.g. trimesh's "
        "process/merge_vertices) or give a convex approximation"
    )


if __name__ == "__main__":
    _serve()
