"""Gas fields at cell centres, on the device, in the void-fraction cell order.

The gas solver stores face velocities and a padded cell pressure (cfd/grid.py); the
coupling needs, per interior cell (C order, z fastest, = ``grid.interior(a).ravel()``):

* the cell-centred (interstitial) gas velocity [m/s]: along each axis the mean of the
  two faces' superficial fluxes ε_f u_f divided by the cell's own ε_c, with ε_f the
  face fraction of the continuity equation (the mean of the two cells between gas
  cells, the cell's own at the domain boundary; cfd/momentum.py).  Where ε is uniform
  this is bit for bit the mean of the two face velocities; in the first cell of a bed
  (ε jumps from 1 to ε_b across its face) it is U/ε_b as the closures assume, where
  the plain mean, (U/ε_f + U/ε_b)/2 with ε_f = (1 + ε_b)/2, was 17 % low at ε_b = 0.5.
  The gas momentum equation charges each half cell's drag on this same velocity
  (cfd/momentum.py: β_f = ε_f Σ_c w_c β_c/ε_c), so the exchange stays exact;
* the pressure gradient [Pa/m] at the cell centre, the mean of the gradients across the
  two faces along each axis that separate two gas cells (one face at a wall, an inlet or
  an outlet: that face's neighbour only; periodic axes wrap).  This is the gradient the
  gas momentum equation uses at those faces, so ``-V_p grad p`` carries exactly the
  discrete hydrostatic buoyancy.  On a face whose two cells' ε differ (a bed's end)
  (more precisely, wherever the two cells' β/ε² differ, which makes the split continuous)
  the face gradient is the mean of two half-cell gradients in series
  (cfd/momentum.py, ``jump_pressure_fraction``): its part beyond the hydrostatic
  ρ_g g, D, is split as D_c = D (β_c/ε_c²) / ((β_P/ε_P² + β_E/ε_E²)/2), so the
  particles of the first bed cell feel the bed's gradient rather than the face mean of
  bed and free board (which left (1 - ε)/4 of a cell's pressure force out per end).
"""
from __future__ import annotations

import numpy as np

from ..cfd.grid import cell_centred_velocity
from ..cfd.stencil import FLUID


class CellGasFields:
    """Cell-centred gas velocity and pressure gradient of one grid (device arrays)."""

    def __init__(self, grid, flags_padded, backend):
        xp = backend.xp
        self.grid = grid
        self.xp = xp
        fluid = np.asarray(backend.to_host(flags_padded)).reshape(grid.padded_shape)[1:-1, 1:-1, 1:-1] == FLUID
        self.fluid = fluid
        # per axis: which cells have a usable face gradient on their + and - side
        self._plus, self._minus, self._count = [], [], []
        for a in range(3):
            plus = np.zeros_like(fluid)
            if grid.periodic[a]:
                plus = fluid & np.roll(fluid, -1, axis=a)
                minus = np.roll(plus, 1, axis=a)
            else:
                sl_lo = [slice(None)] * 3
                sl_hi = [slice(None)] * 3
                sl_lo[a] = slice(0, -1)
                sl_hi[a] = slice(1, None)
                both = fluid[tuple(sl_lo)] & fluid[tuple(sl_hi)]
                plus = np.zeros_like(fluid)
                minus = np.zeros_like(fluid)
                plus[tuple(sl_lo)] = both
                minus[tuple(sl_hi)] = both
            count = plus.astype(float) + minus.astype(float)
            self._plus.append(xp.asarray(plus.astype(float)))
            self._minus.append(xp.asarray(minus.astype(float)))
            self._count.append(xp.asarray(np.maximum(count, 1.0)))

    def velocity(self, vel, eps=None):
        """(ncell, 3) cell-centred gas velocity [m/s] from the face array ``vel``;
        with the interior gas fraction ``eps`` (nx, ny, nz) the interstitial velocity of
        the faces' superficial fluxes (module docstring), else the plain face mean."""
        g, xp = self.grid, self.xp
        if eps is None:
            return cell_centred_velocity(g, vel, xp).reshape(-1, 3)
        out = xp.empty(g.shape + (3,))
        for a in range(3):
            b = g.face_block(vel, a)
            lo = [slice(1, -1)] * 3
            hi = [slice(1, -1)] * 3
            lo[a] = slice(0, g.shape[a])
            hi[a] = slice(1, g.shape[a] + 1)
            # ε_f/ε_c on each side: 1 unless the face separates two gas cells
            r_lo = xp.where(self._minus[a] > 0.0, 0.5 * (eps + xp.roll(eps, 1, axis=a)) / eps, 1.0)
            r_hi = xp.where(self._plus[a] > 0.0, 0.5 * (eps + xp.roll(eps, -1, axis=a)) / eps, 1.0)
            out[..., a] = 0.5 * (r_lo * b[tuple(lo)] + r_hi * b[tuple(hi)])
        return out.reshape(-1, 3)

    def pressure_gradient(self, pressure, eps=None, beta=None, rho_gravity=(0.0, 0.0, 0.0)):
        """(ncell, 3) cell-centred pressure gradient [Pa/m] from the padded pressure;
        with the interior gas fraction ``eps`` and coefficient ``beta`` [kg/m^3/s]
        (nx, ny, nz) and ρ_g g [N/m^3] (3,), the half-cell split at jumps of ε
        (module docstring)."""
        g, xp = self.grid, self.xp
        p = g.interior(pressure)
        out = xp.zeros(g.shape + (3,))
        k = None if eps is None else beta / (eps * eps)
        for a in range(3):
            h = g.spacing[a]
            if g.shape[a] == 1:
                continue
            if g.periodic[a]:
                face = (xp.roll(p, -1, axis=a) - p) / h  # gradient across each cell's + face
                minus = xp.roll(face, 1, axis=a)
            else:
                face = xp.zeros(g.shape)
                minus = xp.zeros(g.shape)
                sl_lo = [slice(None)] * 3
                sl_hi = [slice(None)] * 3
                sl_lo[a] = slice(0, -1)
                sl_hi[a] = slice(1, None)
                diff = (p[tuple(sl_hi)] - p[tuple(sl_lo)]) / h
                face[tuple(sl_lo)] = diff
                minus[tuple(sl_hi)] = diff
            if k is not None:
                face = self._half_cell(face, eps, k, -1, a, rho_gravity[a])
                minus = self._half_cell(minus, eps, k, 1, a, rho_gravity[a])
            out[..., a] = (face * self._plus[a] + minus * self._minus[a]) / self._count[a]
        return out.reshape(-1, 3)

    def _half_cell(self, face, eps, k, shift, a, rg):
        """Face gradients ``face`` as seen from each cell's half of the face (its
        neighbour at ``roll(shift)`` along ``a``); k = β/ε²; unchanged where k is equal.

        The gate is on k, not on ε: the split k_c/mean(k) tends to 1 as k_P -> k_E, so the
        result is continuous in ε and β.  Gating on ε_P != ε_E was not: two cells holding
        the same whole beads have bit-equal ε (no split) while their β differ with the
        slip, and a 1-ulp change of ε (the same solid volumes summed in another order,
        e.g. over MPI ranks, parallel/gas.py) switched the split on and moved that cell's
        gradient by (β_c - β_nb)/(β_c + β_nb), 0.8 % in tests/test_parallel.py's bed."""
        xp = self.xp
        k_nb = xp.roll(k, shift, axis=a)
        den = 0.5 * (k + k_nb)
        jump = (k != k_nb) & (den > 0.0)
        split = k / xp.where(jump, den, 1.0)
        return xp.where(jump, rg + (face - rg) * split, face)
