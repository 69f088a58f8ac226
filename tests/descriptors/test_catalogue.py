"""The affordance catalogue: the shipped file, validation errors, poses and selection."""

from __future__ import annotations

import copy
import math
from typing import Any

import numpy as np
import pytest

from afford_sim.descriptors.catalogue import (
    AFFORDANCES,
    AnchorPlacement,
    Catalogue,
    PosePlacement,
    parse_catalogue,
    select_entries,
)
from afford_sim.descriptors.catalogue_placement import (
    PlacementTolerance,
    check_entry,
    entry_pose,
    placement_overlap_m3,
)
from afford_sim.errors import ConfigError
from afford_sim.io.project.catalogue import default_catalogue_path, read_catalogue
from afford_sim.scenes import build_furniture, build_object

FILL = "bin bowl bucket cup glass mug pitcher saucepan"
HANG = "cap coat-hanger handbag hat headphones pitcher saucepan umbrella"
PLACE = (
    "apple banana big-box bin bleach book bowl brick bucket cap casserole chair clamps "
    "coat-hanger coffee-can coffee-maker crackers-box cup detergent drill flower football fork "
    "frying-pan glass hammer handbag hat headphones knife lamp laptop lemon marker mug "
    "mustard-bottle nail notebook orange padlock pc-case pc-monitor pc-mouse pear pencil pitcher "
    "plant plate pot printer pudding-box saucepan scissors screwdriver spam-can spatula sponge "
    "spoon stool tape tea-pot toaster tool-box tv-remote umbrella wine-bottle wrench"
)
PUBLISHED = (
    [f"Fill-{o}" for o in FILL.split()]
    + [f"Hang-{o}" for o in HANG.split()]
    + [f"Place-{o}" for o in PLACE.split()]
    + ["Sit-human-sitting"]
)


@pytest.fixture(scope="module")
def catalogue() -> Catalogue:
    return read_catalogue(default_catalogue_path())


def _doc(**entry: Any) -> dict[str, Any]:
    base: dict[str, Any] = {
        "name": "Place-bowl",
        "affordance": "Place",
        "object": "bowl",
        "scene": "table_top",
        "placement": {"anchor": "table_top", "lift_m": 0.003},
    }
    base.update(entry)
    return {"format": 1, "entry": [base]}


# --- the shipped catalogue -------------------------------------------------------------------


def test_catalogue_has_the_84_published_pairs_plus_hang_mug(catalogue: Catalogue) -> None:
    assert len(PUBLISHED) == 84
    assert len(catalogue) == 85
    assert sorted(catalogue.names()) == sorted([*PUBLISHED, "Hang-mug"])
    counts = {a: sum(e.affordance == a for e in catalogue) for a in AFFORDANCES}
    assert counts == {"Place": 67, "Hang": 9, "Fill": 8, "Sit": 1}


def test_every_entry_validates_and_does_not_interpenetrate(catalogue: Catalogue) -> None:
    tolerance = PlacementTolerance()
    for entry in catalogue:
        check_entry(entry, tolerance)
        assert entry.name == f"{entry.affordance}-{entry.object_name}"
        assert placement_overlap_m3(entry) <= tolerance.max_overlap_m3


def test_shipped_entries_use_the_authors_densities(catalogue: Catalogue) -> None:
    for entry in catalogue:
        assert (entry.n_object_points, entry.n_scene_points) == (100_000, 300_000)
        if entry.affordance != "Fill":  # the authors' clipping and crop
            assert (entry.clip_scale, entry.crop_radius_m, entry.source) == (2.0, None, None)


