"""Solids from planar cross-sections: extrusions, solids of revolution, bent wires, vessels.

Angles are in degrees here (and only here) because manifold3d takes degrees and multiples of 90
are then exact; every such argument says so in its name (``*_deg``). A profile of revolution is
an ``(n, 2)`` array of ``(r, z)`` points, metres, revolved about the z axis. A polygon in a
plane is an ``(n, 2)`` array of ``(u, v)`` points, metres, with the axes given by ``plane``:
``"xy"`` (u = x, v = y, normal +z), ``"xz"`` (u = x, v = z, normal -y), ``"yz"`` (u = y,
v = z, normal +x).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from afford_sim.scenes.modelling.solids import RESOLUTION, Solid, _affine, m3

__all__ = [
    "Plane",
    "Vessel",
    "arc_tube",
    "extrude",
    "revolve",
    "rounded_rectangle",
    "vessel",
]

Plane = Literal["xy", "xz", "yz"]

_PLANE_AXES: dict[str, np.ndarray] = {
    # Columns are (u, v, normal); each matrix is a proper rotation (det = +1).
    "xy": np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]),
    "xz": np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]]),
    "yz": np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]),
}


def arc_tube(
    center: ArrayLike,
    major_radius: float,
    minor_radius: float,
    start_deg: float = 0.0,
    sweep_deg: float = 360.0,
    plane: Plane = "xy",
    segments: int = 0,
    minor_segments: int = 0,
    width: float | None = None,
) -> Solid:
    """Torus or part of one: a round wire (or flat band) bent along a circular arc.

    Parameters
    ----------
    center : (3,) float64
        Centre of the arc, metres.
    major_radius : float
        Radius of the arc (to the wire's centre line), metres.
    minor_radius : float
        Radius of the wire, metres.
    start_deg : float
        Angle where the arc starts, degrees, measured in ``plane`` from its u axis towards v.
    sweep_deg : float
        Angle the arc covers, degrees (360 for a closed torus).
    plane : {"xy", "xz", "yz"}
        Plane of the arc (see the module docstring for its axes).
    segments : int
        Segments along a full turn of the arc; 0 means ``RESOLUTION.round``.
    minor_segments : int
        Segments around the wire; 0 means ``RESOLUTION.small``.
    width : float, optional
        Make a flat band instead of a round wire: its cross-section is a rounded rectangle
        ``2 * minor_radius`` thick (radially) and ``width`` wide (along the plane normal),
        metres.

    Returns
    -------
    solid : Solid
        The arc; a partial arc has flat end caps.
    """
    n_major = segments or RESOLUTION.round
    n_minor = minor_segments or RESOLUTION.small
    if width is None:
        section = m3.CrossSection.circle(minor_radius, n_minor)
    else:
        corner = 0.5 * min(minor_radius, width / 2)
        section = _cross_section([rounded_rectangle((2 * minor_radius, width), corner, n_minor)])
    section = section.translate((major_radius, 0.0))
    n_arc = max(3, round(n_major * min(sweep_deg, 360.0) / 360.0))
    if sweep_deg >= 360.0:
        local = m3.CrossSection.revolve(section, n_major)
    else:
        local = m3.CrossSection.revolve(section, n_arc, sweep_deg)
    local = local.rotate((0.0, 0.0, start_deg))
    return local.transform(_affine(_PLANE_AXES[plane], center))


def _cross_section(contours: Sequence[ArrayLike]) -> m3.CrossSection:
    polys = [np.ascontiguousarray(np.asarray(c, dtype=np.float64).reshape(-1, 2)) for c in contours]
    # manifold3d 4 dropped FillRule (its constructor reads contours by the positive rule only)
    # and added the even-odd constructor; 3.5 has only the FillRule argument.
    even_odd = getattr(m3.CrossSection, "even_odd", None)
    if even_odd is not None:
        return even_odd(polys)
    return m3.CrossSection(polys, m3.FillRule.EvenOdd)


def rounded_rectangle(size: ArrayLike, radius: float, segments: int = 0) -> np.ndarray:
    """Outline of a rectangle with rounded corners, centred on the origin.

    Parameters
    ----------
    size : (2,) float64
        Width and height, metres.
    radius : float
        Corner radius, metres (``< min(size) / 2``).
    segments : int
        Segments of a full circle used for the corners; 0 means ``RESOLUTION.small * 2``.

    Returns
    -------
    outline : (n, 2) float64
        Counter-clockwise outline, metres.
    """
    w, h = (float(s) for s in np.asarray(size, dtype=np.float64).reshape(2))
    n = max(1, (segments or RESOLUTION.small * 2) // 4)
    corners = [
        (w / 2 - radius, h / 2 - radius),
        (-w / 2 + radius, h / 2 - radius),
        (-w / 2 + radius, -h / 2 + radius),
        (w / 2 - radius, -h / 2 + radius),
    ]
    out = []
    for k, (cx, cy) in enumerate(corners):
        for a in np.linspace(0.0, np.pi / 2, n + 1):
            ang = a + k * np.pi / 2
            out.append((cx + radius * np.cos(ang), cy + radius * np.sin(ang)))
    return np.asarray(out)


def extrude(
    contours: Sequence[ArrayLike],
    thickness: float,
    plane: Plane = "xy",
    offset: float = 0.0,
) -> Solid:
    """Prism from planar polygons (holes allowed: contours combine by the even-odd rule).

    Parameters
    ----------
    contours : sequence of (n, 2) float64
        Closed outlines in the ``plane`` coordinates ``(u, v)``, metres.
    thickness : float
        Extent along the plane normal, metres; the prism spans
        ``[offset - thickness / 2, offset + thickness / 2]`` along the normal.
    plane : {"xy", "xz", "yz"}
        Plane of the outlines.
    offset : float
        Position of the prism's mid-plane along the normal, metres.

    Returns
    -------
    solid : Solid
        The prism.
    """
    local = (
        _cross_section(contours).extrude(thickness).translate((0.0, 0.0, offset - thickness / 2))
    )
    return local.transform(_affine(_PLANE_AXES[plane], (0.0, 0.0, 0.0)))


def revolve(profile: ArrayLike, segments: int = 0) -> Solid:
    """Solid of revolution about the z axis.

    Parameters
    ----------
    profile : (n, 2) float64
        Closed outline of ``(r, z)`` points with ``r >= 0``, metres; points on the axis
        (``r == 0``) close the solid there.
    segments : int
        Segments around the axis; 0 means ``RESOLUTION.round``.

    Returns
    -------
    solid : Solid
        The solid.
    """
    return _cross_section([profile]).revolve(segments or RESOLUTION.round)


@dataclass(frozen=True)
class Vessel:
    """The solids of an open vessel of revolution and where its cavity is.

    Attributes
    ----------
    body : Solid
        The filled outer body.
    cavity : Solid
        The inside, open through the rim (it reaches above the rim).
    mouth_radius : float
        Radius of the opening through the rim, metres.
    floor_height : float
        Height of the cavity's floor on the axis, metres.
    """

    body: Solid
    cavity: Solid
    mouth_radius: float
    floor_height: float


def vessel(
    outer: ArrayLike,
    wall: float,
    bottom: float | None = None,
    segments: int = 0,
) -> Vessel:
    """Outer body and cavity of an open-topped vessel of revolution.

    The caller unions handles or spouts with ``body`` and then subtracts ``cavity``, so nothing
    attached pokes into the inside: ``vessel = (body + handle) - cavity``.

    Parameters
    ----------
    outer : (n, 2) float64
        Outer surface as ``(r, z)`` points from the bottom (``z == 0``) to the rim (largest
        ``z``), ``r > 0``, metres.
    wall : float
        Wall thickness, metres.
    bottom : float, optional
        Bottom thickness (``>= wall``), metres; ``None`` means ``wall``.
    segments : int
        Segments around the axis; 0 means ``RESOLUTION.round``.

    Returns
    -------
    vessel : Vessel
        Body, cavity, mouth radius and floor height.
    """
    pts = np.asarray(outer, dtype=np.float64).reshape(-1, 2)
    n = segments or RESOLUTION.round
    mirrored = np.concatenate([pts[::-1] * [-1.0, 1.0], pts])
    full = _cross_section([mirrored])
    body = full.revolve(n)
    top = float(pts[-1, 1])
    inner = full.offset(-wall, m3.JoinType.Miter, 2.0)
    # Open the top: a column as wide as the inner region's flat top (so a sloped wall keeps its
    # full thickness up to the rim), reaching from just inside the cavity to above the rim.
    inner_pts = np.concatenate([np.asarray(c) for c in inner.to_polygons()])
    inner_top = float(inner_pts[:, 1].max())
    r_open = float(np.abs(inner_pts[inner_pts[:, 1] > inner_top - 1e-9, 0]).max())
    overlap = 0.05 * wall
    mouth = m3.CrossSection.square((2 * r_open, top - inner_top + overlap + 0.05)).translate(
        (-r_open, inner_top - overlap)
    )
    inside = inner + mouth
    floor = max(bottom if bottom is not None else wall, wall)
    if floor > wall:
        inside = inside - m3.CrossSection.square((4 * float(pts[:, 0].max()), floor)).translate(
            (-2 * float(pts[:, 0].max()), 0.0)
        )
    return Vessel(body, inside.revolve(n), r_open, floor)
