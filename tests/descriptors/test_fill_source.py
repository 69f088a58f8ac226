"""The shipped Fill descriptors see their source: high in a basin under a tap, low elsewhere.

Issue 11, item 4. Before the Fill examples were re-authored, their anchor was the tap outlet
with the authors' crop (half the container's diagonal): their keypoints lay 0.3 m from the anchor
and Fill-cup scored >= 0.94 at every point of kitchen5, walls included. Now the anchor is the
basin floor, the crop reaches the outlet and half the keypoints face the tap
(docs/method-notes.md, "Fill sees its source"). The expectations are physical, not the code's
output: a container on a bare table, on a floor, against a wall or on a worktop beside the basin
is not being filled (below the authors' threshold 0.5); one on the basin floor under the outlet
is (at least 0.7). The scenes are sampled afresh, with other seeds than the library's.
"""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest

from afford_sim.descriptors.detection import DetectionConfig, score_test_points
from afford_sim.descriptors.tensor import InteractionTensor
from afford_sim.geometry.neighbours import SceneIndex
from afford_sim.geometry.sampling import sample_surface
from afford_sim.io.project.catalogue import default_library_dir
from afford_sim.io.project.tensor import read_tensor
from afford_sim.scenes import build_furniture

FILL = "bin bowl bucket cup glass mug pitcher saucepan".split()


def _tensor(obj: str) -> InteractionTensor:
    path = default_library_dir() / f"Fill-{obj}.npz"
    if not path.is_file():
        pytest.skip(f"{path} is not built; run `afford-sim build-descriptors --only Fill-{obj}`")
    return read_tensor(path)


@cache
def _scenes() -> dict[str, tuple[SceneIndex, np.ndarray]]:
    rng = np.random.default_rng(2026)
    sink, sink_at = build_furniture("sink_with_tap")
    table, table_at = build_furniture("table_top")
    g = rng.uniform(-1.5, 1.5, (150_000, 2))
    floor = np.column_stack([g, np.zeros(len(g))])
    wall = np.column_stack([g[:, 0], np.zeros(len(g)), g[:, 1] + 1.5])
    return {
        "basin under the tap": (
            SceneIndex(sample_surface(sink, 300_000, rng).points), sink_at.basin_bottom
        ),
        "worktop beside the basin": (
            SceneIndex(sample_surface(sink, 300_000, rng).points), sink_at.counter_top
        ),
        "bare table": (SceneIndex(sample_surface(table, 300_000, rng).points), table_at.table_top),
        "plain floor": (SceneIndex(floor), np.zeros(3)),
        "plain wall": (SceneIndex(wall), np.array([0.0, 0.0, 1.2])),
    }


def _best(obj: str, scene: str) -> float:
    index, point = _scenes()[scene]
    return float(score_test_points(index, point[None], _tensor(obj), DetectionConfig()).max())


@pytest.mark.parametrize("obj", FILL)
def test_a_container_in_the_basin_under_the_tap_is_a_fill(obj: str) -> None:
    assert _best(obj, "basin under the tap") >= 0.7


@pytest.mark.parametrize(
    "scene", ["worktop beside the basin", "bare table", "plain floor", "plain wall"]
)
@pytest.mark.parametrize("obj", FILL)
def test_a_container_with_no_source_above_is_not_a_fill(obj: str, scene: str) -> None:
    assert _best(obj, scene) < 0.5


@pytest.mark.parametrize("obj", FILL)
def test_the_fill_descriptors_face_their_source(obj: str) -> None:
    tensor = _tensor(obj)
    params = tensor.meta["params"]
    assert params["source_share"] == 0.5
    # the crop reaches the outlet: the source lies inside it
    assert np.linalg.norm(params["source"]) < tensor.crop_radius_m
    ks = tensor.keypoints["weighted"]
    toward = np.linalg.norm(ks.points + ks.vectors - np.asarray(params["source"]), axis=1)
    near = toward <= params["source_radius_m"]
    assert ks.weights[near].sum() / ks.weights.sum() == pytest.approx(0.5, abs=1e-6)
    # the anchor is on the basin floor: its normal faces up (within 37 degrees; the normal check
    # allows 60)
    assert tensor.anchor_normal[2] > 0.8
