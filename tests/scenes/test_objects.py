"""The procedural object library: every object builds, is watertight, real-sized and usable.

Physical facts checked on each mesh: base on z = 0, size within the real-world range, closed
and outward, one piece; containers hold water (a falling drop reaches the floor of an open
cavity and stays in), handle loops let a hook through, hanging parts have room below them.
"""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from scipy.spatial import ConvexHull

from afford_sim.errors import ConfigError
from afford_sim.geometry.mesh import TriangleMesh
from afford_sim.scenes import ObjectSpec, build_object, object_names, object_spec
from afford_sim.scenes.objects.body import SEAT_HEIGHT_M
from afford_sim.scenes.objects.library import mesh_volume

REQUIRED = (
    "apple banana big-box bin bleach book bowl brick bucket cap casserole chair clamps "
    "coat-hanger coffee-can coffee-maker crackers-box cup detergent drill flower football fork "
    "frying-pan glass hammer handbag hat headphones knife lamp laptop lemon marker mug "
    "mustard-bottle nail notebook orange padlock pc-case pc-monitor pc-mouse pear pencil pitcher "
    "plant plate pot printer pudding-box saucepan scissors screwdriver spam-can spatula sponge "
    "spoon stool tape tea-pot toaster tool-box tv-remote umbrella wine-bottle wrench human-sitting"
).split()

CONTAINERS = (
    "bowl",
    "cup",
    "mug",
    "glass",
    "bucket",
    "bin",
    "pitcher",
    "saucepan",
    "casserole",
    "pot",
    "tea-pot",
)
"""Objects that must be hollow with an open top (filled by a tap)."""

LOOPS = (
    ("mug", "handle_hole"),
    ("pitcher", "handle_hole"),
    ("tea-pot", "handle_hole"),
    ("casserole", "handle_hole"),
    ("pot", "handle_hole"),
    ("saucepan", "handle_hole"),
    ("frying-pan", "handle_hole"),
    ("detergent", "handle_hole"),
    ("handbag", "strap_hole"),
    ("padlock", "shackle_hole"),
    ("tape", "hole"),
    ("tool-box", "handle_hole"),
    ("scissors", "finger_hole_top"),
    ("scissors", "finger_hole_bottom"),
    ("wrench", "ring_hole"),
)
"""Openings that a closed loop of material surrounds (a hook passes through and is held)."""

HOOKS = (
    ("coat-hanger", "hook_opening"),
    ("umbrella", "crook_opening"),
    ("headphones", "band_opening"),
)
"""Openings of open hooks and arches: something passes through, but the loop is not closed."""

HANGING_PARTS = {
    "cap": ("crown", "brim", "crown_inside_top"),
    "hat": ("crown", "brim", "crown_inside_top"),
    "coat-hanger": ("hook", "hook_inside_top"),
    "handbag": ("strap", "strap_inside_top"),
    "headphones": ("band", "band_inside_top"),
    "umbrella": ("crook", "crook_inside_top"),
    "saucepan": ("handle", "handle_hole"),
    "frying-pan": ("handle", "handle_hole"),
    "pitcher": ("handle", "handle_hole"),
    "mug": ("handle", "handle_hole"),
}

NOT_SELF_STANDING = {
    "coat-hanger": "stands on its thin bottom bar; it is meant to hang",
    "football": "a sphere touches the table at one point",
    "human-sitting": "leans back onto a seat; feet alone do not hold the body up",
    "nail": "tips from its head onto its point, as real nails lie",
}
"""Objects whose upright pose is not statically stable alone on a table, and why."""

MAX_FACES = 5000
POINT_PART_TOL_M = 0.003
"""Point parts lie this close to the surface, metres."""


@pytest.fixture(scope="module")
def built(queries):
    """Every object built once: name -> (mesh, trimesh view)."""
    return {name: (m := build_object(name), queries.to_trimesh(m)) for name in object_names()}


def test_registry_holds_exactly_the_required_objects():
    assert sorted(REQUIRED) == object_names()
    assert len(object_names()) == 68


@pytest.mark.parametrize("name", REQUIRED)
def test_object_is_a_valid_mesh_of_modest_size(name, built):
    mesh, _ = built[name]
    assert isinstance(mesh, TriangleMesh)
    assert mesh.vertices.dtype == np.float64 and mesh.vertices.shape[1] == 3
    assert mesh.faces.dtype == np.int64 and mesh.faces.shape[1] == 3
    assert 12 <= len(mesh.faces) <= MAX_FACES
    assert np.isfinite(mesh.vertices).all()


@pytest.mark.parametrize("name", REQUIRED)
def test_object_frame_base_on_floor_and_centred(name, built):
    lo, hi = built[name][0].bounds
    assert abs(lo[2]) <= 1e-9
    np.testing.assert_allclose((lo[:2] + hi[:2]) / 2, 0.0, atol=1e-9)


