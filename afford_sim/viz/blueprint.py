"""Entity paths, timelines and the default viewer layout of an afford-sim recording.

Entity paths mirror the frames (house rule 14): everything spatial lies under ``world`` (right
handed, z up, metres); plots and tables live outside it so the 3D view does not pick them up.

========================================  ==================================================
entity                                    content
========================================  ==================================================
``world``                                 ``ViewCoordinates.RIGHT_HAND_Z_UP`` (static)
``world/scene``                           scene cloud, ``Points3D`` (static)
``world/scene/normals``                   a subsample of the scene normals, ``Arrows3D``
``world/test_points``                     tested points, ``Points3D`` (static)
``world/detections``                      detection points coloured by affordance, labels,
                                          ``AnnotationContext`` with one class per affordance
``world/detections/<i>/<affordance>``     query object at detection ``i``'s pose: static
                                          ``Transform3D`` and ``Mesh3D`` coloured by verdict
``world/trajectories/<i>/<affordance>``   the simulated object over ``sim_time``
``world/trajectories/<i>/path``           its path, ``LineStrips3D`` (static)
``scores/<affordance>``                   detection scores, ``Scalars`` on ``detection``
``detections_table``                      one ``AnyValues`` row per detection on ``detection``
``detections_summary``                    markdown ``TextDocument``: counts per affordance
========================================  ==================================================
"""

from __future__ import annotations

from afford_sim.viz._rerun import rrb

__all__ = [
    "DETECTIONS",
    "DETECTION_TIMELINE",
    "SCENE",
    "SCORES",
    "SIM_TIMELINE",
    "SUMMARY",
    "TABLE",
    "TEST_POINTS",
    "TRAJECTORIES",
    "WORLD",
    "default_blueprint",
]

WORLD = "world"
"""Root of everything spatial; world frame, metres, z up."""
SCENE = "world/scene"
"""Scene point cloud."""
TEST_POINTS = "world/test_points"
"""Test points the descriptors were scored at."""
DETECTIONS = "world/detections"
"""Detection points; per-detection object poses are its children ``<i>/<affordance>``."""
TRAJECTORIES = "world/trajectories"
"""Simulated objects over ``sim_time``: ``<i>/<affordance>`` and ``<i>/path``."""
SCORES = "scores"
"""Score plots, one entity per affordance."""
TABLE = "detections_table"
"""Detection table: one ``AnyValues`` row per detection on the ``detection`` timeline."""
SUMMARY = "detections_summary"
"""Markdown summary of the detections per affordance."""
DETECTION_TIMELINE = "detection"
"""Sequence timeline: the index of a detection in its (score-sorted) list."""
SIM_TIMELINE = "sim_time"
"""Duration timeline: simulated time of a physics check, seconds."""


def default_blueprint() -> rrb.Blueprint:
    """Build the default layout: a 3D view of ``world``, the detection table and score plots.

    Returns
    -------
    blueprint : rerun.blueprint.Blueprint
        ``Horizontal(Spatial3DView("world"), Vertical(Tabs(DataframeView("detections_table"),
        TextDocumentView("detections_summary")), TimeSeriesView("scores")))``. The table view
        queries the ``detection`` timeline, so it shows one row per detection.
    """
    table = rrb.DataframeView(
        origin=TABLE,
        name="Detections",
        query=rrb.archetypes.DataframeQuery(timeline=DETECTION_TIMELINE),
    )
    summary = rrb.TextDocumentView(origin=SUMMARY, name="Summary")
    scores = rrb.TimeSeriesView(origin=SCORES, name="Scores by detection")
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(origin=WORLD, name="World"),
            rrb.Vertical(rrb.Tabs(table, summary), scores, row_shares=[3, 2]),
            column_shares=[3, 2],
        ),
        collapse_panels=False,
    )
