"""Triangle meshes (from STL) for DEM walls and closed-surface regions.

A :class:`TriangleMesh` holds ``vertices (T, 3, 3)`` float64 [m] (triangle, corner,
xyz).  For the kernels, :meth:`TriangleMesh.flat` gives ``(T, 9)`` rows (a, b, c) read by
:func:`granulab.geometry.wall_distance.triangle_contact`, and :meth:`bin_to_grid` gives a
CSR list of the triangles near each cell of the DEM cell grid.  A closed mesh is also a
region (``contains`` by the generalised winding number, ``bounds``, ``volume``), so an
STL vessel can feed the CFD fluid-fraction mask.
"""
from __future__ import annotations

import logging
import math

import numpy as np

from .primitives import rotation_matrix
from .validation import GeometryError, as_float, as_point

log = logging.getLogger(__name__)


class TriangleMesh:
    """Triangles ``vertices (T, 3, 3)`` [m]; corner order a, b, c (normal = (b-a) x (c-a))."""

    def __init__(self, vertices, name: str = ""):
        v = np.array(vertices, dtype=np.float64)
        if v.ndim != 3 or v.shape[1:] != (3, 3):
            raise GeometryError(f"TriangleMesh.vertices must have shape (T, 3, 3), got {v.shape}")
        if not np.all(np.isfinite(v)):
            raise GeometryError("TriangleMesh.vertices contain non-finite coordinates")
        self.vertices = v
        self.name = name

    # -- construction ---------------------------------------------------------------
    @classmethod
    def from_stl(cls, path, scale: float = 1.0) -> TriangleMesh:
        """Read an STL file (binary or ASCII); ``scale`` converts file units to m (1e-3 for mm)."""
        from ..io.stl import read_stl

        scale = as_float(scale, "scale", "TriangleMesh.from_stl", low=0.0, low_open=True)
        return cls(read_stl(path) * scale, name=str(path))

    def __len__(self) -> int:
        return self.vertices.shape[0]

    @property
    def n_triangles(self) -> int:
        return self.vertices.shape[0]

    def flat(self) -> np.ndarray:
        """``(T, 9)`` C-contiguous float64 rows ax ay az bx by bz cx cy cz for the kernels."""
        return np.ascontiguousarray(self.vertices.reshape(-1, 9))

    # -- measures ---------------------------------------------------------------------
    def normals(self) -> np.ndarray:
        """Unit face normals (T, 3) ((b-a) x (c-a) normalised; zero for zero-area triangles)."""
        n = np.cross(self.vertices[:, 1] - self.vertices[:, 0], self.vertices[:, 2] - self.vertices[:, 0])
        norm = np.linalg.norm(n, axis=1, keepdims=True)
        return np.divide(n, norm, out=np.zeros_like(n), where=norm > 0)

    def areas(self) -> np.ndarray:
        """Triangle areas (T,) [m^2]."""
        n = np.cross(self.vertices[:, 1] - self.vertices[:, 0], self.vertices[:, 2] - self.vertices[:, 0])
        return 0.5 * np.linalg.norm(n, axis=1)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Axis-aligned bounding box (lo (3,), hi (3,)) [m]."""
        pts = self.vertices.reshape(-1, 3)
        return pts.min(axis=0), pts.max(axis=0)

    def volume(self) -> float:
        """Enclosed volume [m^3] of a closed, consistently outward-oriented mesh
        (divergence theorem: sum of a·(b x c)/6)."""
        a, b, c = self.vertices[:, 0], self.vertices[:, 1], self.vertices[:, 2]
        return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)

    def winding_number(self, points, chunk_elems: int = 2_000_000) -> np.ndarray:
        """Generalised winding number (n,) of the surface around each point: 1 inside a
        closed outward-oriented mesh, 0 outside (solid angle per triangle by Van Oosterom
        & Strackee 1983, tan(Ω/2) = a·(b×c) / (|a||b||c| + (a·b)|c| + (a·c)|b| + (b·c)|a|))."""
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        out = np.empty(pts.shape[0])
        step = max(1, chunk_elems // max(1, len(self)))
        for s in range(0, pts.shape[0], step):
            p = pts[s:s + step, None, None, :]
            r = self.vertices[None, :, :, :] - p  # (m, T, 3, 3)
            a, b, c = r[:, :, 0], r[:, :, 1], r[:, :, 2]
            la, lb, lc = (np.linalg.norm(x, axis=-1) for x in (a, b, c))
            num = np.einsum("mti,mti->mt", a, np.cross(b, c))
            den = (la * lb * lc + np.einsum("mti,mti->mt", a, b) * lc
                   + np.einsum("mti,mti->mt", a, c) * lb + np.einsum("mti,mti->mt", b, c) * la)
            out[s:s + step] = np.arctan2(num, den).sum(axis=1) / (2.0 * math.pi)
        return out

    def contains(self, points) -> np.ndarray:
        """Points (n, 3) inside the closed mesh -> bool (n,) (winding number > 1/2)."""
        return self.winding_number(points) > 0.5

    # -- transforms (new meshes) -------------------------------------------------------
    def translated(self, dv) -> TriangleMesh:
        return TriangleMesh(self.vertices + as_point(dv, "dv", "TriangleMesh.translated"), self.name)

    def scaled(self, factor: float, about=(0.0, 0.0, 0.0)) -> TriangleMesh:
        f = as_float(factor, "factor", "TriangleMesh.scaled", low=0.0, low_open=True)
        c = as_point(about, "about", "TriangleMesh.scaled")
        return TriangleMesh(c + (self.vertices - c) * f, self.name)

    def rotated(self, axis_point, axis_dir, angle: float) -> TriangleMesh:
        """Rotated by ``angle`` [rad] (right-handed) about the line through axis_point."""
        o = as_point(axis_point, "axis_point", "TriangleMesh.rotated")
        rot = rotation_matrix(axis_dir, float(angle))
        return TriangleMesh(o + (self.vertices - o) @ rot.T, self.name)

    def without_degenerate(self, rel_area: float = 1e-12) -> TriangleMesh:
        """Copy without triangles whose area < rel_area x (bounding-box diagonal)^2."""
        lo, hi = self.bounds() if len(self) else (np.zeros(3), np.zeros(3))
        keep = self.areas() >= rel_area * float(np.sum((hi - lo) ** 2))
        if not keep.all():
            log.info("mesh %s: dropped %d zero-area triangles", self.name, int((~keep).sum()))
        return TriangleMesh(self.vertices[keep], self.name)

    # -- binning ------------------------------------------------------------------------
    def bin_to_grid(self, origin, cell_size, dims, margin: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """CSR list of the triangles whose bounding box, inflated by ``margin`` [m],
        overlaps each cell of a uniform grid.

        ``origin`` (3,) [m] lower corner; ``cell_size`` [m] scalar or (3,); ``dims``
        (nx, ny, nz).  Cells are half-open, cell (ix, iy, iz) = [o + i h, o + (i+1) h);
        a box [lo, hi] overlaps it when lo < o + (i+1) h and hi >= o + i h.  Cell id =
        ix + nx (iy + ny iz) (x fastest).  Returns ``cell_start (ncells+1,) int64`` and
        ``tri_index (M,) int32``: cell c holds tri_index[cell_start[c]:cell_start[c+1]]
        (ascending).  With margin >= the largest particle radius (+ skin), every triangle
        a particle can touch is listed in the cell of its centre.
        """
        o = as_point(origin, "origin", "TriangleMesh.bin_to_grid")
        h = np.broadcast_to(np.asarray(cell_size, dtype=np.float64), (3,)).copy()
        if not np.all(np.isfinite(h) & (h > 0)):
            raise GeometryError(f"TriangleMesh.bin_to_grid cell_size = {cell_size!r} must be > 0 [m]")
        n = np.asarray(dims, dtype=np.int64).reshape(-1)
        if n.shape != (3,) or np.any(n < 1):
            raise GeometryError(f"TriangleMesh.bin_to_grid dims = {dims!r} must be 3 integers >= 1")
        margin = as_float(margin, "margin", "TriangleMesh.bin_to_grid", low=0.0)
        ncells = int(np.prod(n))
        if len(self) == 0:
            return np.zeros(ncells + 1, dtype=np.int64), np.zeros(0, dtype=np.int32)
        lo = self.vertices.min(axis=1) - margin
        hi = self.vertices.max(axis=1) + margin
        i_lo = np.floor((lo - o) / h).astype(np.int64)
        i_hi = np.floor((hi - o) / h).astype(np.int64)
        inside = np.all((i_hi >= 0) & (i_lo <= n - 1), axis=1)
        i_lo = np.clip(i_lo, 0, n - 1)
        i_hi = np.clip(i_hi, 0, n - 1)
        ext = np.where(inside[:, None], i_hi - i_lo + 1, 0)
        counts = ext.prod(axis=1)
        total = int(counts.sum())
        tri = np.repeat(np.arange(len(self), dtype=np.int64), counts)
        first = np.cumsum(counts) - counts
        k = np.arange(total, dtype=np.int64) - np.repeat(first, counts)
        ex = ext[tri, 0]
        ey = ext[tri, 1]
        ix = i_lo[tri, 0] + k % ex
        iy = i_lo[tri, 1] + (k // ex) % ey
        iz = i_lo[tri, 2] + k // (ex * ey)
        cell = ix + n[0] * (iy + n[1] * iz)
        order = np.argsort(cell, kind="stable")
        tri_index = tri[order].astype(np.int32)
        cell_start = np.zeros(ncells + 1, dtype=np.int64)
        np.cumsum(np.bincount(cell, minlength=ncells), out=cell_start[1:])
        return cell_start, tri_index


def box_mesh(lo, hi) -> TriangleMesh:
    """The 12-triangle surface of the axis-aligned box [lo, hi], outward normals."""
    lo = as_point(lo, "lo", "box_mesh")
    hi = as_point(hi, "hi", "box_mesh")
    if not np.all(hi > lo):
        raise GeometryError(f"box_mesh: hi = {hi.tolist()} must exceed lo = {lo.tolist()}")
    c = np.array([[lo[0] if (k >> 0) & 1 == 0 else hi[0],
                   lo[1] if (k >> 1) & 1 == 0 else hi[1],
                   lo[2] if (k >> 2) & 1 == 0 else hi[2]] for k in range(8)])
    # corner index = bx + 2 by + 4 bz; faces as two triangles each, counter-clockwise seen from outside
    quads = [(0, 4, 6, 2), (1, 3, 7, 5),   # x = lo, x = hi
             (0, 1, 5, 4), (2, 6, 7, 3),   # y = lo, y = hi
             (0, 2, 3, 1), (4, 5, 7, 6)]   # z = lo, z = hi
    tris = []
    for a, b, cc, d in quads:
        tris.append([c[a], c[b], c[cc]])
        tris.append([c[a], c[cc], c[d]])
    return TriangleMesh(np.array(tris), name="box")
