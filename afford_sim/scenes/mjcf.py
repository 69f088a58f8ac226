"""MJCF export of a procedural scene: every convex piece as one static mesh geom.

MuJoCo collides (and, for a mesh given by vertices only, renders) a mesh geom as the convex hull
of its vertices, so concave parts must be split into convex pieces. The scenes of
:mod:`afford_sim.scenes.rooms.generate` are built from convex pieces only (boxes, wedges and n-gon
prisms; the sink's basin is a box cavity framed by four worktop blocks), so the export is exact:
the only approximation is the faceting of round things (16- or 20-sided prisms, the same in the
mesh and in the MJCF). Each geom is named ``"<part>/<k>"`` and sits directly in the worldbody
(static). The model has no cameras: scans add theirs at run time. Pure string building; nothing
here imports mujoco.
"""

from __future__ import annotations

from xml.sax.saxutils import quoteattr

import numpy as np

from afford_sim.scenes.rooms.generate import Scene

__all__ = ["MATERIAL_RGBA", "scene_to_mjcf"]

MATERIAL_RGBA: dict[str, tuple[float, float, float, float]] = {
    "floor": (0.55, 0.5, 0.45, 1.0),
    "wall": (0.9, 0.9, 0.87, 1.0),
    "counter": (0.75, 0.72, 0.68, 1.0),
    "sink": (0.7, 0.72, 0.75, 1.0),
    "wall_shelf": (0.6, 0.45, 0.3, 1.0),
    "bookshelf": (0.55, 0.4, 0.28, 1.0),
    "hook_rail": (0.35, 0.35, 0.38, 1.0),
    "table": (0.62, 0.46, 0.3, 1.0),
    "desk": (0.8, 0.8, 0.78, 1.0),
    "coffee_table": (0.45, 0.32, 0.22, 1.0),
    "chair": (0.3, 0.3, 0.34, 1.0),
    "stool": (0.5, 0.38, 0.26, 1.0),
    "sofa": (0.3, 0.4, 0.55, 1.0),
    "coat_stand": (0.25, 0.2, 0.18, 1.0),
}
"""Colour of each part kind (red, green, blue, alpha in [0, 1])."""

_OFFSCREEN = (1280, 960)
"""Default offscreen buffer (width, height), pixels: large enough for 640 x 480 scans."""


def _numbers(values: np.ndarray) -> str:
    return " ".join(f"{v:.6f}".rstrip("0").rstrip(".") or "0" for v in values.ravel())


def scene_to_mjcf(scene: Scene, model_name: str | None = None) -> str:
    """Write a scene as an MJCF document.

    Parameters
    ----------
    scene : Scene
        A generated scene.
    model_name : str, optional
        Model name; ``"afford_sim_<kind>"`` by default.

    Returns
    -------
    xml : str
        MJCF with one mesh asset and one static geom per convex piece (``scene.n_pieces``
        geoms), a directional light and a headlight, and an offscreen buffer of 1280 x 960.
    """
    name = model_name or f"afford_sim_{scene.kind}"
    w, h = _OFFSCREEN
    lines = [
        f"<mujoco model={quoteattr(name)}>",
        '  <compiler angle="radian"/>',
        '  <option gravity="0 0 -9.81"/>',
        "  <visual>",
        f'    <global offwidth="{w}" offheight="{h}"/>',
        '    <headlight ambient="0.35 0.35 0.35" diffuse="0.4 0.4 0.4"/>',
        "  </visual>",
        "  <asset>",
    ]
    kinds = sorted({p.kind for p in scene.parts})
    for kind in kinds:
        rgba = _numbers(np.array(MATERIAL_RGBA.get(kind, (0.6, 0.6, 0.6, 1.0))))
        lines.append(f'    <material name="{kind}" rgba="{rgba}"/>')
    for part in scene.parts:
        for k, piece in enumerate(part.pieces):
            lines.append(f"    <mesh name={quoteattr(f'{part.name}/{k}')} "
                         f'vertex="{_numbers(piece)}"/>')  # fmt: skip
    lines += ["  </asset>", "  <worldbody>"]
    cx, cy, top = scene.room_size_m[0] / 2, scene.room_size_m[1] / 2, scene.room_size_m[2]
    lines.append(
        f'    <light name="sun" directional="true" pos="{cx:.3f} {cy:.3f} {top + 2:.3f}" '
        'dir="0.3 0.2 -1" diffuse="0.6 0.6 0.6"/>'
    )
    for part in scene.parts:
        for k in range(len(part.pieces)):
            geom = quoteattr(f"{part.name}/{k}")
            lines.append(f'    <geom name={geom} type="mesh" mesh={geom} material="{part.kind}"/>')
    lines += ["  </worldbody>", "</mujoco>", ""]
    return "\n".join(lines)
