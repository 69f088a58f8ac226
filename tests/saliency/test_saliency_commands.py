"""The ``afford-sim saliency`` commands, and the shipped saliency descriptor through ``detect``."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("torch")

from afford_sim import cli
from afford_sim.errors import ConfigError
from afford_sim.geometry.mesh import PointCloud
from afford_sim.io import write_points
from afford_sim.io.project.agglomerated import read_agglomerated
from afford_sim.io.project.saliency import read_model_file, write_dataset
from afford_sim.saliency.dataset import SaliencyDataset

SHIPPED = Path(__file__).resolve().parents[2] / "descriptors" / "saliency"
DESCRIPTOR = SHIPPED / "saliency-1cm.npz"
MODEL = SHIPPED / "m-pointnet2-small.pt"


def _data(tmp_path: Path, rng: np.random.Generator, missing: bool = False) -> Path:
    n = 12
    labels = np.zeros((n, 4), np.uint8)
    labels[np.arange(n), np.arange(n) % 4] = 1
    if missing:
        labels[labels[:, 1] == 1] = 0
        labels[:, 3] = np.where(labels.sum(axis=1) == 0, 1, labels[:, 3])
    data = SaliencyDataset(
        rng.uniform(-0.5, 0.5, (n, 512, 3)).astype(np.float32), labels,
        np.where(labels[:, :3] == 1, 0, -1).astype(np.int8), np.zeros((n, 3)),
        np.zeros(n, np.int64), [("Place", "bowl"), ("Hang", "mug"), ("Fill", "cup")], {},
    )  # fmt: skip
    path = tmp_path / "data.npz"
    write_dataset(path, data)
    return path


def test_train_writes_model_and_checkpoint(tmp_path: Path, rng: np.random.Generator,
                                           capsys: pytest.CaptureFixture[str]) -> None:  # fmt: skip
    data = _data(tmp_path, rng)
    out = tmp_path / "m.pt"
    code = cli.main(["saliency", "train", str(data), "-o", str(out), "--epochs", "1",
                     "--batch-size", "4", "--quiet"])  # fmt: skip
    assert code == 0
    _net, payload = read_model_file(out)
    assert payload["names"] == [["Place", "bowl"], ["Hang", "mug"], ["Fill", "cup"]]
    assert (tmp_path / "m.ckpt.pt").is_file()
    last = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert last["n_held_out"] == 2
    # resume after the (only) epoch: nothing left to do, same weights
    code = cli.main(["saliency", "train", str(data), "-o", str(out), "--epochs", "1",
                     "--batch-size", "4", "--quiet", "--resume", "--force"])  # fmt: skip
    assert code == 0


def test_train_refuses_missing_affordance(tmp_path: Path, rng: np.random.Generator,
                                          capsys: pytest.CaptureFixture[str]) -> None:  # fmt: skip
    data = _data(tmp_path, rng, missing=True)
    code = cli.main(["saliency", "train", str(data), "-o", str(tmp_path / "m.pt"), "--quiet"])
    assert code != 0
    err = capsys.readouterr().err
    assert "Hang-mug" in err and "--allow-missing" in err
    assert not (tmp_path / "m.pt").exists()


def test_missing_affordance_error_type(rng: np.random.Generator, tmp_path: Path) -> None:
    from afford_sim.commands.saliency import _cmd_train

    data = _data(tmp_path, rng, missing=True)
    args = cli._build_parser().parse_args(
        ["saliency", "train", str(data), "-o", str(tmp_path / "m.pt"), "--quiet"]
    )
    with pytest.raises(ConfigError, match="--allow-missing"):
        _cmd_train(args)


@pytest.mark.skipif(not DESCRIPTOR.is_file(), reason="shipped saliency descriptor missing")
def test_shipped_descriptor_loads_and_detects(tmp_path: Path) -> None:
    desc = read_agglomerated(DESCRIPTOR)
    assert desc.meta["kind"] == "saliency" and desc.meta["detection_threshold"] == 0.5
    assert desc.n_affordances == 85 and desc.layout == "blocks"
    rng = np.random.default_rng(0)
    table = np.c_[rng.uniform(-0.6, 0.6, (40_000, 2)), np.full(40_000, 0.75)]
    floor = np.c_[rng.uniform(-1.0, 1.0, (40_000, 2)), np.zeros(40_000)]
    scene = tmp_path / "scene.npz"
    write_points(scene, PointCloud(np.concatenate([table, floor])))
    out = tmp_path / "det.json"
    code = cli.main(["detect", str(scene), "--descriptor", str(DESCRIPTOR), "--threshold",
                     "0.5", "--points", "4", "--method", "fast", "-o", str(out),
                     "--quiet"])  # fmt: skip
    assert code == 0
    doc = json.loads(out.read_text())
    assert doc["meta"]["params"]["threshold"] == 0.5
    assert doc["meta"]["params"]["descriptor_kind"] == "agglomerated"


@pytest.mark.skipif(not MODEL.is_file(), reason="shipped saliency model missing")
def test_shipped_model_loads() -> None:
    net, payload = read_model_file(MODEL)
    assert net.config.n_outputs == 86 and len(payload["names"]) == 85


@pytest.mark.skipif(not DESCRIPTOR.is_file(), reason="shipped saliency descriptor missing")
def test_shipped_descriptor_exports_to_the_legacy_format(tmp_path: Path) -> None:
    code = cli.main(["export-legacy", str(DESCRIPTOR), "--id", "994", "-o", str(tmp_path)])
    assert code == 0
    back = tmp_path / "back.npz"
    assert cli.main(["import-legacy", str(tmp_path), "--id", "994", "-o", str(back)]) == 0
    a, b = read_agglomerated(DESCRIPTOR), read_agglomerated(back)
    assert np.array_equal(a.counts, b.counts)
    assert np.allclose(a.points, b.points, atol=1e-6)
    assert np.allclose(a.weights, b.weights, atol=1e-6)


@pytest.mark.parametrize("spec", ["kitchen", "garage:1", "kitchen:5-2", "office:x"])
def test_dataset_rooms_spec_errors_say_the_form(spec: str, tmp_path: Path) -> None:
    from afford_sim.commands.saliency import _cmd_dataset

    args = cli._build_parser().parse_args(
        ["saliency", "dataset", "--rooms", spec, "-o", str(tmp_path / "d.npz")]
    )
    with pytest.raises(ConfigError, match="KIND:SEED"):
        _cmd_dataset(args)


def test_truth_labeller_needs_rooms(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    cloud = tmp_path / "c.ply"
    write_points(cloud, PointCloud(np.random.default_rng(0).uniform(0, 1, (100, 3))))
    code = cli.main(["saliency", "dataset", "--scenes", str(cloud), "--labeller", "truth",
                     "-o", str(tmp_path / "d.npz")])  # fmt: skip
    assert code != 0 and "needs --rooms" in capsys.readouterr().err
    assert not (tmp_path / "d.npz").exists()


@pytest.mark.slow
def test_truth_dataset_of_a_room_puts_place_positives_on_annotated_supports(
    tmp_path: Path,
) -> None:
    """Independent check: every Place positive lies on an annotated support, at its height."""
    import shutil

    from afford_sim.io.project.saliency import read_dataset
    from afford_sim.scenes.rooms.generate import generate_scene

    lib = tmp_path / "lib"
    lib.mkdir()
    for name in ("Place-bowl", "Fill-cup"):
        shutil.copy(SHIPPED.parent / "library" / f"{name}.npz", lib / f"{name}.npz")
    out = tmp_path / "d.npz"
    assert cli.main(["saliency", "dataset", "--rooms", "kitchen:501", "--labeller", "truth",
                     "--library", str(lib), "--test-points", "80", "--views", "4",
                     "-o", str(out)]) == 0  # fmt: skip
    data = read_dataset(out)
    assert data.meta["labeller"] == "truth" and data.meta["scenes"][0]["seed"] == 501
    place = [a for a, _ in data.names].index("Place")
    pos = data.labels[:, place] == 1
    assert pos.sum() >= 3
    supports = generate_scene("kitchen", np.random.default_rng(501)).annotations.supports
    for p in data.test_points[pos]:
        assert any(abs(p[2] - s.height_m) < 0.03 and s.contains_xy(p[None])[0] for s in supports)
    assert (data.orientations[pos, place] >= 0).all()
