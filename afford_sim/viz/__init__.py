"""Visual logs of afford-sim runs with rerun (an edge package: only the CLI and the demo use it).

Importing :mod:`afford_sim` never imports this package or rerun; importing it raises
:class:`~afford_sim.errors.DependencyNotInstalled` with the ``pip`` line when rerun-sdk is
missing. Entity paths and timelines: :mod:`afford_sim.viz.blueprint`.

Examples
--------
>>> from afford_sim.viz import recording, log_detection_run  # doctest: +SKIP
>>> with recording(rrd_path="run.rrd") as rec:  # doctest: +SKIP
...     log_detection_run(rec, scene_points=scene, test_points=test, detections=dets)
"""

# recordings
from afford_sim.viz.session import add_rerun_arguments
from afford_sim.viz.session import close_recording
from afford_sim.viz.session import open_recording
from afford_sim.viz.session import recording
from afford_sim.viz.session import recording_from_args

# layout
from afford_sim.viz.blueprint import default_blueprint

# logging
from afford_sim.viz.rerun_log import log_detection_run
from afford_sim.viz.rerun_log import log_detections
from afford_sim.viz.rerun_log import log_object_poses
from afford_sim.viz.rerun_log import log_scene
from afford_sim.viz.rerun_log import log_test_points
from afford_sim.viz.rerun_log import log_trajectory

# colours and names
from afford_sim.viz.detection_records import affordance_color
from afford_sim.viz.detection_records import display_name
from afford_sim.viz.detection_records import verdict_color

__all__ = [
    "add_rerun_arguments",
    "affordance_color",
    "close_recording",
    "default_blueprint",
    "display_name",
    "log_detection_run",
    "log_detections",
    "log_object_poses",
    "log_scene",
    "log_test_points",
    "log_trajectory",
    "open_recording",
    "recording",
    "recording_from_args",
    "verdict_color",
]
