"""Turbulence models (named registry): ``laminar`` and ``smagorinsky`` LES.

A model fills the per-cell effective kinematic viscosity ν_eff = ν + ν_t [m²/s]
(padded cell array) used by the momentum diffusion and, through ν_t / Pr_t, by the
scalar diffusion.
"""
from __future__ import annotations

import math
from typing import Any

from granulab.backend import kernel, physics

from .errors import CFDInputError
from .stencil import FLUID, cell_flat, clamp, decode_cell, shift


@physics
def smagorinsky_viscosity(c_s, delta, strain_rate):
    """ν_t = (C_s Δ)² |S|, |S| = sqrt(2 S_ij S_ij) (Smagorinsky 1963, Mon. Weather Rev.
    91, 99); C_s [-], Δ filter width [m], |S| [1/s] -> ν_t [m²/s]."""
    return (c_s * delta) ** 2 * strain_rate


@physics
def _cell_mean(vel, a, i, j, k, N, nx, ny, nz, px, py, pz):
    """Cell-centred velocity component a of padded cell (i, j, k)."""
    ii, jj, kk = shift(i, j, k, a, -1, nx, ny, nz, px, py, pz)
    return 0.5 * (vel[a * N + cell_flat(i, j, k, ny, nz)]
                  + vel[a * N + cell_flat(ii, jj, kk, ny, nz)])


@kernel
def smagorinsky_kernel(t, nu_eff, vel, flags, dims, h, nu, c_s, delta):
    """ν_eff = ν + ν_t in interior cell t from the resolved strain rate."""
    nx = dims[0]
    ny = dims[1]
    nz = dims[2]
    px = dims[3]
    py = dims[4]
    pz = dims[5]
    N = (nx + 2) * (ny + 2) * (nz + 2)
    i, j, k = decode_cell(t, ny, nz)
    P = cell_flat(i, j, k, ny, nz)
    if flags[P] != FLUID:
        nu_eff[P] = nu
        return
    # g_ab = ∂u_a/∂x_b
    g00 = 0.0
    g01 = 0.0
    g02 = 0.0
    g10 = 0.0
    g11 = 0.0
    g12 = 0.0
    g20 = 0.0
    g21 = 0.0
    g22 = 0.0
    for a in range(3):
        ii, jj, kk = shift(i, j, k, a, -1, nx, ny, nz, px, py, pz)
        diag = (vel[a * N + P] - vel[a * N + cell_flat(ii, jj, kk, ny, nz)]) / h[a]
        for b in range(3):
            if b == a:
                g = diag
            else:
                if b == 0:
                    ip, jp, kp = clamp(i + 1, nx, px), j, k
                    im, jm, km = clamp(i - 1, nx, px), j, k
                elif b == 1:
                    ip, jp, kp = i, clamp(j + 1, ny, py), k
                    im, jm, km = i, clamp(j - 1, ny, py), k
                else:
                    ip, jp, kp = i, j, clamp(k + 1, nz, pz)
                    im, jm, km = i, j, clamp(k - 1, nz, pz)
                Qp = cell_flat(ip, jp, kp, ny, nz)
                Qm = cell_flat(im, jm, km, ny, nz)
                dist = 0.0
                if Qp != P:
                    dist += h[b]
                if Qm != P:
                    dist += h[b]
                g = 0.0
                if dist > 0.0:
                    g = (_cell_mean(vel, a, ip, jp, kp, N, nx, ny, nz, px, py, pz)
                         - _cell_mean(vel, a, im, jm, km, N, nx, ny, nz, px, py, pz)) / dist
            if a == 0:
                if b == 0:
                    g00 = g
                elif b == 1:
                    g01 = g
                else:
                    g02 = g
            elif a == 1:
                if b == 0:
                    g10 = g
                elif b == 1:
                    g11 = g
                else:
                    g12 = g
            else:
                if b == 0:
                    g20 = g
                elif b == 1:
                    g21 = g
                else:
                    g22 = g
    # 2 S_ij S_ij with S = (g + gᵀ)/2
    ss = 2.0 * (g00 * g00 + g11 * g11 + g22 * g22)
    ss += (g01 + g10) ** 2 + (g02 + g20) ** 2 + (g12 + g21) ** 2
    nu_eff[P] = nu + smagorinsky_viscosity(c_s, delta, math.sqrt(ss))


class Laminar:
    """No turbulence model: ν_eff = ν everywhere."""

    name = "laminar"

    def __init__(self):
        pass

    def update(self, backend, grid, nu_eff, vel, flags, dims, h, nu) -> bool:
        """Refresh ν_eff; returns whether it changed (never, for laminar flow)."""
        return False


class Smagorinsky:
    """Smagorinsky LES: ν_t = (C_s Δ)² |S| with Δ = (Δx Δy Δz)^(1/3).

    constant : C_s, 0 < C_s <= 0.5 (default 0.17, Lilly's value for isotropic turbulence)
    """

    name = "smagorinsky"

    def __init__(self, constant: float = 0.17):
        c = float(constant)
        if not (0.0 < c <= 0.5):
            raise CFDInputError("turbulence.constant", constant, "0 < C_s <= 0.5")
        self.constant = c

    def update(self, backend, grid, nu_eff, vel, flags, dims, h, nu) -> bool:
        delta = float(grid.cell_volume ** (1.0 / 3.0))
        smagorinsky_kernel(backend, grid.n_cells, nu_eff, vel, flags, dims, h, float(nu),
                           self.constant, delta)
        return True


TURBULENCE_MODELS = {"laminar": Laminar, "smagorinsky": Smagorinsky}


def make_turbulence_model(name: str, **params: Any):
    """Build the turbulence model registered as ``name`` with its parameters."""
    if name not in TURBULENCE_MODELS:
        raise CFDInputError("turbulence.model", name, ", ".join(TURBULENCE_MODELS))
    try:
        return TURBULENCE_MODELS[name](**params)
    except TypeError as exc:
        raise CFDInputError(f"turbulence.{name}", params, "the model's parameters",
                            str(exc)) from None
