"""One geometry description for every consumer (DESIGN.md principle 5).

* :mod:`.primitives` -- analytic walls (Plane, Cylinder, Frustum, Disk, Box) packed into
  ``(n_walls, WALL_PARAM_LEN)`` rows for the DEM kernels;
* :mod:`.wall_distance` -- ``@physics`` contact geometry (sphere vs primitive, triangle
  closest point) callable from kernels on CPU and GPU;
* :mod:`.mesh` -- triangle meshes from STL, binned into the DEM cell grid;
* :mod:`.regions` -- insertion / inlet / spray / analysis regions and their set algebra;
* :mod:`.voxelize` -- CFD cell open-volume fractions and :class:`Vessel`.
"""
from .mesh import TriangleMesh, box_mesh
from .primitives import (
    BOX, CYLINDER, DISK, FRUSTUM, PLANE, SIDE_BOTH, SIDE_INSIDE, SIDE_OUTSIDE, TYPE_NAMES,
    WALL_PARAM_LEN, Box, Cylinder, Disk, Frustum, Plane, pack_walls, rotation_matrix,
)
from .regions import (
    BoxRegion, Complement, CylinderRegion, FrustumRegion, HalfSpaceRegion, Intersection, Region,
    SphereRegion, Union,
)
from .validation import GeometryError
from .voxelize import Vessel, fluid_fraction, sub_cell_points

__all__ = [
    "BOX", "CYLINDER", "DISK", "FRUSTUM", "PLANE", "SIDE_BOTH", "SIDE_INSIDE", "SIDE_OUTSIDE",
    "TYPE_NAMES", "WALL_PARAM_LEN", "Box", "BoxRegion", "Complement", "Cylinder",
    "CylinderRegion", "Disk", "Frustum", "FrustumRegion", "GeometryError", "HalfSpaceRegion",
    "Intersection", "Plane", "Region", "SphereRegion", "TriangleMesh", "Union", "Vessel",
    "box_mesh", "fluid_fraction", "pack_walls", "rotation_matrix", "sub_cell_points",
]
