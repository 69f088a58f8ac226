"""Detection judged by independent ground truth (layer above validation).

Labels come from the generated rooms' annotations and exact geometry
(:mod:`afford_sim.evaluation.truth`) and from the per-point object labels of real captures
(:mod:`afford_sim.evaluation.real_scan`), never from an iT's scores; ``validation/
eval_detection.py`` scores every detector variant against them. Importing this package imports
numpy, scipy and :mod:`afford_sim.scenes` (manifold3d); mujoco loads only inside the functions
that scan a room or drop a pose.
"""

from afford_sim.evaluation.config import TruthConfig
from afford_sim.evaluation.detectors import DetectorSet
from afford_sim.evaluation.detectors import EvaluationScene
from afford_sim.evaluation.detectors import score_variants
from afford_sim.evaluation.detectors import top_k_verdicts
from afford_sim.evaluation.footprint import ObjectFootprint
from afford_sim.evaluation.footprint import footprint_from_entry
from afford_sim.evaluation.footprint import footprint_from_points
from afford_sim.evaluation.real_scan import LabelledScan
from afford_sim.evaluation.real_scan import labelled_scan
from afford_sim.evaluation.real_scan import real_place_labels
from afford_sim.evaluation.real_scan import real_scan_pieces
from afford_sim.evaluation.scenes import capture_scene
from afford_sim.evaluation.scenes import room_scene
from afford_sim.evaluation.solids import ConvexSolids
from afford_sim.evaluation.test_points import sample_from_masks
from afford_sim.evaluation.test_points import sample_test_points
from afford_sim.evaluation.truth import TruthScene
from afford_sim.evaluation.truth import affordance_labels, orientation_labels

__all__ = [
    "ConvexSolids",
    "DetectorSet",
    "EvaluationScene",
    "LabelledScan",
    "ObjectFootprint",
    "TruthConfig",
    "TruthScene",
    "affordance_labels",
    "capture_scene",
    "footprint_from_entry",
    "footprint_from_points",
    "labelled_scan",
    "orientation_labels",
    "real_place_labels",
    "real_scan_pieces",
    "room_scene",
    "sample_from_masks",
    "sample_test_points",
    "score_variants",
    "top_k_verdicts",
]
