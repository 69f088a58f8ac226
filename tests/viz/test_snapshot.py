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
