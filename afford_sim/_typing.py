"""Type aliases used in public signatures (trimesh ``typed.py`` pattern).

The aliases carry no shape at run time; every docstring states the shape, frame and unit.
"""

from __future__ import annotations

from typing import TypeAlias

import numpy as np
from numpy.typing import NDArray

__all__ = ["Array", "Indices", "Points3", "Pose", "Poses", "Rotation", "Vector3"]

Array: TypeAlias = NDArray[np.float64]
"""Any float64 array."""
Points3: TypeAlias = NDArray[np.float64]
"""(n, 3) float64 points or vectors, metres."""
Vector3: TypeAlias = NDArray[np.float64]
"""(3,) float64 point or vector, metres."""
Pose: TypeAlias = NDArray[np.float64]
"""(4, 4) float64 homogeneous rigid transform ``T_to_from``, column-vector convention."""
Poses: TypeAlias = NDArray[np.float64]
"""(k, 4, 4) float64 batch of poses."""
Rotation: TypeAlias = NDArray[np.float64]
"""(3, 3) float64 rotation matrix."""
Indices: TypeAlias = NDArray[np.intp]
"""(n,) integer indices."""
