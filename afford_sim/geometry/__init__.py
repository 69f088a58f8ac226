"""Pure numpy geometry: transforms, rotations, meshes, clouds and surface sampling."""

from afford_sim.geometry.mesh import PointCloud
from afford_sim.geometry.mesh import TriangleMesh
from afford_sim.geometry.sampling import SurfaceSample
from afford_sim.geometry.sampling import sample_surface
from afford_sim.geometry.transforms import invert
from afford_sim.geometry.transforms import make_pose
from afford_sim.geometry.transforms import transform_points

__all__ = [
    "PointCloud",
    "SurfaceSample",
    "TriangleMesh",
    "invert",
    "make_pose",
    "sample_surface",
    "transform_points",
]
