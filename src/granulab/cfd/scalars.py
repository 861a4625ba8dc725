"""Transported gas scalars: temperature and water-vapour mass fraction.

Gas energy, 002 eq (3) with constant ρ and c_p (and the same form for vapour):

    ∂(φ ε q)/∂t + ∇·(φ ε u q) = ∇·(φ ε κ ∇q) + S + (S_m/ρ) q_jet,

discretised explicitly in the advective form that uses the discrete continuity
(momentum.continuity_balance):

    V φ ε' (q' - q) = -Δt Σ_f F_f (q_f - q) + Δt Σ_f D_f (q_nb - q) + Δt V [S·scale
                      + (S_m/ρ)(q_jet - q)],

F_f the outward volume flux φ_f ε_f u·n A, q_f TVD (van Leer) or upwind.  With the
upwind or TVD scheme the update is a convex combination for Σ-face Courant numbers
<= 1/2, so q stays within the range of its neighbours, inlet and jet values.
Boundaries: inlets and outlets (backflow) bring their ghost value, walls are adiabatic;
faces on the domain boundary are always upwind.
"""
from __future__ import annotations

from granulab.backend import kernel, physics

from .momentum import face_mass_fraction
from .stencil import (FLUID, INLET, OUTLET, axis_flag, axis_size, cell_flat, component,
                      decode_cell, face_value, shift)


@physics
def effective_diffusivity(kappa_mol, nu_eff, nu_mol, inv_turbulent_prandtl):
    """κ_eff = κ + ν_t / Pr_t [m²/s] with ν_t = ν_eff - ν (gradient-diffusion closure)."""
    return kappa_mol + (nu_eff - nu_mol) * inv_turbulent_prandtl


@kernel
def scalar_transport(t, q_new, q, vel, eps_new, open_frac, flags, q_bc, source, src_scale,
                     mass_source, nu_eff, dims, h, dt, inv_rho, kappa, nu_mol, inv_prt,
                     scheme):
    """One explicit step of a transported scalar in interior cell t.

    ``q_bc`` holds the value entering through inlet / outlet ghost cells and, in jet
    cells, the value the jet gas carries."""
    nx = dims[0]
    ny = dims[1]
    nz = dims[2]
    px = dims[3]
    py = dims[4]
    pz = dims[5]
    N = (nx + 2) * (ny + 2) * (nz + 2)
    i, j, k = decode_cell(t, ny, nz)
    P = cell_flat(i, j, k, ny, nz)
    q0 = q[P]
    if flags[P] != FLUID:
        q_new[P] = q0
        return
    vol = h[0] * h[1] * h[2]
    phi_p = open_frac[P]
    e_p = eps_new[P]
    k_p = effective_diffusivity(kappa, nu_eff[P], nu_mol, inv_prt)
    acc = 0.0
    for d in range(3):
        area = vol / h[d]
        h_d = h[d]
        n_d = axis_size(d, nx, ny, nz)
        per_d = axis_flag(d, px, py, pz)
        idd = component(i, j, k, d)
        for side in range(2):
            s = 1 - 2 * side
            a, b, c = shift(i, j, k, d, s, nx, ny, nz, px, py, pz)
            nb = cell_flat(a, b, c, ny, nz)
            if s > 0:
                u = vel[d * N + P]
            else:
                u = -vel[d * N + nb]
            boundary = per_d == 0 and (idd + s < 1 or idd + s > n_d)
            kind = flags[nb]
            if boundary:
                flux = phi_p * e_p * u * area
                if kind == INLET or kind == OUTLET:
                    q_n = q_bc[nb]
                    if flux < 0.0:
                        acc -= flux * (q_n - q0)
                    if kind == INLET:
                        acc += 2.0 * phi_p * e_p * k_p * area / h_d * (q_n - q0)
                continue
            if kind != FLUID:
                continue
            q_n = q[nb]
            flux = face_mass_fraction(False, True, phi_p, open_frac[nb], e_p,
                                      eps_new[nb]) * u * area
            if flux >= 0.0:
                q_far = q0
                if per_d != 0 or (idd - s >= 1 and idd - s <= n_d):
                    a, b, c = shift(i, j, k, d, -s, nx, ny, nz, px, py, pz)
                    far = cell_flat(a, b, c, ny, nz)
                    if flags[far] == FLUID:
                        q_far = q[far]
                q_f = face_value(q_far, q0, q_n, scheme)
            else:
                q_far = q_n
                if per_d != 0 or (idd + 2 * s >= 1 and idd + 2 * s <= n_d):
                    a, b, c = shift(i, j, k, d, 2 * s, nx, ny, nz, px, py, pz)
                    far = cell_flat(a, b, c, ny, nz)
                    if flags[far] == FLUID:
                        q_far = q[far]
                q_f = face_value(q_far, q_n, q0, scheme)
            acc -= flux * (q_f - q0)
            k_n = effective_diffusivity(kappa, nu_eff[nb], nu_mol, inv_prt)
            d_f = min(phi_p, open_frac[nb]) * 0.5 * (e_p + eps_new[nb]) * 0.5 * (k_p + k_n)
            acc += d_f * area / h_d * (q_n - q0)
    acc += vol * (source[P] * src_scale + mass_source[P] * inv_rho * (q_bc[P] - q0))
    q_new[P] = q0 + dt * acc / (vol * phi_p * e_p)