def test_fill_entries_reach_their_tap(catalogue: Catalogue) -> None:
    from afford_sim.descriptors.catalogue_placement import entry_pose, scene_source
    from afford_sim.scenes import build_furniture, build_object

    _, sink = build_furniture("sink_with_tap")
    for entry in (e for e in catalogue if e.affordance == "Fill"):
        assert entry.source == "tap_outlet"
        outlet = scene_source(entry)
        assert np.allclose(outlet, sink.tap_outlet)
        pose, anchor = entry_pose(entry)
        assert np.allclose(anchor, sink.basin_bottom)
        # the crop about the anchor holds the outlet, the clipping sphere about the container too
        assert entry.crop_radius_m > np.linalg.norm(outlet - anchor)
        placed = build_object(entry.object_name).vertices @ pose[:3, :3].T + pose[:3, 3]
        diag = np.linalg.norm(placed.max(axis=0) - placed.min(axis=0))
        assert 0.5 * entry.clip_scale * diag >= np.linalg.norm(outlet - placed.mean(axis=0)) - 1e-6


def test_placement_kinds_follow_the_affordance(catalogue: Catalogue) -> None:
    for entry in catalogue:
        # these rest where they came to rest: an umbrella cannot stand on its ferrule, a marker
        # whose cap is wider than its barrel rolls (descriptors/make_catalogue.py, PLACE_SETTLED)
        settled = {"Place-umbrella", "Place-marker"}
        anchored = entry.affordance == "Place" and entry.name not in settled
        expected = AnchorPlacement if anchored else PosePlacement
        assert isinstance(entry.placement, expected), entry.name
    anchors = {e.affordance: e.placement.anchor for e in catalogue if e.affordance != "Place"}
    assert anchors["Fill"] == "basin_bottom"
    assert anchors["Sit"] == "seat"


def test_place_examples_lie_within_their_support(catalogue: Catalogue) -> None:
    """Every Place example is over its scene object's top, seen from above: the physics check
    wants the support under the whole footprint (the umbrella, released over the table's
    centre, once came to rest with a third of it past the edge)."""
    for entry in catalogue:
        if entry.affordance != "Place":
            continue
        T, _ = entry_pose(entry)
        placed = build_object(entry.object_name).vertices @ T[:3, :3].T + T[:3, 3]
        scene = build_furniture(entry.scene)[0].vertices
        lo, hi = scene[:, :2].min(axis=0), scene[:, :2].max(axis=0)
        assert np.all(placed[:, :2] >= lo - 1e-6) and np.all(placed[:, :2] <= hi + 1e-6), entry.name


def test_fill_containers_stand_under_the_tap(catalogue: Catalogue) -> None:
    from afford_sim.geometry.transforms import transform_points
    from afford_sim.scenes import object_spec

    _, sink = build_furniture("sink_with_tap")
    for entry in catalogue:
        if entry.affordance != "Fill":
            continue
        T, anchor = entry_pose(entry)
        opening = transform_points(T, object_spec(entry.object_name).parts["cavity"].point[None])
        np.testing.assert_allclose(opening[0, :2], sink.tap_outlet[:2], atol=1e-6)
        np.testing.assert_allclose(anchor, sink.basin_bottom)  # where the container rests
        assert opening[0, 2] < sink.tap_outlet[2]
        np.testing.assert_allclose(T[:3, :3] @ [0, 0, 1], [0, 0, 1], atol=1e-12)  # opening up


# --- poses ----------------------------------------------------------------------------------


def test_entry_pose_of_an_anchor_placement_is_bottom_mid_plus_lift(catalogue: Catalogue) -> None:
    from afford_sim.scenes import build_object

    entry = catalogue.get("Place-bowl")
    T, anchor = entry_pose(entry)
    _, counter = build_furniture("kitchen_counter")
    np.testing.assert_allclose(anchor, counter.counter_top)
    np.testing.assert_allclose(T[:3, :3], np.eye(3))
    vertices = build_object("bowl").vertices + T[:3, 3]
    assert vertices[:, 2].min() == pytest.approx(counter.counter_top[2] + 0.003, abs=1e-12)
    mid = (vertices.min(axis=0) + vertices.max(axis=0)) / 2
    np.testing.assert_allclose(mid[:2], counter.counter_top[:2], atol=1e-12)