@pytest.mark.parametrize("name", REQUIRED)
def test_dimensions_within_real_world_range(name, built):
    spec = object_spec(name)
    rng = spec.extent_range
    assert rng.shape == (3, 2) and (rng[:, 0] < rng[:, 1]).all()
    extent = np.ptp(built[name][0].vertices, axis=0)
    assert (extent >= rng[:, 0]).all() and (extent <= rng[:, 1]).all(), (extent, rng)


@pytest.mark.parametrize("name", REQUIRED)
def test_solid_objects_are_closed_outward_single_bodies(name, built):
    mesh, tm = built[name]
    if not object_spec(name).solid:
        pytest.skip("not marked solid")
    assert tm.is_watertight
    assert tm.is_winding_consistent
    assert tm.volume > 0
    assert tm.body_count == 1
    assert mesh_volume(mesh) == pytest.approx(tm.volume, rel=1e-9)


@pytest.mark.parametrize("name", [n for n in REQUIRED if n not in NOT_SELF_STANDING])
def test_upright_object_rests_stably_on_a_table(name, built):
    # Uniform density, as the catalogue gives it: the centre of mass is the volume centroid.
    mesh, tm = built[name]
    contact = mesh.vertices[mesh.vertices[:, 2] < 1e-3][:, :2]
    hull = ConvexHull(contact)
    com = np.asarray(tm.center_mass)[:2]
    margin = -(hull.equations[:, :2] @ com + hull.equations[:, 2]).max()
    assert margin >= 0.001, f"centre of mass {margin:.4f} m inside the footprint"


@pytest.mark.parametrize("name", REQUIRED)
def test_spec_material_is_physical(name):
    spec = object_spec(name)
    assert isinstance(spec, ObjectSpec) and spec.name == name
    assert 10.0 <= spec.density_kg_m3 <= 9000.0
    assert spec.mass_kg == pytest.approx(spec.density_kg_m3 * spec.volume_m3)
    assert 0.001 <= spec.mass_kg <= 100.0
    assert spec.description


@pytest.mark.parametrize("name", REQUIRED)
def test_parts_lie_on_or_in_the_object(name, built, queries):
    mesh, _ = built[name]
    lo, hi = mesh.bounds
    for part_name, part in object_spec(name).parts.items():
        assert np.all(part.point >= lo - 1e-3) and np.all(part.point <= hi + 1e-3), part_name
        if part.kind == "point":
            d = queries.distance_to_mesh(mesh, part.point)
            assert d <= POINT_PART_TOL_M, (part_name, d)
        if part.kind in ("point", "opening"):
            assert np.linalg.norm(part.axis) == pytest.approx(1.0)
        if part.kind == "box":
            assert np.all(part.lo <= part.hi)
        if part.kind == "opening":
            assert part.radius > 0


@pytest.mark.parametrize(("name", "parts"), sorted(HANGING_PARTS.items()))
def test_hanging_objects_name_their_hanging_part(name, parts):
    assert set(parts) <= set(object_spec(name).parts)


@pytest.mark.parametrize("name", [n for n in REQUIRED if "cavity" in object_spec(n).parts])
def test_cavity_is_open_and_holds_water(name, built, queries):
    mesh, _ = built[name]
    parts = object_spec(name).parts
    rim, floor = parts["cavity"].point, parts["cavity_floor"].point
    depth = rim[2] - floor[2]
    assert depth > 0.01
    # Inside the cavity is outside the solid: just below the rim and half way down.
    inside = np.array([rim - np.array([0, 0, 0.005]), (rim + floor) / 2])
    assert (queries.winding_number(mesh, inside) < 0.5).all()
    # A drop falling through the mouth reaches the floor without touching anything...
    above = rim + np.array([0.0, 0.0, 0.05])
    assert queries.segment_hits(mesh, above, floor + np.array([0, 0, 0.001])).size == 0
    r = parts["cavity"].radius
    for a in np.linspace(0.0, 2 * np.pi, 6, endpoint=False):
        offset = 0.7 * r * np.array([np.cos(a), np.sin(a), 0.0])
        # ... and lands on a closed bottom below the rim (no hole lets it out).
        hits = queries.segment_hits(mesh, above + offset, offset + np.array([0, 0, -0.01]))
        assert hits.size >= 2
        first = above + offset + hits[0] * (offset + np.array([0, 0, -0.01]) - above - offset)
        assert 0.0 < first[2] < rim[2] - 0.005
    # The walls enclose it sideways.
    mid = (rim + floor) / 2
    for a in np.linspace(0.0, 2 * np.pi, 8, endpoint=False):
        out = mid + 0.6 * np.array([np.cos(a), np.sin(a), 0.0])
        assert queries.segment_hits(mesh, mid, out).size > 0


def test_containers_have_cavities():
    for name in CONTAINERS:
        assert {"cavity", "cavity_floor"} <= set(object_spec(name).parts), name


