"""A user's own vessel from a closed STL mesh (walls = the mesh, gas = its inside).

:class:`MeshRegion` answers ``contains`` for a closed triangle mesh by ray parity: a
vertical ray from the point up (+z) crosses the surface an odd number of times when the
point is inside.  Triangles are binned by their (x, y) footprint, so a query costs a few
triangle tests per point instead of the winding number's sum over all triangles
(:meth:`granulab.geometry.mesh.TriangleMesh.contains`), which voxelising a vessel of
thousands of triangles with 512 samples per cut cell needs.  Query points are offset by
a fixed sub-micrometre (x, y) shift (1e-7 of the mesh size) so that rays through the
mesh's edges and vertices, which grid-aligned STL vessels would otherwise hit exactly,
are measure-zero events.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..config.schema import MeshWall
from ..geometry.mesh import TriangleMesh
from ..geometry.regions import BoxRegion, Region
from ..geometry.voxelize import Vessel
from .base import (
    AIR_DENSITY, AIR_TEMPERATURE, Apparatus, ApparatusError, inlet, material, non_negative,
    outlet, positive,
)
from .base import mass_flow as rho_u_a

_SHIFT = np.array([0.70710678118654757e-7, 0.3141592653589793e-7])


class MeshRegion(Region):
    """Inside of a closed triangle mesh (ray parity along +z, triangles binned in x, y)."""

    def __init__(self, mesh: TriangleMesh, name: str = "vessel", chunk: int = 200_000):
        v = mesh.vertices
        area2 = ((v[:, 1, 0] - v[:, 0, 0]) * (v[:, 2, 1] - v[:, 0, 1])
                 - (v[:, 2, 0] - v[:, 0, 0]) * (v[:, 1, 1] - v[:, 0, 1]))
        self.tris = v[np.abs(area2) > 1e-300]      # vertical triangles never cross a z ray
        self.name = name
        self.chunk = int(chunk)
        self.lo, self.hi = mesh.bounds()
        size = float(np.max(self.hi - self.lo))
        self.shift = _SHIFT * size
        nb = int(np.clip(2.0 * np.sqrt(len(self.tris)), 1, 1024))
        self.nb = nb
        self.h = np.maximum((self.hi[:2] - self.lo[:2]) / nb, 1e-300)
        t_lo = np.floor((self.tris[:, :, :2].min(axis=1) - self.lo[:2]) / self.h).astype(np.int64)
        t_hi = np.floor((self.tris[:, :, :2].max(axis=1) - self.lo[:2]) / self.h).astype(np.int64)
        t_lo, t_hi = np.clip(t_lo, 0, nb - 1), np.clip(t_hi, 0, nb - 1)
        ext = t_hi - t_lo + 1
        counts = ext[:, 0] * ext[:, 1]
        tri = np.repeat(np.arange(len(self.tris)), counts)
        k = np.arange(int(counts.sum())) - np.repeat(np.cumsum(counts) - counts, counts)
        ix = t_lo[tri, 0] + k % ext[tri, 0]
        iy = t_lo[tri, 1] + k // ext[tri, 0]
        keep = self._overlaps(tri, ix, iy)
        tri, cell = tri[keep], ix[keep] * nb + iy[keep]
        order = np.argsort(cell, kind="stable")
        self.tri_index = tri[order]
        self.cell_start = np.zeros(nb * nb + 1, dtype=np.int64)
        np.cumsum(np.bincount(cell, minlength=nb * nb), out=self.cell_start[1:])

    def _overlaps(self, tri, ix, iy) -> np.ndarray:
        """Whether triangle ``tri`` and bin (ix, iy) overlap in (x, y): the bins come from
        the triangle's bounding box, so only the triangle's three edge normals can
        separate them (separating axis test; slightly grown bins keep touching pairs)."""
        t = self.tris[tri][:, :, :2]                                   # (m, 3, 2)
        b_lo = self.lo[:2] + np.stack([ix, iy], axis=1) * self.h - 1e-9 * self.h
        b_hi = b_lo + self.h * (1.0 + 2e-9)
        corners = np.stack([b_lo, np.stack([b_hi[:, 0], b_lo[:, 1]], 1), b_hi,
                            np.stack([b_lo[:, 0], b_hi[:, 1]], 1)], axis=1)  # (m, 4, 2)
        keep = np.ones(len(tri), dtype=bool)
        for e in range(3):
            a, b, c = t[:, e], t[:, (e + 1) % 3], t[:, (e + 2) % 3]
            n = np.stack([b[:, 1] - a[:, 1], a[:, 0] - b[:, 0]], axis=1)      # edge normal
            side = np.einsum("mi,mi->m", c - a, n)                           # third vertex
            proj = np.einsum("mki,mi->mk", corners - a[:, None, :], n)
            keep &= ~(((side >= 0) & np.all(proj < 0, axis=1))
                      | ((side <= 0) & np.all(proj > 0, axis=1)))
        return keep

    def bounds(self):
        return self.lo.copy(), self.hi.copy()

    def contains(self, points) -> np.ndarray:
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        out = np.zeros(p.shape[0], dtype=bool)
        for s in range(0, p.shape[0], self.chunk):
            out[s:s + self.chunk] = self._contains(p[s:s + self.chunk])
        return out

    def _contains(self, p: np.ndarray) -> np.ndarray:
        xy = p[:, :2] + self.shift
        inside_box = np.all((p >= self.lo) & (p <= self.hi), axis=1)
        idx = np.flatnonzero(inside_box)
        c = np.clip(np.floor((xy[idx] - self.lo[:2]) / self.h).astype(np.int64), 0, self.nb - 1)
        cell = c[:, 0] * self.nb + c[:, 1]
        start, stop = self.cell_start[cell], self.cell_start[cell + 1]
        n = stop - start
        pt = np.repeat(np.arange(idx.size), n)
        k = np.arange(int(n.sum())) - np.repeat(np.cumsum(n) - n, n)
        t = self.tris[self.tri_index[np.repeat(start, n) + k]]      # (pairs, 3, 3)
        q = xy[idx][pt]
        a, b, cc = t[:, 0], t[:, 1], t[:, 2]

        def edge(u, w):  # z of (u - q) x (w - q)
            return (u[:, 0] - q[:, 0]) * (w[:, 1] - q[:, 1]) - (u[:, 1] - q[:, 1]) * (w[:, 0] - q[:, 0])

        e0, e1, e2 = edge(b, cc), edge(cc, a), edge(a, b)
        hit = ((e0 >= 0) & (e1 >= 0) & (e2 >= 0)) | ((e0 <= 0) & (e1 <= 0) & (e2 <= 0))
        tot = e0 + e1 + e2
        with np.errstate(invalid="ignore", divide="ignore"):
            z = (e0 * a[:, 2] + e1 * b[:, 2] + e2 * cc[:, 2]) / tot
        cross = hit & (tot != 0) & (z > p[idx][pt, 2])
        parity = np.bincount(pt[cross], minlength=idx.size) % 2 == 1
        res = np.zeros(p.shape[0], dtype=bool)
        res[idx] = parity
        return res


def _bottom_area(mesh: TriangleMesh, rel_tol: float = 1e-9) -> float:
    """Area [m^2] of the down-facing triangles in the mesh's lowest plane (the floor)."""
    lo, hi = mesh.bounds()
    tol = rel_tol * float(np.max(hi - lo))
    flat = np.all(np.abs(mesh.vertices[:, :, 2] - lo[2]) <= tol, axis=1)
    down = mesh.normals()[:, 2] < 0.0
    return float(mesh.areas()[flat & down].sum())


