"""Gas fields at cell centres, on the device, in the void-fraction cell order.

The gas solver stores face velocities and a padded cell pressure (cfd/grid.py); the
coupling needs, per interior cell (C order, z fastest, = ``grid.interior(a).ravel()``):

* the cell-centred gas velocity, the mean of the two face velocities along each axis
  [m/s];
* the pressure gradient [Pa/m] at the cell centre, the mean of the gradients across the
  two faces along each axis that separate two gas cells (one face at a wall, an inlet or
  an outlet: that face's neighbour only; periodic axes wrap).  This is the gradient the
  gas momentum equation uses at those faces, so ``-V_p grad p`` carries exactly the
  discrete hydrostatic buoyancy.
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

    def velocity(self, vel):
        """(ncell, 3) cell-centred gas velocity [m/s] from the face array ``vel``."""
        return cell_centred_velocity(self.grid, vel, self.xp).reshape(-1, 3)

    def pressure_gradient(self, pressure):
        """(ncell, 3) cell-centred pressure gradient [Pa/m] from the padded pressure."""
        g, xp = self.grid, self.xp
        p = g.interior(pressure)
        out = xp.zeros(g.shape + (3,))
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
            out[..., a] = (face * self._plus[a] + minus * self._minus[a]) / self._count[a]
        return out.reshape(-1, 3)