def _perpendiculars(axis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    helper = np.array([1.0, 0.0, 0.0]) if abs(axis[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = np.cross(axis, helper)
    u /= np.linalg.norm(u)
    return u, np.cross(axis, u)


@pytest.mark.parametrize(("name", "part_name"), LOOPS + HOOKS)
def test_opening_lets_a_hook_through(name, part_name, built, queries):
    mesh, _ = built[name]
    part = object_spec(name).parts[part_name]
    c, axis, r = part.point, np.asarray(part.axis), part.radius
    u, v = _perpendiculars(axis)
    length = 0.1
    offsets = [np.zeros(3)] + [
        0.8 * r * (np.cos(a) * u + np.sin(a) * v) for a in np.linspace(0, 2 * np.pi, 8, False)
    ]
    for off in offsets:
        hits = queries.segment_hits(mesh, c + off - length * axis, c + off + length * axis)
        assert hits.size == 0, (name, part_name, off)


@pytest.mark.parametrize(("name", "part_name"), LOOPS)
def test_loop_closes_around_its_opening(name, part_name, built, queries):
    mesh, _ = built[name]
    part = object_spec(name).parts[part_name]
    c, axis = part.point, np.asarray(part.axis)
    u, v = _perpendiculars(axis)
    for a in np.linspace(0.0, 2 * np.pi, 16, endpoint=False):
        ray_end = c + 0.3 * (np.cos(a) * u + np.sin(a) * v)
        assert queries.segment_hits(mesh, c, ray_end).size > 0, (name, part_name, a)
    assert queries.genus(mesh) >= 1


@pytest.mark.parametrize(
    ("name", "part_name"),
    [(n, p) for n, ps in HANGING_PARTS.items() for p in ps if p.endswith("_inside_top")],
)
def test_hanging_contact_has_room_for_a_hook_below(name, part_name, built, queries):
    mesh, _ = built[name]
    part = object_spec(name).parts[part_name]
    down = np.asarray(part.axis)
    assert down[2] < -0.99
    p = part.point
    assert queries.distance_to_mesh(mesh, p) <= 0.002
    assert queries.segment_hits(mesh, p + 0.001 * down, p + 0.02 * down).size == 0
    # Just above the contact is material (it is the underside of the part).
    assert queries.winding_number(mesh, p - 0.001 * down)[0] > 0.5


@pytest.mark.parametrize("name", ["cap", "hat"])
def test_crown_is_hollow_and_open_below(name, built, queries):
    mesh, _ = built[name]
    parts = object_spec(name).parts
    opening, top = parts["crown_opening"].point, parts["crown_inside_top"].point
    hit = queries.first_hit(
        mesh, opening + np.array([0, 0, 0.001]), opening + np.array([0, 0, 0.5])
    )
    assert hit is not None and abs(hit[2] - top[2]) < 0.002


def test_human_sitting_size_seat_and_feet(built, queries):
    mesh, _ = built["human-sitting"]
    lo, hi = mesh.bounds
    assert 1.5 <= np.linalg.norm(hi - lo) <= 1.7
    parts = object_spec("human-sitting").parts
    seat = parts["seat_contact"].point
    assert seat[2] == pytest.approx(SEAT_HEIGHT_M, abs=0.005)
    assert 0.4 <= SEAT_HEIGHT_M <= 0.5
    assert queries.distance_to_mesh(mesh, seat) <= 0.002
    # Nothing under the buttocks: a seat fits there.
    assert (
        queries.segment_hits(
            mesh, seat - np.array([0, 0, 0.001]), seat - np.array([0, 0, 0.44])
        ).size
        == 0
    )
    # Only the feet touch the floor.
    feet = parts["feet"]
    on_floor = mesh.vertices[mesh.vertices[:, 2] < 1e-6]
    assert len(on_floor) >= 4
    assert np.all(on_floor >= feet.lo - 1e-6) and np.all(on_floor <= feet.hi + 1e-6)
    assert object_spec("human-sitting").mass_kg == pytest.approx(75.0)


def test_unknown_name_suggests_close_matches():
    with pytest.raises(ConfigError, match=r"unknown object 'mgu': did you mean 'mug'"):
        object_spec("mgu")
    with pytest.raises(ConfigError, match="'coffee-can'"):
        build_object("coffe-can")
    with pytest.raises(ValueError, match="expected one of"):
        build_object("xyzzy")


def test_build_object_returns_a_fresh_copy():
    mesh = build_object("mug")
    mesh.vertices[:] = 0.0
    assert np.ptp(build_object("mug").vertices[:, 2]) > 0.05


def test_spec_parts_are_read_only():
    parts = object_spec("mug").parts
    with pytest.raises(TypeError):
        parts["handle"] = parts["cavity"]  # type: ignore[index]


def test_importing_afford_sim_does_not_import_the_mesh_engines():
    code = (
        "import sys, afford_sim; "
        "bad = [m for m in ('trimesh', 'manifold3d', 'afford_sim.scenes') if m in sys.modules]; "
        "sys.exit(1 if bad else 0)"
    )
    assert subprocess.run([sys.executable, "-c", code], check=False).returncode == 0