def stl_vessel(path: str = "", scale: float = 1.0, offset: list[float] = (0.0, 0.0, 0.0),
               velocity: float = 1.0, mass_flow: float | None = None,
               bed_height: float | None = None, gas_density: float = AIR_DENSITY,
               inlet_temperature: float = AIR_TEMPERATURE,
               wall_material: str = "wall") -> Apparatus:
    """A user's vessel from a closed, outward-oriented STL surface: its triangles are the
    DEM wall and its inside is the gas volume.  The lowest point of the mesh is the
    distributor plane (the z- face of the domain, gas enters through every open face cell
    there) and its highest point the outlet plane.

    Parameters
    ----------
    path : STL file (binary or ASCII); relative paths are taken from the case file's folder [-]; required
    scale : factor from the file's units to metres, e.g. 0.001 for mm [-]; 1
    offset : translation after scaling, e.g. to put the floor at z = 0 [m]; [0, 0, 0]
    velocity : superficial gas velocity over the floor [m/s]; 1.0 (assumed)
    mass_flow : fluidisation gas mass flow instead of velocity [kg/s]; none
    bed_height : height of the "bed" insertion region above the floor, default a third of the vessel height [m]; none
    gas_density : gas density for the inlet mass flow [kg/m^3]; the case's gas.density
    inlet_temperature : temperature of the fluidisation gas [K]; 293.15
    wall_material : material name of the mesh wall [-]; "wall"

    Gas: mass-flow inlet "distributor" (rho U x the area of the mesh's flat floor),
    outlet "outlet".  Regions: "vessel", "bed", "freeboard".
    """
    if not isinstance(path, (str, Path)) or not str(path):
        raise ApparatusError("path", "path = the STL file of the vessel is required")
    f = Path(path)
    if not f.exists():
        raise ApparatusError("path", f"STL file not found: {f}")
    sc = positive("scale", scale)
    off = [float(x) for x in offset] if hasattr(offset, "__len__") and len(offset) == 3 else None
    if off is None or not np.all(np.isfinite(off)):
        raise ApparatusError("offset", f"offset = {offset!r} must be 3 finite numbers [m]")
    try:
        mesh = TriangleMesh.from_stl(f, scale=sc).translated(off).without_degenerate()
    except (ValueError, OSError) as err:
        raise ApparatusError("path", f"cannot read STL {f}: {err}") from None
    vol = mesh.volume()
    if not vol > 0.0:
        raise ApparatusError("path", f"the mesh in {f} encloses volume {vol:.3g} m^3; a vessel "
                             "must be a closed surface with outward normals")
    lo, hi = mesh.bounds()
    H = float(hi[2] - lo[2])
    hb = H / 3.0 if bed_height is None else positive("bed_height", bed_height)
    if not hb < H:
        raise ApparatusError("bed_height", f"bed_height = {hb:g} must be < the vessel height {H:g}")
    rho = positive("gas_density", gas_density)
    T = positive("inlet_temperature", inlet_temperature)
    mat = material("wall_material", wall_material)
    area = _bottom_area(mesh)
    if mass_flow is None:
        u = non_negative("velocity", velocity)
        if u > 0.0 and area <= 0.0:
            raise ApparatusError("mass_flow", f"the mesh in {f} has no flat floor at its lowest "
                                 "point to take a velocity over; give mass_flow [kg/s]")
        mdot = rho_u_a(rho, u, area)
    else:
        mdot = non_negative("mass_flow", mass_flow)
    gas = MeshRegion(mesh)
    wall = MeshWall(type="mesh", name="vessel", material=mat, file=str(f.resolve()), scale=sc,
                    offset=off)
    return Apparatus(
        name="stl_vessel", walls=[wall],
        gas_boundaries=[inlet("distributor", mdot, None, T), outlet()], jets=[],
        gas_region=gas,
        regions={"vessel": gas,
                 "bed": Vessel([gas, BoxRegion(lo, [hi[0], hi[1], lo[2] + hb])], name="bed"),
                 "freeboard": Vessel([gas, BoxRegion([lo[0], lo[1], lo[2] + hb], hi)],
                                     name="freeboard")},
        domain_lo=lo, domain_hi=hi, open_volume=vol,
        description={"path": str(f), "triangles": len(mesh), "height": H, "floor_area": area,
                     "distributor_mass_flow": mdot, "bed_height": hb},
        units={"path": "-", "triangles": "-", "height": "m", "floor_area": "m^2",
               "distributor_mass_flow": "kg/s", "bed_height": "m"},
    )


def resolve_path(params: dict, case_file: str | None) -> dict:
    """``params`` with a relative ``path`` taken from the case file's folder."""
    out = dict(params)
    p = out.get("path")
    if isinstance(p, str) and p and not Path(p).is_absolute():
        base = Path(case_file).parent if case_file else Path.cwd()
        out["path"] = str(base / p)
    return out


__all__ = ["MeshRegion", "resolve_path", "stl_vessel"]
