"""Triangle-mesh walls (STL) for the DEM: binned triangles + per-particle contact slots.

All mesh walls of a model share one triangle array ``tri (T, 9)`` (vertices a, b, c),
``tri_wall (T,)`` (the wall index, for material, kinematics and tallies) and one uniform
grid that lists, for every cell, the triangles within ``margin`` (= largest particle
radius) of it.  A particle looks at the triangles of its own cell only.

Face, edge and vertex contacts: the contact point is the closest point of each triangle
(:func:`closest_point_triangle`).  A contact point shared by several triangles (an edge
or vertex of the mesh, or the diagonal of a flat quad) is counted once: a triangle's
contact is dropped when its contact point also lies on another triangle that is closer
to the particle, or equally close with a lower index.  So a sphere on a flat face
split into triangles feels one contact, one on a convex edge or vertex feels exactly
the edge/vertex contact, and one in a concave corner feels each face.

History: each particle has ``MESH_SLOTS`` slots (triangle id, tangential/rolling spring)
so up to that many simultaneous mesh contacts keep their history.

Moving meshes: the kinematics row gives the surface velocity (a rotor plate turning
about its own axis needs nothing else); meshes whose shape moves (translation, rotation
of a non-axisymmetric part) have their vertices moved and re-binned every step on the
host (fine for the small meshes of lab apparatus; listed as a known cost).
"""
from __future__ import annotations

import numpy as np

MESH_SLOTS = 4
MESH_TYPE = 99  # wall type code of a mesh entry in the wall arrays (skipped by wall_contact)


class MeshSet:
    """Host + device arrays of all triangle-mesh walls."""

    def __init__(self, meshes: list[tuple[int, object, bool]], margin: float, cell_hint: float,
                 max_cells: int = 2_000_000):
        """meshes: (wall index, mesh, moves_geometry) tuples; margin [m] >= largest radius."""
        self.entries = meshes
        self.margin = float(margin)
        self.cell_hint = float(cell_hint)
        self.max_cells = max_cells
        if meshes:
            self.tri = np.concatenate([m.vertices.reshape(-1, 9) for _, m, _ in meshes]).astype(np.float64)
            self.tri_wall = np.concatenate([np.full(len(m.vertices), w, dtype=np.int32)
                                            for w, m, _ in meshes])
        else:
            self.tri = np.zeros((0, 9))
            self.tri_wall = np.zeros(0, dtype=np.int32)
        self.moving = any(mv for _, _, mv in meshes)
        self.bin()

    def __len__(self) -> int:
        return int(self.tri.shape[0])

    def bin(self) -> None:
        """(Re)build the triangle grid."""
        if len(self) == 0:
            self.lo = np.zeros(3)
            self.inv_cell = 1.0
            self.dims = np.ones(3, dtype=np.int64)
            self.cell_start = np.zeros(2, dtype=np.int64)
            self.tri_index = np.zeros(0, dtype=np.int32)
            return
        v = self.tri.reshape(-1, 3)
        lo = v.min(axis=0) - self.margin
        hi = v.max(axis=0) + self.margin
        cell = max(self.cell_hint, 1e-9)
        dims = np.maximum(np.ceil((hi - lo) / cell).astype(np.int64), 1)
        while dims.prod() > self.max_cells:
            cell *= 1.26
            dims = np.maximum(np.ceil((hi - lo) / cell).astype(np.int64), 1)
        from ..geometry.mesh import TriangleMesh

        mesh = TriangleMesh(self.tri.reshape(-1, 3, 3))
        self.cell_start, self.tri_index = mesh.bin_to_grid(lo, cell, dims, self.margin)
        self.cell_start = np.asarray(self.cell_start, dtype=np.int64)
        self.tri_index = np.asarray(self.tri_index, dtype=np.int32)
        self.lo, self.inv_cell, self.dims = lo, 1.0 / cell, dims

    def advance(self, dt: float, kin: np.ndarray) -> bool:
        """Move the vertices of meshes whose shape moves; True if anything moved."""
        if not self.moving:
            return False
        start = 0
        for w, m, mv in self.entries:
            n = len(m.vertices)
            if mv:
                v = self.tri[start:start + n].reshape(-1, 3)
                vel, om, ap = kin[w, 0:3], kin[w, 3:6], kin[w, 6:9]
                ang = float(np.linalg.norm(om)) * dt
                if ang > 0:
                    k = om / np.linalg.norm(om)
                    r = v - ap
                    c, s = np.cos(ang), np.sin(ang)
                    r = r * c + np.cross(k, r) * s + np.outer(r @ k, k) * (1 - c)
                    v = ap + r
                v = v + vel * dt
                self.tri[start:start + n] = v.reshape(-1, 9)
            start += n
        self.bin()
        return True
