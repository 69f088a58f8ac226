"""Write descriptors/catalogue.toml: the 85 example interactions and how they were placed.

Run from the checkout root: ``python descriptors/make_catalogue.py`` (rewrites the file; prints the
clearance of every explicit pose). The catalogue is the source of truth; this script records how
its explicit poses were computed, so edit either and re-check with ``afford-sim catalogue``.

How the poses are found (all in the scene object's frame, metres):

- Place: the object's bottom-mid on the support's anchor, lifted 3 mm (the authors' default).
  There is no floor scene object, so big things (big-box, chair, stool, pc-case, printer, ...)
  stand on the table; kitchen things on the counter; small boxed and paper things on the shelf.
- Fill: the container stands on the basin floor (3 mm clearance) with the centre of its
  opening straight under the tap outlet; the saucepan is turned -45 degrees so its handle points
  into the basin's corner instead of into its wall. Anchor: the basin floor under the outlet,
  where the container rests; source: the tap outlet. The crop reaches the outlet
  (``crop_radius_m`` = anchor-to-outlet distance + 5 cm) and the bisector is clipped at the
  distance from the container's centre to the outlet (``clip_scale``), so that half of the
  keypoints face the tap (docs/method-notes.md, "Fill sees its source"). Until 2026-12 the
  anchor was the tap outlet with the authors' crop (half the container's diagonal): the
  keypoints then lay 0.3 m from the anchor, their vectors pointed at nothing in the test crop,
  and Fill scored >= 0.94 everywhere.
- Hang (loops: mug, pitcher, headphones, handbag, coat-hanger, umbrella, saucepan): the loop's
  inner top (first surface straight above the centre of its opening part) 3 mm above the top of
  the hook or rail, the loop's axis along the hook's arm or the rail; the saucepan's handle
  points up with the hook through its hanging hole (0.2 mm clearance: the hole is 6.4 mm and the
  hook wire 6 mm in radius). Cap and hat hang by the crown: opening towards the wall, lowered onto
  the hook's tip until 3 mm clear. Anchor: the hook's saddle or the rail's top.
- Sit: human-sitting lowered onto the stool seat until 3 mm clear. Anchor: the seat.
- Settled (issue 11): every Hang example, Place-umbrella (which stood on its ferrule) and
  Place-marker (which rolls) is then released in MuJoCo on its scene object (collision pieces
  within 1 mm of both meshes, viscous damping so that it stops swinging;
  ``afford_sim.validation.equilibrium``), and the pose it comes to rest at, moved clear (3 mm
  up, or the smallest motion up and sideways that leaves the widest gap up to 3 mm), is the
  catalogue's: a descriptor can only predict poses like its example's, and these are poses the
  physics check confirms. MuJoCo 4.0.1.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from afford_sim.descriptors.tensor import place_on_anchor
from afford_sim.geometry.rotations import rpy_matrix
from afford_sim.geometry.transforms import make_pose
from afford_sim.scenes import build_furniture, build_object, object_spec
from afford_sim.scenes.modelling.overlap import intersection_volume, mesh_gap, to_solid
from afford_sim.scenes.modelling.solids import transform

OUT = Path(__file__).resolve().parents[1] / "descriptors" / "catalogue.toml"
LIFT = 0.003
FILL_CROP_MARGIN_M = 0.05
"""The Fill crop reaches this far beyond the tap outlet, metres (the nozzle's end is in it)."""

PLACE = {
    "kitchen_counter": (
        "apple banana bleach bowl casserole coffee-maker cup detergent fork frying-pan glass "
        "knife lemon mug mustard-bottle orange pear pitcher plate pot saucepan spatula sponge "
        "spoon tea-pot toaster wine-bottle"
    ),
    "shelf": (
        "book coffee-can crackers-box marker notebook padlock pencil pudding-box spam-can tape"
    ),
    "table_top": (
        "big-box bin brick bucket cap chair clamps coat-hanger drill flower football hammer "
        "handbag hat headphones lamp laptop nail pc-case pc-monitor pc-mouse plant printer "
        "scissors screwdriver stool tool-box tv-remote umbrella wrench"
    ),
}
ANCHOR_OF = {"kitchen_counter": "counter_top", "shelf": "shelf", "table_top": "table_top"}
PLACE_NOTES = {
    "big-box": "no floor scene object exists: stands on the table",
    "chair": "no floor scene object exists: stands on the table",
    "stool": "no floor scene object exists: stands on the table",
    "pc-case": "no floor scene object exists: stands on the table",
    "printer": "no floor scene object exists: stands on the table",
    "bin": "no floor scene object exists: stands on the table",
    "bucket": "no floor scene object exists: stands on the table",
    "plant": "no floor scene object exists: stands on the table",
    "coat-hanger": "upright on its shoulders, as the object frame has it",
}
FILL = "bin bowl bucket cup glass mug pitcher saucepan".split()
FILL_YAW = {"saucepan": -math.pi / 4}
# name: (scene, anchor, (roll, pitch, yaw), opening part, shift along the arm (m), note)
HANG_LOOPS = {
    "mug": (
        "wall_hook",
        "hook",
        (0.0, 0.0, 0.0),
        "handle_hole",
        0.0,
        "handle over the wall hook's saddle",
    ),
    "pitcher": (
        "coat_stand",
        "hook",
        (0.0, 0.0, 0.0),
        "handle_hole",
        0.0,
        "handle over the coat stand's hook (too deep for the 6 cm wall hook)",
    ),
    "headphones": (
        "coat_stand",
        "hook",
        (0.0, 0.0, 0.0),
        "band_opening",
        0.02,
        "headband over the coat stand's hook, 2 cm in from the saddle (clear of the hook's curl)",
    ),
    "handbag": (
        "coat_stand",
        "hook",
        (0.0, 0.0, 0.0),
        "strap_hole",
        0.0,
        "strap over the coat stand's hook",
    ),
    "coat-hanger": (
        "rack",
        "rail_top",
        (0.0, 0.0, math.pi / 2),
        "hook_opening",
        0.0,
        "hook over the clothes rail, hanger across the rail",
    ),
    "umbrella": (
        "rack",
        "rail_top",
        (0.0, 0.0, math.pi / 2),
        "crook_opening",
        0.0,
        "crook over the clothes rail",
    ),
}


def _fmt(x: float) -> str:
    return repr(round(float(x), 9) + 0.0)


def _inner_top(obj_mesh, rotation, start) -> np.ndarray:
    """First surface point straight above ``rotation @ start`` on the rotated object."""
    solid = transform(to_solid(obj_mesh), make_pose(rotation))
    p0 = rotation @ np.asarray(start, dtype=np.float64)
    hits = solid.ray_cast(tuple(p0), tuple(p0 + np.array([0.0, 0.0, 0.5])))
    return np.asarray(hits[0].position, dtype=np.float64)


def _lower(obj_mesh, scene_mesh, rotation, xy, z_free, z_hit, gap=LIFT, steps=40) -> np.ndarray:
    """Lower the object from a free height until it is ``gap`` clear of the scene object."""

    def pose(z: float) -> np.ndarray:
        return make_pose(rotation, [xy[0], xy[1], z])

    assert intersection_volume(scene_mesh, obj_mesh, pose(z_free)) == 0.0
    for _ in range(steps):
        z = 0.5 * (z_free + z_hit)
        free = intersection_volume(scene_mesh, obj_mesh, pose(z)) == 0.0
        if free and mesh_gap(scene_mesh, obj_mesh, pose(z)) >= gap:
            z_free = z
        else:
            z_hit = z
    return pose(z_free)


def _rpy(rotation: np.ndarray) -> tuple[float, float, float]:
    pitch = -math.asin(max(-1.0, min(1.0, rotation[2, 0])))
    roll = math.atan2(rotation[2, 1], rotation[2, 2])
    yaw = math.atan2(rotation[1, 0], rotation[0, 0])
    assert np.allclose(rpy_matrix(roll, pitch, yaw), rotation, atol=1e-12)
    return roll, pitch, yaw


def _pose_entry(aff, obj, scene, anchor, pose, note, extra="") -> tuple[str, float]:
    roll, pitch, yaw = _rpy(pose[:3, :3])
    t = pose[:3, 3]
    scene_mesh, _ = build_furniture(scene)
    gap = mesh_gap(scene_mesh, build_object(obj), pose)
    angles = "".join(
        f", {k} = {_fmt(v)}"
        for k, v in (("roll_rad", roll), ("pitch_rad", pitch), ("yaw_rad", yaw))
        if abs(v) > 1e-12
    )
    text = (
        f'[[entry]]\nname = "{aff}-{obj}"\naffordance = "{aff}"\nobject = "{obj}"\n'
        f'scene = "{scene}"\nnote = "{note} ({gap * 1000:.1f} mm clear)"\n'
        f'placement = {{ anchor = "{anchor}", translation_m = [{", ".join(_fmt(v) for v in t)}]'
        f"{angles} }}\n{extra}"
    )
    return text, gap


PLACE_SETTLED = {
    "umbrella": "released upright on its ferrule (the object frame's pose) 35 cm before the "
    "anchor, which no umbrella keeps: it topples onto the table",
    "marker": "released lying on the shelf (the object frame's pose); its cap is wider than its "
    "barrel, so it rolls in a circle before it stops",
}
"""Place examples whose object-frame pose is no equilibrium; they rest where they settle."""
PLACE_START_M = {"umbrella": (-0.35, 0.0, 0.0)}
"""Where such an example is released, from its anchor (world frame, metres): the umbrella
topples towards +x, and released over the anchor a third of its 0.84 m hung past the table's
edge at x = 0.6 m, a placement the physics check's "support under the whole footprint" rejects
(issue 11); released 35 cm before the anchor it comes to rest on the table."""
SETTLED_NOTE = "; then let come to rest under gravity in MuJoCo (damped) and lifted clear"


def _settled(obj: str, scene: str, pose: np.ndarray) -> np.ndarray:
    """Where ``obj`` released at ``pose`` on ``scene`` comes to rest, moved clear of it.

    A geometric placement is no equilibrium (a mug on its hook swings by ~50 degrees), and a
    descriptor can only predict poses like its example's, so the examples are the poses the
    physics check confirms (issue 11). Collision pieces within 1 mm of both meshes.
    """
    from afford_sim.validation import ValidationConfig, build_physics_scene
    from afford_sim.validation.equilibrium import rest_pose
    from afford_sim.validation.protocol import motion
    from afford_sim.validation.rigid_body import collision_pieces

    config = ValidationConfig()
    scene_mesh, obj_mesh = build_furniture(scene)[0], build_object(obj)
    parts = collision_pieces(scene_mesh, config, preprocess="off")
    physics = build_physics_scene(
        {f"{scene}/{k}": p for k, p in enumerate(parts)}, obj_mesh, config,
        density_kg_m3=object_spec(obj).density_kg_m3,
    )  # fmt: skip
    rest = rest_pose(physics, pose, config)
    if not rest.at_rest or not rest.touching:
        raise SystemExit(f"{obj} on {scene}: does not come to rest on it ({rest})")
    # move it clear: 3 mm up, or the smallest motion (up, and sideways off a wall it leans on)
    # that leaves the widest gap up to 3 mm (a saucepan's hanging hole is 0.8 mm wider than the
    # hook through it, and the pan rests against the wall)
    moves = [np.array([0.0, 0.0, z]) for z in (LIFT, 0.002, 0.001, 0.0004, 0.0002)]
    moves += [np.array([x, y, z]) for z in (0.0, 0.0002, 0.0004, 0.001) for h in (0.001, 0.002)
              for x, y in ((h, 0.0), (-h, 0.0), (0.0, h), (0.0, -h))]  # fmt: skip
    best = None
    for move in moves:
        out = rest.T_world_object.copy()
        out[:3, 3] += move
        gap = min(mesh_gap(scene_mesh, obj_mesh, out), LIFT)
        key = (round(gap, 5), -float(np.linalg.norm(move)))
        if best is None or key > best[0]:
            best = (key, out)
    assert best is not None
    moved_m, turned_rad = motion(pose, best[1])
    print(f"{obj} on {scene}: comes to rest {moved_m * 1000:.0f} mm and "
          f"{math.degrees(turned_rad):.0f} deg from the geometric placement", flush=True)
    return best[1]


def _fill_reach(obj: str, pose: np.ndarray, sink) -> str:
    """Catalogue lines that make a Fill example see its tap: source, crop and clipping radius."""
    vertices = build_object(obj).vertices
    placed = vertices @ pose[:3, :3].T + pose[:3, 3]
    diag = float(np.linalg.norm(placed.max(axis=0) - placed.min(axis=0)))
    crop = float(np.linalg.norm(sink.tap_outlet - sink.basin_bottom)) + FILL_CROP_MARGIN_M
    to_outlet = float(np.linalg.norm(sink.tap_outlet - placed.mean(axis=0)))
    clip = max(2.0, 2.0 * to_outlet / diag)  # bisector radius 0.5 * clip * diag reaches the outlet
    return f'source = "tap_outlet"\ncrop_radius_m = {_fmt(crop)}\nclip_scale = {_fmt(clip)}\n'


def main() -> None:
    """Write descriptors/catalogue.toml."""
    chunks = [
        "# The affordance catalogue: one example interaction per affordance-object pair.\n"
        "# 84 pairs of the paper plus Hang-mug. Read by afford_sim.io.project.catalogue; "
        "schema in\n"
        "# afford_sim/descriptors/catalogue.py. Written by descriptors/make_catalogue.py, which\n"
        "# documents how every explicit pose was found. Frames: the scene object's, z up, metres.\n"
        "format = 1\n\n[defaults]\nn_object_points = 100000\nn_scene_points = 300000\n"
        "clip_scale = 2.0\n"
    ]
    gaps: dict[str, float] = {}
    texts: dict[str, str] = {}
    # Fill: stand on the basin floor, opening under the tap outlet.
    _, sink = build_furniture("sink_with_tap")
    for obj in FILL:
        rotation = rpy_matrix(0.0, 0.0, FILL_YAW.get(obj, 0.0))
        c = rotation @ object_spec(obj).parts["cavity"].point
        t = [sink.tap_outlet[0] - c[0], sink.tap_outlet[1] - c[1], sink.basin_bottom[2] + LIFT]
        note = "stands on the basin floor, opening under the tap outlet"
        if obj in FILL_YAW:
            note += "; turned so the handle points into the basin's corner"
        pose = make_pose(rotation, t)
        extra = _fill_reach(obj, pose, sink)
        texts[f"Fill-{obj}"], gaps[f"Fill-{obj}"] = _pose_entry(
            "Fill", obj, "sink_with_tap", "basin_bottom", pose, note, extra
        )
    # Hang: loops over hooks and rails.
    for obj, (scene, anchor, rpy, part, shift, note) in HANG_LOOPS.items():
        mesh = build_object(obj)
        _, anchors = build_furniture(scene)
        a = anchors.points()[anchor]
        rotation = rpy_matrix(*rpy)
        top = _inner_top(mesh, rotation, object_spec(obj).parts[part].point)
        # "Along the arm, towards the support": +y for the hooks that point to -y.
        offset = np.array([0.0, shift, LIFT])
        pose = _settled(obj, scene, make_pose(rotation, a + offset - top))
        texts[f"Hang-{obj}"], gaps[f"Hang-{obj}"] = _pose_entry(
            "Hang", obj, scene, anchor, pose, note + SETTLED_NOTE
        )
    # Hang-saucepan: handle straight up, hole axis along the wall hook's arm (y).
    tilt = math.radians(12.0)
    hole = object_spec("saucepan").parts["handle_hole"]
    handle_dir = np.array([math.cos(tilt), 0.0, math.sin(tilt)])
    src = np.stack([handle_dir, hole.axis, np.cross(handle_dir, hole.axis)], axis=1)
    dst = np.stack([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]], axis=1)
    rotation = dst @ src.T
    mesh = build_object("saucepan")
    _, hook = build_furniture("wall_hook")
    top = _inner_top(mesh, rotation, hole.point)
    pose = make_pose(rotation, hook.hook + np.array([0.0, 0.01, 0.0002]) - top)
    pose = _settled("saucepan", "wall_hook", pose)
    texts["Hang-saucepan"], gaps["Hang-saucepan"] = _pose_entry(
        "Hang",
        "saucepan",
        "wall_hook",
        "hook",
        pose,
        "handle up, the wall hook's arm through the hanging hole 1 cm in from the saddle"
        + SETTLED_NOTE,
    )
    # Hang-cap, Hang-hat: crown opening towards the wall, lowered onto the hook's tip.
    hook_mesh, _ = build_furniture("wall_hook")
    for obj, x in (("cap", 0.04), ("hat", 0.0)):
        rotation = rpy_matrix(math.pi / 2, 0.0, 0.0)
        pose = _lower(build_object(obj), hook_mesh, rotation, (x, -0.013), 1.60, 1.50)
        pose = _settled(obj, "wall_hook", pose)
        texts[f"Hang-{obj}"], gaps[f"Hang-{obj}"] = _pose_entry(
            "Hang",
            obj,
            "wall_hook",
            "hook",
            pose,
            "crown opening towards the wall, resting on the hook's tip" + SETTLED_NOTE,
        )
    # Sit: lowered onto the stool seat.
    stool_mesh, stool = build_furniture("stool")
    human = build_object("human-sitting")
    c = object_spec("human-sitting").parts["seat_contact"].point
    xy = stool.seat[:2] - c[:2]
    z0 = stool.seat[2] - c[2]
    pose = _lower(human, stool_mesh, np.eye(3), xy, z0 + 0.05, z0 - 0.01)
    texts["Sit-human-sitting"], gaps["Sit-human-sitting"] = _pose_entry(
        "Sit",
        "human-sitting",
        "stool",
        "seat",
        pose,
        "seat contact over the stool seat centre, lowered until clear",
    )
    # Place: bottom-mid on the support's anchor.
    for scene, names in PLACE.items():
        for obj in names.split():
            note = PLACE_NOTES.get(obj, "")
            if obj in PLACE_SETTLED:  # no stable pose in its own frame: where it comes to rest
                anchor = ANCHOR_OF[scene]
                start = place_on_anchor(build_object(obj).vertices,
                                        build_furniture(scene)[1].points()[anchor], LIFT)
                start[:3, 3] += PLACE_START_M.get(obj, (0.0, 0.0, 0.0))
                pose = _settled(obj, scene, start)
                texts[f"Place-{obj}"], gaps[f"Place-{obj}"] = _pose_entry(
                    "Place", obj, scene, anchor, pose, PLACE_SETTLED[obj] + SETTLED_NOTE
                )
                continue
            texts[f"Place-{obj}"] = (
                f'[[entry]]\nname = "Place-{obj}"\naffordance = "Place"\nobject = "{obj}"\n'
                f'scene = "{scene}"\n'
                + (f'note = "{note}"\n' if note else "")
                + f'placement = {{ anchor = "{ANCHOR_OF[scene]}", lift_m = {LIFT} }}\n'
            )
    order = {"Fill": 0, "Hang": 1, "Place": 2, "Sit": 3}
    names = sorted(texts, key=lambda n: (order[n.split("-")[0]], n == "Hang-mug", n))
    chunks += [texts[n] for n in names]
    OUT.write_text("\n".join(chunks), encoding="utf-8")
    for name, gap in gaps.items():
        print(f"{name:20s} clear by {gap * 1000:.2f} mm")
    print(f"wrote {OUT} ({len(chunks) - 1} entries)")


if __name__ == "__main__":
    main()