@kernel
def scalar_boundary_flow(t, flow_in, flow_out, q, vel, eps_new, open_frac, flags, q_bc,
                         mass_source, nu_eff, dims, h, inv_rho, kappa, nu_mol, inv_prt, q_ref):
    """The boundary terms of :func:`scalar_transport` in cell t in conservative form
    [q m^3/s], relative to ``q_ref``: ``flow_in`` what enters through inlet/outlet faces
    with backflow (|F| (q_bc - q_ref)), inlet diffusion and jets (V S_m/rho (q_bc -
    q_ref)); ``flow_out`` what leaves through boundary faces with outflow (F (q - q_ref)).

    With the discrete continuity, Σ_cells V φ ε' (q' - q_ref) = Σ V φ ε (q - q_ref) + Δt
    (Σ flow_in - Σ flow_out + Σ V S scale): the ledgers' inlet/outlet flows (the advective
    kernel adds the outflow part implicitly through continuity)."""
    nx = dims[0]
    ny = dims[1]
    nz = dims[2]
    px = dims[3]
    py = dims[4]
    pz = dims[5]
    N = (nx + 2) * (ny + 2) * (nz + 2)
    i, j, k = decode_cell(t, ny, nz)
    P = cell_flat(i, j, k, ny, nz)
    flow_in[P] = 0.0
    flow_out[P] = 0.0
    if flags[P] != FLUID:
        return
    q0 = q[P] - q_ref
    vol = h[0] * h[1] * h[2]
    phi_p = open_frac[P]
    e_p = eps_new[P]
    k_p = effective_diffusivity(kappa, nu_eff[P], nu_mol, inv_prt)
    f_in = vol * mass_source[P] * inv_rho * (q_bc[P] - q_ref)
    f_out = 0.0
    for d in range(3):
        area = vol / h[d]
        n_d = axis_size(d, nx, ny, nz)
        per_d = axis_flag(d, px, py, pz)
        idd = component(i, j, k, d)
        for side in range(2):
            s = 1 - 2 * side
            a, b, c = shift(i, j, k, d, s, nx, ny, nz, px, py, pz)
            nb = cell_flat(a, b, c, ny, nz)
            boundary = per_d == 0 and (idd + s < 1 or idd + s > n_d)
            if not boundary:
                continue
            kind = flags[nb]
            if kind != INLET and kind != OUTLET:
                continue
            if s > 0:
                u = vel[d * N + P]
            else:
                u = -vel[d * N + nb]
            flux = phi_p * e_p * u * area
            q_n = q_bc[nb] - q_ref
            if flux < 0.0:
                f_in -= flux * q_n
            else:
                f_out += flux * q0
            if kind == INLET:
                f_in += 2.0 * phi_p * e_p * k_p * area / h[d] * (q_n - q0)
    flow_in[P] = f_in
    flow_out[P] = f_out
