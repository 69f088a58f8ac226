"""``afford-sim agglomerate``, ``import-legacy`` and ``export-legacy`` end to end (tiny tensors)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pytest

from afford_sim.cli import main
from afford_sim.descriptors.agglomeration import AgglomerationConfig, agglomerate
from afford_sim.descriptors.tensor import (
    InteractionTensor,
    TensorConfig,
    compute_interaction_tensor,
    place_on_anchor,
)
from afford_sim.geometry.mesh import TriangleMesh
from afford_sim.geometry.primitives import bowl_mesh, box_mesh
from afford_sim.geometry.sampling import sample_surface
from afford_sim.io.legacy.descriptor import legacy_paths
from afford_sim.io.project.agglomerated import read_agglomerated
from afford_sim.io.project.tensor import write_tensor

if TYPE_CHECKING:
    from conftest import HandWrittenLegacy

TABLE = box_mesh([-0.3, -0.3, -0.04], [0.3, 0.3, 0.0])
ARRAYS = ("centroids", "counts", "starts", "points", "vectors", "weights", "affordance_ids",
          "orientations", "keypoint_ids", "T_anchor_object", "query_diagonal_m")  # fmt: skip


def _train(query: TriangleMesh, n_query: int, obj: str, seed: int) -> InteractionTensor:
    rng = np.random.default_rng(seed)
    q = sample_surface(query, n_query, rng).points
    s = sample_surface(TABLE, 12_000, rng).points
    a = np.zeros(3)
    return compute_interaction_tensor(
        q, s, place_on_anchor(q, a), a, affordance="Place", object_name=obj,
        config=TensorConfig(n_keypoints=64), rng=rng,
    )  # fmt: skip


@pytest.fixture(scope="module")
def library(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list[InteractionTensor]]:
    """A library folder with Place-big-box.npz and Place-bowl.npz (name order)."""
    folder = tmp_path_factory.mktemp("library")
    tensors = [
        _train(box_mesh([-0.04, -0.03, 0.0], [0.04, 0.03, 0.05]), 3_000, "big-box", 2),
        _train(bowl_mesh(), 4_000, "bowl", 1),
    ]
    for t in tensors:
        write_tensor(folder / f"{t.affordance}-{t.object_name}.npz", t)
    return folder, tensors


@pytest.fixture
def multi(tmp_path: Path, library: tuple[Path, list[InteractionTensor]]) -> Path:
    folder, _ = library
    out = tmp_path / "multi.npz"
    assert main(["agglomerate", "--library", str(folder), "-o", str(out)]) == 0
    return out


def _one_line_error(capsys: pytest.CaptureFixture[str]) -> str:
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    assert err.startswith("afford-sim: error: ")
    return err


def test_agglomerate_files(
    tmp_path: Path,
    library: tuple[Path, list[InteractionTensor]],
    capsys: pytest.CaptureFixture[str],
) -> None:
    folder, tensors = library
    out = tmp_path / "m.npz"
    files = [str(folder / "Place-bowl.npz"), str(folder / "Place-big-box.npz")]
    args = ["agglomerate", *files, "--cell", "0.005", "--centroid", "selected", "-o", str(out)]
    assert main(args) == 0
    lines = capsys.readouterr().out.splitlines()
    desc = read_agglomerated(out)
    n_cells = len(desc.counts)
    reduction = 1024 / n_cells
    assert lines[0] == f"2 x 512 = 1,024 keypoints -> {n_cells:,} cells ({reduction:.1f}x)"
    assert lines[1].startswith(f"wrote {out}: 2 affordances")
    assert desc.names == [("Place", "bowl"), ("Place", "big-box")]
    direct = agglomerate(
        [tensors[1], tensors[0]], AgglomerationConfig(cell_m=0.005, centroid="selected")
    )
    for name in ARRAYS:
        np.testing.assert_array_equal(getattr(desc, name), getattr(direct, name), err_msg=name)
    assert [s["path"] for s in desc.meta["sources"]] == files
    assert desc.meta["reduction"] == pytest.approx(reduction)


def test_agglomerate_joint_layout(
    tmp_path: Path, library: tuple[Path, list[InteractionTensor]]
) -> None:
    folder, tensors = library
    out = tmp_path / "joint.npz"
    assert main(["agglomerate", "--library", str(folder), "--layout", "joint", "-o", str(out)]) == 0
    desc = read_agglomerated(out)
    by_name = sorted(tensors, key=lambda t: t.object_name)  # the library order
    direct = agglomerate(by_name, AgglomerationConfig(layout="joint"))
    assert desc.layout == "joint"
    for name in ARRAYS:
        np.testing.assert_array_equal(getattr(desc, name), getattr(direct, name), err_msg=name)
    with pytest.raises(SystemExit):
        main(["agglomerate", "--library", str(folder), "--layout", "rows", "-o", str(out)])


def test_agglomerate_library_in_name_order(multi: Path) -> None:
    desc = read_agglomerated(multi)
    assert desc.names == [("Place", "big-box"), ("Place", "bowl")]
    assert desc.meta["variant"] == "agglomerated" and desc.meta["cell_m"] == 0.01


def test_library_skips_agglomerated_files(
    tmp_path: Path, library: tuple[Path, list[InteractionTensor]], multi: Path
) -> None:
    folder, _ = library
    stray = folder / "stray-multi.npz"
    stray.write_bytes(multi.read_bytes())
    try:
        out = tmp_path / "again.npz"
        assert main(["agglomerate", "--library", str(folder), "-o", str(out)]) == 0
        assert read_agglomerated(out).n_affordances == 2
    finally:
        stray.unlink()


def test_export_then_import_round_trips(
    tmp_path: Path, multi: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    folder = tmp_path / "new" / "legacy"  # created by export-legacy
    assert main(["export-legacy", str(multi), "--id", "992", "-o", str(folder)]) == 0
    assert "wrote legacy descriptor 992" in capsys.readouterr().out
    assert all(p.is_file() for p in legacy_paths(folder, 992).all())
    back_path = tmp_path / "back.npz"
    assert main(["import-legacy", str(folder), "--id", "992", "-o", str(back_path)]) == 0
    assert "poses and query diagonals from the sidecar" in capsys.readouterr().out
    desc, back = read_agglomerated(multi), read_agglomerated(back_path)
    assert back.names == desc.names
    for name in ARRAYS:
        np.testing.assert_allclose(
            getattr(back, name), getattr(desc, name), rtol=2e-7, atol=1e-10, err_msg=name
        )


def test_import_without_sidecar_takes_the_crop_radius(
    tmp_path: Path, multi: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    folder = tmp_path / "legacy"
    assert main(["export-legacy", str(multi), "--id", "3", "-o", str(folder)]) == 0
    legacy_paths(folder, 3).sidecar.unlink()
    out = tmp_path / "imported.npz"
    assert main(["import-legacy", str(folder), "--id", "3", "-o", str(out),
                 "--crop-radius", "0.4"]) == 0  # fmt: skip
    assert "no sidecar: identity poses, crop radius 0.4 m" in capsys.readouterr().out
    back = read_agglomerated(out)
    assert back.crop_radius_m == pytest.approx(0.4)
    np.testing.assert_array_equal(back.T_anchor_object[0], np.eye(4))


def test_import_legacy_reads_a_hand_written_descriptor(
    tmp_path: Path, hand_legacy: HandWrittenLegacy, capsys: pytest.CaptureFixture[str]
) -> None:
    # The files were written by hand from the format description (tests/conftest.py), not by
    # export-legacy: what import-legacy stores must be exactly what they say.
    h = hand_legacy
    out = tmp_path / "imported.npz"
    assert main(["import-legacy", str(h.folder), "--id", "992", "-o", str(out)]) == 0
    assert "no sidecar: identity poses" in capsys.readouterr().out
    desc = read_agglomerated(out)
    assert desc.names == [("Place", "bowl"), ("Sit", "human-sitting")]
    for name in ("counts", "starts", "affordance_ids", "orientations", "keypoint_ids"):
        np.testing.assert_array_equal(getattr(desc, name), getattr(h, name), err_msg=name)
    for name in ("centroids", "points", "vectors", "weights"):
        np.testing.assert_allclose(getattr(desc, name), getattr(h, name), rtol=1e-6, atol=1e-10,
                                   err_msg=name)  # fmt: skip


def test_export_legacy_writes_the_hand_written_files_back(
    tmp_path: Path, hand_legacy: HandWrittenLegacy
) -> None:
    # import-legacy then export-legacy of the hand-written descriptor: the exported tables
    # hold the hand-written numbers, and point_count and the csv are byte for byte the same.
    h = hand_legacy
    npz, again = tmp_path / "imported.npz", tmp_path / "again"
    assert main(["import-legacy", str(h.folder), "--id", "992", "-o", str(npz)]) == 0
    assert main(["export-legacy", str(npz), "--id", "992", "-o", str(again)]) == 0
    for name in ("point_count992.dat", "tmp992.csv"):
        assert (again / name).read_bytes() == (h.folder / name).read_bytes(), name
    base = "New992_Approx_descriptor_8"
    for suffix, want in (("", h.centroids), ("_points", h.points), ("_vectors", h.vectors)):
        lines = (again / f"{base}{suffix}.pcd").read_text(encoding="ascii").splitlines()
        body = lines[lines.index("DATA ascii") + 1 :]
        rows = np.array([[float(w) for w in line.split()] for line in body])
        np.testing.assert_allclose(rows, want, rtol=1e-6, atol=1e-10, err_msg=suffix)


# --- user errors: exit 2 and one line on stderr ---------------------------------------------


def test_import_from_a_missing_folder(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code = main(["import-legacy", str(tmp_path / "nowhere"), "--id", "1", "-o",
                 str(tmp_path / "d.npz")])  # fmt: skip
    assert code == 2
    assert "nowhere: folder not found" in _one_line_error(capsys)


def test_import_with_a_wrong_id(
    tmp_path: Path, multi: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    folder = tmp_path / "legacy"
    assert main(["export-legacy", str(multi), "--id", "5", "-o", str(folder)]) == 0
    capsys.readouterr()
    assert main(["import-legacy", str(folder), "--id", "6", "-o", str(tmp_path / "d.npz")]) == 2
    err = _one_line_error(capsys)
    assert "legacy descriptor 6 is incomplete" in err and "ids found there: 5" in err
    assert not (tmp_path / "d.npz").exists()


def test_export_refuses_to_overwrite_without_force(
    tmp_path: Path, multi: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    folder = tmp_path / "legacy"
    args = ["export-legacy", str(multi), "--id", "5", "-o", str(folder)]
    assert main(args) == 0
    capsys.readouterr()
    assert main(args) == 2
    assert "legacy descriptor 5 exists" in _one_line_error(capsys)
    assert main([*args, "--force"]) == 0


@pytest.mark.parametrize("command", ["import-legacy", "agglomerate"])
def test_existing_output_needs_force(
    tmp_path: Path,
    multi: Path,
    library: tuple[Path, list[InteractionTensor]],
    capsys: pytest.CaptureFixture[str],
    command: str,
) -> None:
    folder = tmp_path / "legacy"
    assert main(["export-legacy", str(multi), "--id", "5", "-o", str(folder)]) == 0
    out = tmp_path / "taken.npz"
    out.write_bytes(b"keep me")
    capsys.readouterr()
    if command == "import-legacy":
        args = ["import-legacy", str(folder), "--id", "5", "-o", str(out)]
    else:
        args = ["agglomerate", "--library", str(library[0]), "-o", str(out)]
    assert main(args) == 2
    assert "taken.npz: exists; pass --force" in _one_line_error(capsys)
    assert out.read_bytes() == b"keep me"
    assert main([*args, "--force"]) == 0
    assert read_agglomerated(out).n_affordances == 2


def test_export_of_a_single_tensor_is_refused(
    tmp_path: Path,
    library: tuple[Path, list[InteractionTensor]],
    capsys: pytest.CaptureFixture[str],
) -> None:
    single = library[0] / "Place-bowl.npz"
    assert main(["export-legacy", str(single), "--id", "1", "-o", str(tmp_path / "x")]) == 2
    assert "is a single iT" in _one_line_error(capsys)


def test_agglomerate_needs_inputs(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["agglomerate", "-o", str(tmp_path / "m.npz")]) == 2
    assert "--library DIR, one of the two" in _one_line_error(capsys)


def test_agglomerate_refuses_duplicates(
    tmp_path: Path,
    library: tuple[Path, list[InteractionTensor]],
    capsys: pytest.CaptureFixture[str],
) -> None:
    bowl = str(library[0] / "Place-bowl.npz")
    assert main(["agglomerate", bowl, bowl, "-o", str(tmp_path / "m.npz")]) == 2
    assert "Place-bowl is also in" in _one_line_error(capsys)


def test_agglomerate_empty_library(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "empty").mkdir()
    code = main(["agglomerate", "--library", str(tmp_path / "empty"), "-o",
                 str(tmp_path / "m.npz")])  # fmt: skip
    assert code == 2
    assert "no single iT descriptors" in _one_line_error(capsys)


def test_agglomerate_missing_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code = main(["agglomerate", str(tmp_path / "gone.npz"), "-o", str(tmp_path / "m.npz")])
    assert code == 2
    assert "gone.npz: file not found" in _one_line_error(capsys)
