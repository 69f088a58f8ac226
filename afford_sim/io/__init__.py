"""The file edge: the only place that parses or writes geometry files.

Readers return :class:`~afford_sim.geometry.PointCloud` or
:class:`~afford_sim.geometry.TriangleMesh`; every fault raises
:class:`~afford_sim.errors.InputFileError` or its subclass
:class:`~afford_sim.errors.FileFormatError` with the file name and a remedy. Writers are atomic.
"""


# front door
from afford_sim.io.formats.load import SUPPORTED_EXTENSIONS
from afford_sim.io.formats.load import file_sha256
from afford_sim.io.formats.load import files_sha256
from afford_sim.io.formats.load import load_points
from afford_sim.io.formats.load import read_geometry
from afford_sim.io.formats.load import write_mesh
from afford_sim.io.formats.load import write_points

# formats
from afford_sim.io.formats.npz import read_npz
from afford_sim.io.formats.npz import write_npz
from afford_sim.io.formats.obj import read_obj
from afford_sim.io.formats.obj import write_obj
from afford_sim.io.formats.pcd import read_pcd
from afford_sim.io.formats.pcd import write_pcd
from afford_sim.io.formats.ply import read_ply
from afford_sim.io.formats.ply import write_ply
from afford_sim.io.formats.stl import read_stl
from afford_sim.io.formats.stl import write_stl

# building blocks
from afford_sim.io.atomic import atomic_open
from afford_sim.io.atomic import atomic_write
from afford_sim.io.formats.lzf import lzf_compress
from afford_sim.io.formats.lzf import lzf_decompress

__all__ = [
    "SUPPORTED_EXTENSIONS",
    "atomic_open",
    "atomic_write",
    "file_sha256",
    "files_sha256",
    "load_points",
    "lzf_compress",
    "lzf_decompress",
    "read_geometry",
    "read_npz",
    "read_obj",
    "read_pcd",
    "read_ply",
    "read_stl",
    "write_mesh",
    "write_npz",
    "write_obj",
    "write_pcd",
    "write_ply",
    "write_points",
    "write_stl",
]