def test_pose_placement_rotation_is_rz_ry_rx() -> None:
    # Closed form: roll 90 deg turns +z onto -y; then yaw 90 deg turns -y onto +x.
    pose = PosePlacement("hook", (1.0, 2.0, 3.0), roll_rad=math.pi / 2, yaw_rad=math.pi / 2)
    T = pose.T_scene_object()
    np.testing.assert_allclose(T[:3, :3] @ [0, 0, 1], [1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(T[:3, :3] @ [1, 0, 0], [0, 1, 0], atol=1e-12)
    np.testing.assert_allclose(T[:3, 3], [1, 2, 3])
    np.testing.assert_allclose(T[3], [0, 0, 0, 1])


def test_hang_mug_handle_is_on_the_hook(catalogue: Catalogue) -> None:
    from afford_sim.geometry.transforms import transform_points
    from afford_sim.scenes import object_spec

    entry = catalogue.get("Hang-mug")
    T, anchor = entry_pose(entry)
    hole = transform_points(T, object_spec("mug").parts["handle_hole"].point[None])[0]
    # The hook passes through the handle hole: the hole is within a few cm of the saddle.
    assert np.linalg.norm(hole - anchor) < 0.03
    # The example is where the mug comes to rest (make_catalogue.py settles it): a body hanging
    # from one point has its centre of mass straight below that point.
    from afford_sim.validation.rigid_body import mass_properties

    _, com, _ = mass_properties(build_object("mug"), object_spec("mug").density_kg_m3)
    com_world = transform_points(T, com[None])[0]
    assert com_world[2] < anchor[2]
    assert np.linalg.norm(com_world[:2] - anchor[:2]) < 0.01


# --- validation errors name the entry and the field -----------------------------------------


@pytest.mark.parametrize(
    ("entry", "field", "text"),
    [
        ({"name": "Place-bowll", "object": "bowll"}, "'object'", "did you mean 'bowl'"),
        ({"name": "Pour-bowl", "affordance": "Pour"}, "'affordance'", "Fill, Hang, Place, Sit"),
        ({"scene": "tabel_top"}, "'scene'", "did you mean 'table_top'"),
        ({"placement": {"anchor": "tabletop"}}, "'placement.anchor'", "'table_top'"),
        ({"name": "Place-cup"}, "'name'", "expected 'Place-bowl'"),
        ({"placement": {"anchor": "table_top", "lift_m": -1}}, "'placement.lift_m'", ">= 0"),
        ({"placement": {"anchor": "table_top", "lift": 0.0}}, "'placement.lift'", "unknown key"),
        ({"n_scene_points": 2}, "'n_scene_points'", "integer >= 4"),
        ({"clip_scale": 0}, "'clip_scale'", "positive"),
        ({"crop_radius_m": -0.1}, "'crop_radius_m'", "positive"),
        ({"source": "tap_outlet"}, "'source'", "expected one of table_top"),
        ({"colour": "red"}, "'colour'", "unknown field"),
        (
            {"placement": {"anchor": "table_top", "translation_m": [0, 0]}},
            "'placement.translation_m'",
            "[x, y, z]",
        ),
        (
            {"placement": {"anchor": "table_top", "translation_m": [0, 0, 0.75], "yaw": 1}},
            "'placement.yaw'",
            "unknown key",
        ),
    ],
)
def test_bad_entries_raise_config_error_naming_entry_and_field(
    entry: dict[str, Any], field: str, text: str
) -> None:
    doc = _doc(**entry)
    name = doc["entry"][0]["name"]
    with pytest.raises(ConfigError) as info:
        parse_catalogue(doc)
    message = str(info.value)
    assert f"entry '{name}'" in message
    assert f"field {field}" in message
    assert text in message


def test_interpenetrating_placement_is_rejected_naming_entry_and_field() -> None:
    _, table = build_furniture("table_top")
    sunk = [float(table.table_top[0]), float(table.table_top[1]), float(table.table_top[2]) - 0.02]
    doc = _doc(placement={"anchor": "table_top", "translation_m": sunk})
    with pytest.raises(
        ConfigError, match=r"entry 'Place-bowl'.*field 'placement'.*interpenetrates"
    ):
        parse_catalogue(doc)
    # The same placement passes when geometry checks are off, and 3 mm above passes with them.
    assert len(parse_catalogue(doc, check_placements=False)) == 1
    doc["entry"][0]["placement"]["translation_m"][2] += 0.023
    assert len(parse_catalogue(doc)) == 1


def test_overlap_tolerance_is_a_volume() -> None:
    _, table = build_furniture("table_top")
    top = [float(v) for v in table.table_top]
    doc = _doc(placement={"anchor": "table_top", "translation_m": [top[0], top[1], top[2] - 1e-3]})
    entry = parse_catalogue(doc, check_placements=False).entries[0]
    volume = placement_overlap_m3(entry)
    assert 1e-6 < volume < 1e-4  # a 1 mm slice of a bowl's foot ring
    check_entry(entry, PlacementTolerance(max_overlap_m3=2 * volume))
    with pytest.raises(ConfigError, match="interpenetrates"):
        check_entry(entry, PlacementTolerance(max_overlap_m3=volume / 2))


def test_document_level_errors() -> None:
    with pytest.raises(ConfigError, match="'format': expected 1"):
        parse_catalogue({"format": 2, "entry": []})
    with pytest.raises(ConfigError, match="no entries"):
        parse_catalogue({"format": 1})
    with pytest.raises(ConfigError, match="'defaults'"):
        parse_catalogue({**_doc(), "defaults": {"n_points": 5}})
    doc = _doc()
    doc["entry"].append(copy.deepcopy(doc["entry"][0]))
    with pytest.raises(ConfigError, match=r"entry 'Place-bowl' \(#2\), field 'name': duplicate"):
        parse_catalogue(doc)
    bare = _doc()
    del bare["entry"][0]["scene"]
    with pytest.raises(ConfigError, match="field 'scene': missing"):
        parse_catalogue(bare)


def test_defaults_apply_and_entries_override_them() -> None:
    doc = _doc(n_object_points=500)
    doc["defaults"] = {"n_object_points": 1000, "n_scene_points": 2000, "clip_scale": 1.5}
    entry = parse_catalogue(doc).entries[0]
    assert (entry.n_object_points, entry.n_scene_points, entry.clip_scale) == (500, 2000, 1.5)
    assert entry.tensor_config().clip_scale == 1.5
    assert entry.tensor_config().lift_m == 0.003


# --- hashing and selection ------------------------------------------------------------------


def test_content_hash_tracks_training_fields_not_notes() -> None:
    base = parse_catalogue(_doc()).entries[0]
    noted = parse_catalogue(_doc(note="a remark")).entries[0]
    denser = parse_catalogue(_doc(n_object_points=5000)).entries[0]
    lifted = parse_catalogue(_doc(placement={"anchor": "table_top", "lift_m": 0.004})).entries[0]
    assert base.content_hash() == noted.content_hash()
    assert len({base.content_hash(), denser.content_hash(), lifted.content_hash()}) == 3
    assert len(base.content_hash()) == 64


def test_select_entries_keeps_order_and_drops_duplicates(catalogue: Catalogue) -> None:
    picked = select_entries(catalogue, ["Hang-mug", "Place-bowl", "Hang-mug"])
    assert [e.name for e in picked] == ["Hang-mug", "Place-bowl"]
    assert select_entries(catalogue, None) == catalogue.entries
    assert select_entries(catalogue, []) == ()


def test_select_entries_typo_lists_close_matches(catalogue: Catalogue) -> None:
    with pytest.raises(ConfigError, match=r"unknown catalogue entry 'Place-bowll'.*Place-bowl"):
        select_entries(catalogue, ["Place-bowll"])
    with pytest.raises(ConfigError, match="afford-sim catalogue"):
        select_entries(catalogue, ["zzz"])


def test_to_dict_is_json_ready(catalogue: Catalogue) -> None:
    import json

    for entry in (catalogue.get("Place-bowl"), catalogue.get("Hang-saucepan")):
        doc = json.loads(json.dumps(entry.to_dict()))
        assert doc["object"] == entry.object_name
        assert doc["placement"]["kind"] == entry.placement.kind
