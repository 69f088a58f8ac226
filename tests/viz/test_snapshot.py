import numpy as np
import pytest

from afford_sim.errors import ConfigError
from afford_sim.geometry.primitives import box_mesh
from afford_sim.geometry.sampling import sample_surface
from afford_sim.geometry.transforms import make_pose
from afford_sim.viz.snapshot import SnapshotObject, render_snapshot, verdict_colour


@pytest.fixture(scope="module")
def floor_points() -> np.ndarray:
    floor = box_mesh([0.0, 0.0, -0.05], [2.0, 2.0, 0.0])
    return sample_surface(floor, 60_000, np.random.default_rng(0)).points


def test_snapshot_draws_objects_in_their_colour(floor_points: np.ndarray) -> None:
    box = box_mesh([-0.1, -0.1, 0.0], [0.1, 0.1, 0.2])
    obj = SnapshotObject(box, make_pose(np.eye(3), [1.0, 1.0, 0.0]), verdict_colour("stable"))
    empty = render_snapshot(floor_points, width=160, height=120)
    drawn = render_snapshot(floor_points, [obj], width=160, height=120)
    assert empty.shape == drawn.shape == (120, 160, 3) and drawn.dtype == np.uint8
    green = np.all(drawn == verdict_colour("stable"), axis=2)
    assert green.sum() > 20 and not np.all(empty == verdict_colour("stable"), axis=2).any()
    # the same input gives the same picture
    assert np.array_equal(drawn, render_snapshot(floor_points, [obj], width=160, height=120))


def test_snapshot_draws_objects_far_apart_and_at_the_edges(floor_points: np.ndarray) -> None:
    """Each object's passes are resolved over the pixels it covers: objects at opposite corners
    and one half out of the picture are all drawn, and the far one hides nothing."""
    box = box_mesh([-0.1, -0.1, 0.0], [0.1, 0.1, 0.2])
    poses = ([0.1, 0.1, 0.0], [1.9, 1.9, 0.0], [1.0, 1.0, 0.0])
    objects = [SnapshotObject(box, make_pose(np.eye(3), p), verdict_colour("stable"))
               for p in poses]  # fmt: skip
    alone = [render_snapshot(floor_points, [o], width=160, height=120) for o in objects]
    together = render_snapshot(floor_points, objects, width=160, height=120)
    green = np.all(together == verdict_colour("stable"), axis=2)
    for image in alone:
        mine = np.all(image == verdict_colour("stable"), axis=2)
        assert mine.sum() > 5 and green[mine].mean() > 0.9


def test_snapshot_colours_by_verdict() -> None:
    assert verdict_colour("stable") != verdict_colour("unstable") == verdict_colour("invalid")
    assert verdict_colour(None) not in (verdict_colour("stable"), verdict_colour("unstable"))


def test_snapshot_rejects_tiny_images(floor_points: np.ndarray) -> None:
    with pytest.raises(ConfigError, match="width"):
        render_snapshot(floor_points, width=4, height=4)


@pytest.mark.parametrize("radius", [1, 2])
def test_compiled_splat_keeps_numpys_winners_even_on_ties(radius: int) -> None:
    """The numba splat and the numpy one pick the same point for every pixel.

    Depths are whole numbers, so most pixels see ties: both keep the later point of a pass,
    and a pass overwrites a pixel only when nearer than what earlier passes left there.
    """
    pytest.importorskip("numba")
    from afford_sim.viz._snapshot_jit import splat
    from afford_sim.viz.snapshot import _splat_numpy

    rng = np.random.default_rng(7)
    width, height, n = 23, 17, 4000
    u = rng.uniform(-3.0, width + 3.0, n)  # some off the picture
    v = rng.uniform(-3.0, height + 3.0, n)
    d = rng.integers(1, 6, n).astype(np.float64)
    rgb = rng.uniform(0.0, 255.0, (n, 3))
    start = np.where(rng.random((height, width)) < 0.3, 3.0, np.inf)  # an earlier layer
    depth_a, image_a = start.copy(), np.full((height, width, 3), 250.0)
    depth_b, image_b = start.copy(), np.full((height, width, 3), 250.0)
    _splat_numpy(u, v, d, rgb, radius, width, height, depth_a, image_a)
    stamp = np.zeros(height * width, dtype=np.int64)
    last = splat(np.floor(u).astype(np.int64), np.floor(v).astype(np.int64), d, rgb, radius,
                 width, height, depth_b.reshape(-1), image_b.reshape(-1, 3), stamp, 0)  # fmt: skip
    assert last == (2 * radius) ** 2  # one pass per offset of the splat
    np.testing.assert_array_equal(depth_a, depth_b)
    np.testing.assert_array_equal(image_a, image_b)
    assert np.isfinite(depth_b).sum() > 0.5 * depth_b.size  # the points did land


def test_compiled_and_numpy_pictures_are_the_same(floor_points: np.ndarray) -> None:
    pytest.importorskip("numba")
    box = box_mesh([-0.1, -0.1, 0.0], [0.1, 0.1, 0.2])
    objects = [SnapshotObject(box, make_pose(np.eye(3), [x, 1.0, 0.0]), verdict_colour(v))
               for x, v in ((0.5, "stable"), (1.0, "unstable"), (1.5, None))]  # fmt: skip
    a = render_snapshot(floor_points, objects, width=200, height=150)
    b = render_snapshot(floor_points, objects, width=200, height=150, compiled=False)
    assert np.array_equal(a, b)
