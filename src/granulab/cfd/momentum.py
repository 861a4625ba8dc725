"""Momentum predictor, projection correction and the discrete continuity balance.

Volume-averaged gas, "model A" (DESIGN.md §3; 001 eqs (1)-(2), 003 eqs (1)-(4)):

    ∂(ε u)/∂t + ∇·(ε u u) = -ε ∇p/ρ + ∇·(ε ν ∇u) + ε g + (s - β u)/ρ,
    ∂ε/∂t + ∇·(ε u) = S_m/ρ,

with ε the gas fraction, β [kg/m³/s] the interphase coefficient (implicit), s [N/m³]
the explicit momentum source (β u_p from the coupling, jets) and S_m [kg/m³/s] a mass
source (jets).  Advection is written in the equivalent advective form
``Σ m_f (u_f - u)`` (conservative flux minus u times the discrete continuity), which is
stable and bounded for the upwind and TVD schemes.  In the mass fluxes, the geometric
open fraction φ of cut cells multiplies ε (face value min(φ_P, φ_E)); the momentum
control volumes use ε alone so that small cut cells do not limit the time step.

Time stepping (fractional step, incremental pressure):

    (ε' + Δt β/ρ) u* = ε' u + Δt [AB2(-adv + diff) + ε_p(g - ∇p/ρ) + s/ρ],
    u = u* - Δt ε_p/(ε' + Δt β/ρ) ∇φ,        p ← p + ρ φ,

where ε' is ε at the new time and φ solves ∇·(K ∇φ) = (∇·(φε u*) + ∂(φε)/∂t - S_m/ρ)/Δt
with K = φ_f ε'_f ε_p,f/(ε'_f + Δt β_f/ρ) (= ε_g with β = 0, DESIGN.md §3).  On a face
ε'_f is the mean of its two cells; where they differ (the ends of a bed) β_f and ε_p,f
treat the two half cells in series so that the whole-bed pressure drop is the sum of
the cells' drag laws (:func:`jump_pressure_fraction`); elsewhere β_f = (β_P + β_E)/2 and
ε_p,f = ε'_f.
"""
from __future__ import annotations

from granulab.backend import kernel, physics

from .stencil import (ADVECTION_SCHEMES, FLUID, INLET, OUTLET, axis_flag, axis_size, cell_flat,
                      component, decode_cell, face_context, face_value, neighbour_offsets,
                      shift)

UPWIND = ADVECTION_SCHEMES["upwind"]


@physics
def predicted_velocity(eps_new, u_old, dt, explicit, beta_over_rho):
    """u* of the model-A predictor with implicit interphase drag:
    (ε' + Δt β/ρ) u* = ε' u + Δt·explicit (DESIGN.md §3; 001 eq (2))."""
    return (eps_new * u_old + dt * explicit) / (eps_new + dt * beta_over_rho)


@physics
def projection_coefficient(open_frac, eps_new, dt, beta_over_rho, eps_pressure):
    """K = φ ε' ε_p / (ε' + Δt β/ρ): pressure-equation coefficient at a face, ε_p the
    fraction multiplying ∇p in the face's momentum equation (= ε' except at a jump of
    ε, :func:`jump_pressure_fraction`; K = φ ε_g without drag, DESIGN.md §3)."""
    return open_frac * eps_new * eps_pressure / (eps_new + dt * beta_over_rho)


@physics
def jump_pressure_fraction(b_P, b_E, eps_P, eps_E, eps_mean):
    """ε_p of a face between cells P and E whose gas fractions differ [-].

    The face's control volume is half of P and half of E.  In a drag-dominated bed each
    half carries the superficial flux U of the face with its own resistance:
    ε_c ∇p_c = -β_c U/ε_c, so ∇p_c ∝ β_c/ε_c² and the pressure force on the gas of
    the face volume, Σ_c w_c ε_c ∇p_c, equals ε_p Δp/h with

        ε_p = Σ_c w_c β_c/ε_c / Σ_c w_c β_c/ε_c²,      b_c = w_c β_c   [kg/m³/s].

    With the face drag β_f = ε_f Σ_c w_c β_c/ε_c (ε_f = (ε_P + ε_E)/2, its flux
    U = ε_f u_f) the steady face equation then gives Δp/h = -Σ_c w_c β_c U/ε_c², the
    two half cells' Ergun drops in series (the series-resistance / harmonic-conductance
    interface rule of Patankar 1980, Numerical Heat Transfer and Fluid Flow, §4.2-4),
    where the arithmetic means of ε and β lost a large part of it at a bed's ends.
    Without drag on either side: the arithmetic mean ``eps_mean``."""
    den = b_P / (eps_P * eps_P) + b_E / (eps_E * eps_E)
    if den > 0.0:
        return (b_P / eps_P + b_E / eps_E) / den
    return eps_mean


@physics
def _closed_behind(i, j, k, d, s, flags, nx, ny, nz, px, py, pz):
    """True when the face of cell (i,j,k) on side ``s`` along ``d`` is not a predicted
    face (domain boundary or solid neighbour): its source then goes to the other face."""
    n = axis_size(d, nx, ny, nz)
    if axis_flag(d, px, py, pz) == 0:
        idx = component(i, j, k, d) + s
        if idx < 1 or idx > n:
            return True
    a, b, c = shift(i, j, k, d, s, nx, ny, nz, px, py, pz)
    return flags[cell_flat(a, b, c, ny, nz)] != FLUID


@physics
def _drag_share(i, j, k, d, s, flags, nx, ny, nz, px, py, pz):
    """Share of cell (i,j,k)'s particle drag (β, β v_p) that goes to its face on side
    ``-s`` along ``d``: 1/2, or 1 where its face on side ``s`` is a wall or a solid
    face (no momentum equation there; the solid takes no gas momentum).  Behind an
    inlet or an outlet the other half belongs to the boundary: the pressure there is
    the boundary's (bed_pressure_drop extrapolates half a cell to it), so charging it
    to the inner face would count the boundary half cell twice (+0.75 cell of a bed
    resting on the distributor)."""
    a, b, c = shift(i, j, k, d, s, nx, ny, nz, px, py, pz)
    kind = flags[cell_flat(a, b, c, ny, nz)]
    if kind == FLUID or kind == INLET or kind == OUTLET:
        return 0.5
    return 1.0


@physics
def _along_fluxes(vel, eps_old, f, P, E, fw, fe):
    """(m_+, m_-) [m/s·ε]: the mass fluxes through the + and - ends of face f's control
    volume along its own axis (cells E and P; ``fw``, ``fe`` the faces before and after f)."""
    v0 = vel[f]
    return eps_old[E] * 0.5 * (v0 + vel[fe]), eps_old[P] * 0.5 * (vel[fw] + v0)


@physics(inline=True)
def _cross_fluxes(vel, eps_old, nu_eff, i, j, k, ie, je, ke, d, P, E, N, nx, ny, nz, px, py,
                  pz):
    """The + and - sides of face (P|E)'s control volume across axis d != its own:
    (Pp, Ep, Pm, Em) the cells beside P and E, whether each side is a domain-boundary
    ghost, the mass fluxes m_+-, [m/s·ε] and the diffusion coefficients (ε ν)_+- [m²/s]
    (the four cells' means; at a ghost the interior cells mirror it)."""
    n_d = axis_size(d, nx, ny, nz)
    per_d = axis_flag(d, px, py, pz)
    idd = component(i, j, k, d)
    a, b, e = shift(i, j, k, d, 1, nx, ny, nz, px, py, pz)
    Pp = cell_flat(a, b, e, ny, nz)
    a, b, e = shift(ie, je, ke, d, 1, nx, ny, nz, px, py, pz)
    Ep = cell_flat(a, b, e, ny, nz)
    a, b, e = shift(i, j, k, d, -1, nx, ny, nz, px, py, pz)
    Pm = cell_flat(a, b, e, ny, nz)
    a, b, e = shift(ie, je, ke, d, -1, nx, ny, nz, px, py, pz)
    Em = cell_flat(a, b, e, ny, nz)
    plus_ghost = per_d == 0 and idd == n_d
    minus_ghost = per_d == 0 and idd == 1
    # mirrored cell indices for ε and ν at the edges
    Ppc = P if plus_ghost else Pp
    Epc = E if plus_ghost else Ep
    Pmc = P if minus_ghost else Pm
    Emc = E if minus_ghost else Em
    eps_ep = 0.25 * (eps_old[P] + eps_old[E] + eps_old[Ppc] + eps_old[Epc])
    eps_em = 0.25 * (eps_old[P] + eps_old[E] + eps_old[Pmc] + eps_old[Emc])
    enu_p = 0.25 * (eps_old[P] * nu_eff[P] + eps_old[E] * nu_eff[E]
                    + eps_old[Ppc] * nu_eff[Ppc] + eps_old[Epc] * nu_eff[Epc])
    enu_m = 0.25 * (eps_old[P] * nu_eff[P] + eps_old[E] * nu_eff[E]
                    + eps_old[Pmc] * nu_eff[Pmc] + eps_old[Emc] * nu_eff[Emc])
    m_p = eps_ep * 0.5 * (vel[d * N + P] + vel[d * N + E])
    m_m = eps_em * 0.5 * (vel[d * N + Pm] + vel[d * N + Em])
    return Pp, Ep, Pm, Em, plus_ghost, minus_ghost, m_p, m_m, enu_p, enu_m


@physics
def _outlet_side(flags, a, b):
    """True where both ghost cells beside a face are outlet cells (zero-gradient side)."""
    return flags[a] == OUTLET and flags[b] == OUTLET


@physics(inline=True)
def upwind_stencil(vel, i, j, k, c, ie, je, ke, P, E, f, N, nx, ny, nz, px, py, pz, h,
                   eps_old, nu_eff, flags, face_bc, coef):
    """The upwind operator of interior face f in coefficient form,

        L_up(w)_f = Σ_nb a_nb w_nb + a_f w_f + r_f      [m/s²·ε],

    exactly :func:`face_transport`'s ``-adv + diff`` with ``scheme`` upwind, linear in
    ``w`` for the fixed mass fluxes of ``vel``.  Writes a_nb into ``coef[2 d, f]`` (the
    + neighbour along axis d) and ``coef[2 d + 1, f]`` (the - neighbour), 0 where the
    neighbour is a wall ghost (its mirror value 2 w_wall - w_f folds into a_f and r_f),
    and returns (a_f, r_f, D, L): D the Jacobi diagonal of :func:`face_transport` (its
    ``dg``: a_f without the outflow through a wall ghost's side) and L = L_up(vel)_f."""
    a_f = 0.0
    r_f = 0.0
    dg = 0.0
    lu = 0.0
    for d in range(3):
        h_d = h[d]
        hh = h_d * h_d
        if d == c:
            a, b, e = shift(i, j, k, c, -1, nx, ny, nz, px, py, pz)
            fw = c * N + cell_flat(a, b, e, ny, nz)
            m_p, m_m = _along_fluxes(vel, eps_old, f, P, E, fw, c * N + E)
            a_p = -min(m_p, 0.0) / h_d + eps_old[E] * nu_eff[E] / hh
            a_m = max(m_m, 0.0) / h_d + eps_old[P] * nu_eff[P] / hh
            coef[2 * d, f] = a_p
            coef[2 * d + 1, f] = a_m
            a_f -= a_p + a_m
            dg -= a_p + a_m
            lu += a_p * vel[c * N + E] + a_m * vel[fw]
            continue
        Pp, Ep, Pm, Em, plus_ghost, minus_ghost, m_p, m_m, enu_p, enu_m = _cross_fluxes(
            vel, eps_old, nu_eff, i, j, k, ie, je, ke, d, P, E, N, nx, ny, nz, px, py, pz)
        if plus_ghost:
            coef[2 * d, f] = 0.0
            if not _outlet_side(flags, Pp, Ep):
                # -m (w_wall - w_f)/h + (ε ν)(2 w_wall - 2 w_f)/h²
                a_g = -m_p / h_d + 2.0 * enu_p / hh
                r_f += a_g * 0.5 * (face_bc[c * N + Pp] + face_bc[c * N + Ep])
                a_f -= a_g
                dg += min(m_p, 0.0) / h_d - 2.0 * enu_p / hh
        else:
            a_p = -min(m_p, 0.0) / h_d + enu_p / hh
            coef[2 * d, f] = a_p
            a_f -= a_p
            dg -= a_p
            lu += a_p * vel[c * N + Pp]
        if minus_ghost:
            coef[2 * d + 1, f] = 0.0
            if not _outlet_side(flags, Pm, Em):
                a_g = m_m / h_d + 2.0 * enu_m / hh
                r_f += a_g * 0.5 * (face_bc[c * N + Pm] + face_bc[c * N + Em])
                a_f -= a_g
                dg -= max(m_m, 0.0) / h_d + 2.0 * enu_m / hh
        else:
            a_m = max(m_m, 0.0) / h_d + enu_m / hh
            coef[2 * d + 1, f] = a_m
            a_f -= a_m
            dg -= a_m
            lu += a_m * vel[c * N + Pm]
    return a_f, r_f, dg, lu + a_f * vel[f] + r_f


@physics(inline=True)
def face_transport(vel, w, i, j, k, c, ie, je, ke, P, E, f, N, n_c, per_c, ic, nx, ny, nz,
                   px, py, pz, h, eps_old, nu_eff, flags, face_bc, scheme):
    """(adv, diff, dg) of interior face f of component c: the advective-form advection
    Σ m (q - u) / h and the diffusion ∇·(ε ν ∇u) [m/s²·ε] of the face values ``w`` with
    the mass fluxes m of the velocity ``vel`` (w = vel: the explicit operator), and dg
    = ∂(diff - adv)/∂w_f of the *upwind* operator (<= 0; the Jacobi diagonal of the
    semi-implicit step)."""
    u0 = w[f]
    adv = 0.0
    diff = 0.0
    dg = 0.0
    for d in range(3):
        h_d = h[d]
        if d == c:
            a, b, e = shift(i, j, k, c, -1, nx, ny, nz, px, py, pz)
            Wc = cell_flat(a, b, e, ny, nz)
            um1 = w[c * N + Wc]
            up1 = w[c * N + E]
            if per_c != 0 or ic - 2 >= 0:
                a, b, e = shift(i, j, k, c, -2, nx, ny, nz, px, py, pz)
                um2 = w[c * N + cell_flat(a, b, e, ny, nz)]
            else:
                um2 = um1
            if per_c != 0 or ic + 2 <= n_c:
                a, b, e = shift(i, j, k, c, 2, nx, ny, nz, px, py, pz)
                up2 = w[c * N + cell_flat(a, b, e, ny, nz)]
            else:
                up2 = up1
            m_p, m_m = _along_fluxes(vel, eps_old, f, P, E, c * N + Wc, c * N + E)
            if m_p >= 0.0:
                q_p = face_value(um1, u0, up1, scheme)
            else:
                q_p = face_value(up2, up1, u0, scheme)
            if m_m >= 0.0:
                q_m = face_value(um2, um1, u0, scheme)
            else:
                q_m = face_value(up1, u0, um1, scheme)
            adv += (m_p * (q_p - u0) - m_m * (q_m - u0)) / h_d
            diff += (eps_old[E] * nu_eff[E] * (up1 - u0)
                     - eps_old[P] * nu_eff[P] * (u0 - um1)) / (h_d * h_d)
            dg += (min(m_p, 0.0) - max(m_m, 0.0)) / h_d - (eps_old[E] * nu_eff[E]
                                                         + eps_old[P] * nu_eff[P]) / (h_d * h_d)
            continue
        n_d = axis_size(d, nx, ny, nz)
        per_d = axis_flag(d, px, py, pz)
        idd = component(i, j, k, d)
        Pp, Ep, Pm, Em, plus_ghost, minus_ghost, m_p, m_m, enu_p, enu_m = _cross_fluxes(
            vel, eps_old, nu_eff, i, j, k, ie, je, ke, d, P, E, N, nx, ny, nz, px, py, pz)
        # + side
        if plus_ghost:
            wall = 0.5 * (face_bc[c * N + Pp] + face_bc[c * N + Ep])
            if _outlet_side(flags, Pp, Ep):
                up1 = u0
                q_p = u0
            else:
                up1 = 2.0 * wall - u0
                q_p = wall
        else:
            up1 = w[c * N + Pp]
            q_p = 0.0
        # - side
        if minus_ghost:
            wall = 0.5 * (face_bc[c * N + Pm] + face_bc[c * N + Em])
            if _outlet_side(flags, Pm, Em):
                um1 = u0
                q_m = u0
            else:
                um1 = 2.0 * wall - u0
                q_m = wall
        else:
            um1 = w[c * N + Pm]
            q_m = 0.0
        if not plus_ghost:
            if m_p >= 0.0:
                q_p = face_value(um1, u0, up1, scheme)
            else:
                if per_d != 0 or idd + 2 <= n_d:
                    a, b, e = shift(i, j, k, d, 2, nx, ny, nz, px, py, pz)
                    up2 = w[c * N + cell_flat(a, b, e, ny, nz)]
                else:
                    up2 = up1
                q_p = face_value(up2, up1, u0, scheme)
        if not minus_ghost:
            if m_m >= 0.0:
                if per_d != 0 or idd - 2 >= 1:
                    a, b, e = shift(i, j, k, d, -2, nx, ny, nz, px, py, pz)
                    um2 = w[c * N + cell_flat(a, b, e, ny, nz)]
                else:
                    um2 = um1
                q_m = face_value(um2, um1, u0, scheme)
            else:
                q_m = face_value(up1, u0, um1, scheme)
        adv += (m_p * (q_p - u0) - m_m * (q_m - u0)) / h_d
        diff += (enu_p * (up1 - u0) - enu_m * (u0 - um1)) / (h_d * h_d)
        # diagonal of the upwind operator: inflow through a side, twice the
        # diffusion towards a mirrored wall ghost, nothing towards an outlet ghost
        if plus_ghost:
            if not _outlet_side(flags, Pp, Ep):
                dg += min(m_p, 0.0) / h_d - 2.0 * enu_p / (h_d * h_d)
        else:
            dg += min(m_p, 0.0) / h_d - enu_p / (h_d * h_d)
        if minus_ghost:
            if not _outlet_side(flags, Pm, Em):
                dg += -max(m_m, 0.0) / h_d - 2.0 * enu_m / (h_d * h_d)
        else:
            dg += -max(m_m, 0.0) / h_d - enu_m / (h_d * h_d)
    return adv, diff, dg


@kernel(constants=("mode", "scheme"))
def momentum_predictor(t, vel, w, vel_star, hist, G, pressure, eps_old, eps_new, open_frac,
                       beta, source, jet_momentum, mass_source, nu_eff, flags, face_bc,
                       coef, const, dims, h, dt, inv_rho, gx, gy, gz, c_new, c_old, scheme,
                       mode):
    """u* and the level-0 pressure conductance G of face t (all three components).

    ``face_bc`` (face layout) holds the superficial inlet velocity on inlet faces and,
    on the ghost cells of walls, the wall velocity components (disjoint entries).

    mode 0: explicit advection and diffusion (AB2 / Euler, ``hist`` their last value);
    ``w`` is not read.  Semi-implicit (backward Euler for advection, diffusion and drag,
    advection upwind with the mass fluxes of ``vel``, the scheme's correction over
    upwind deferred, i.e. explicit; Khosla & Rubin 1974), solved by Jacobi sweeps:

        (ε' + Δt β/ρ) u* - Δt L_up(u*) = ε' u + Δt [L_s(u) - L_up(u) + ε_p(g - ∇p/ρ) + s/ρ],

    mode 1: ``hist`` = L_s(u) - L_up(u) and the first sweep from u* = u;
    mode 2: one sweep from the iterate ``w``:
    u*_new = (ε' u + Δt [L_up(w) - D w + hist + ...]) / (ε' + Δt β/ρ - Δt D), D the
    diagonal of L_up (<= 0, so each sweep contracts the error by Δt|D| / (ε' + Δt|D|));
    mode 3: mode 1, and the sweep's affine map J(w) = const + C w in coefficient form
    (:func:`upwind_stencil`): ``coef`` (7, 3N) the six neighbours' and the face's own
    coefficients of C (slot 6 the face), ``const`` (3N,) [m/s]; a face without a
    momentum equation (boundary, solid) gets C = 0 and const = its u*, so that
    J(w) = :func:`upwind_product`'s form for every face the kernel visits.  ``coef``
    and ``const`` are not touched in the other modes."""
    nx, ny, nz, px, py, pz, N, c, i, j, k, n_c, per_c, ic, P, f = face_context(t, dims)
    if per_c != 0 and ic == 0:
        return
    ie, je, ke = shift(i, j, k, c, 1, nx, ny, nz, px, py, pz)
    E = cell_flat(ie, je, ke, ny, nz)
    h_c = h[c]
    area = h[0] * h[1] * h[2] / h_c
    # ---- domain-boundary normal faces
    if per_c == 0 and (ic == 0 or ic == n_c):
        hist[f] = 0.0
        if ic == 0:
            ghost = P
            inner = E
        else:
            ghost = E
            inner = P
        if flags[inner] != FLUID:
            vel_star[f] = 0.0
            G[f] = 0.0
            if mode == 3:
                _fixed_face(coef, const, f, 0.0)
            return
        kind = flags[ghost]
        e_in = eps_new[inner]
        if kind == INLET:
            vel_star[f] = face_bc[f] / (open_frac[inner] * e_in)
            G[f] = 0.0
        elif kind == OUTLET:
            vel_star[f] = vel[f]
            G[f] = 2.0 * projection_coefficient(
                open_frac[inner], e_in, dt, (beta[inner] + mass_source[inner]) * inv_rho,
                e_in) * area / h_c
        else:
            vel_star[f] = 0.0
            G[f] = 0.0
        if mode == 3:
            _fixed_face(coef, const, f, vel_star[f])
        return
    if flags[P] != FLUID or flags[E] != FLUID:
        vel_star[f] = 0.0
        G[f] = 0.0
        hist[f] = 0.0
        if mode == 3:
            _fixed_face(coef, const, f, 0.0)
        return
    # ---- interior face
    u0 = vel[f]
    adv = 0.0
    diff = 0.0
    lup = 0.0  # L_up(w)_f (semi-implicit modes)
    a_f = 0.0
    r_f = 0.0
    w_f = u0
    if mode == 0:
        adv, diff, dg = face_transport(vel, vel, i, j, k, c, ie, je, ke, P, E, f, N, n_c,
                                       per_c, ic, nx, ny, nz, px, py, pz, h, eps_old, nu_eff,
                                       flags, face_bc, scheme)
    else:
        if mode != 2:
            adv, diff, dg = face_transport(vel, vel, i, j, k, c, ie, je, ke, P, E, f, N, n_c,
                                           per_c, ic, nx, ny, nz, px, py, pz, h, eps_old,
                                           nu_eff, flags, face_bc, scheme)
            src = vel
        else:
            src = w
        if mode == 3:
            a_f, r_f, dg, lup = upwind_stencil(vel, i, j, k, c, ie, je, ke, P, E, f, N, nx,
                                               ny, nz, px, py, pz, h, eps_old, nu_eff, flags,
                                               face_bc, coef)
        else:
            adv_u, diff_u, dg = face_transport(vel, src, i, j, k, c, ie, je, ke, P, E, f, N,
                                               n_c, per_c, ic, nx, ny, nz, px, py, pz, h,
                                               eps_old, nu_eff, flags, face_bc, UPWIND)
            lup = -adv_u + diff_u
        if mode != 2:
            hist[f] = (-adv + diff) - lup
        w_f = src[f]
    # ---- sources: cell values to the face; a cell whose other face along c is not
    # predicted gives this face its whole source (Σ_faces V s_f = Σ_cells V s)
    w_P = 1.0 if _closed_behind(i, j, k, c, -1, flags, nx, ny, nz, px, py, pz) else 0.5
    w_E = 1.0 if _closed_behind(ie, je, ke, c, 1, flags, nx, ny, nz, px, py, pz) else 0.5
    # At a jump of ε (a bed's ends) each half cell keeps its own ε: the drag of half c
    # acts on the interstitial velocity ε_f u_f/ε_c of the face's flux (the velocity the
    # coupling hands to that cell's particles, coupling/gas_fields.py), and ∇p carries
    # the fraction ε_p of the two halves in series (jump_pressure_fraction).  Where
    # ε_P = ε_E both reduce exactly (bit for bit) to the arithmetic means.
    d_P = _drag_share(i, j, k, c, -1, flags, nx, ny, nz, px, py, pz)
    d_E = _drag_share(ie, je, ke, c, 1, flags, nx, ny, nz, px, py, pz)
    e_P = eps_new[P]
    e_E = eps_new[E]
    e_new = 0.5 * (e_P + e_E)
    b_P = d_P * beta[P]
    b_E = d_E * beta[E]
    beta_f = b_P * (e_new / e_P) + b_E * (e_new / e_E)
    if e_P == e_E:
        e_p = e_new
    else:
        e_p = jump_pressure_fraction(b_P, b_E, e_P, e_E, e_new)
    s_f = (d_P * source[c * N + P] + w_P * jet_momentum[c * N + P]
           + d_E * source[c * N + E] + w_E * jet_momentum[c * N + E])
    ms_f = w_P * mass_source[P] + w_E * mass_source[E]
    if c == 0:
        g_c = gx
    elif c == 1:
        g_c = gy
    else:
        g_c = gz
    bo = (beta_f + ms_f) * inv_rho
    if mode == 0:
        expl = -adv + diff
        ab = c_new * expl - c_old * hist[f]
        hist[f] = expl
    else:
        ab = lup - dg * w_f + hist[f]
        bo -= dg
    rhs = ab + e_p * (g_c - (pressure[E] - pressure[P]) * inv_rho / h_c) + s_f * inv_rho
    vel_star[f] = predicted_velocity(e_new, u0, dt, rhs, bo)
    if mode == 3:
        # J(w) = (ε' u + Δt [Σ a_nb w_nb + (a_f - D) w_f + r_f + hist + ...]) / (ε' + Δt bo)
        scale = dt / (e_new + dt * bo)
        for q in range(6):
            coef[q, f] *= scale
        coef[6, f] = (a_f - dg) * scale
        const[f] = predicted_velocity(e_new, u0, dt, rhs - (ab - hist[f]) + r_f, bo)
    phi_f = min(open_frac[P], open_frac[E])
    G[f] = projection_coefficient(phi_f, e_new, dt, (beta_f + ms_f) * inv_rho, e_p) * area / h_c


@physics
def _fixed_face(coef, const, f, value):
    """A face without a momentum equation in coefficient form: J(w)_f = value."""
    for q in range(7):
        coef[q, f] = 0.0
    const[f] = value


@kernel
def upwind_product(t, coef, x, y, dims):
    """y = x - C x on face t, C the semi-implicit sweep's linear part in coefficient form
    (:func:`momentum_predictor` mode 3), a 7-point stencil per face component: the
    operator (I - C) of the momentum system (I - C) u* = const.  Faces the predictor does
    not visit (a periodic axis's duplicate face 0) are not written."""
    nx, ny, nz, px, py, pz, N, c, i, j, k, n_c, per_c, ic, P, f = face_context(t, dims)
    if per_c != 0 and ic == 0:
        return
    if per_c == 0 and (ic == 0 or ic == n_c):
        y[f] = x[f]
        return
    sy = nz + 2
    sx = (ny + 2) * sy
    ex, wx = neighbour_offsets(i, nx, sx, px)
    ey, wy = neighbour_offsets(j, ny, sy, py)
    ez, wz = neighbour_offsets(k, nz, 1, pz)
    acc = coef[6, f] * x[f]
    acc += coef[0, f] * x[f + ex] + coef[1, f] * x[f + wx]
    acc += coef[2, f] * x[f + ey] + coef[3, f] * x[f + wy]
    acc += coef[4, f] * x[f + ez] + coef[5, f] * x[f + wz]
    y[f] = x[f] - acc


@physics
def face_mass_fraction(inner_is_boundary, nb_is_fluid, phi_p, phi_n, eps_p, eps_n):
    """Effective face fraction φ_f ε_f multiplying the face velocity in mass fluxes."""
    if inner_is_boundary:
        return phi_p * eps_p
    if not nb_is_fluid:
        return 0.0
    return min(phi_p, phi_n) * 0.5 * (eps_p + eps_n)


@kernel
def velocity_correction(t, vel, vel_star, G, phi, pressure, eps_new, open_frac, flags,
                        dims, h, dt, rho):
    """u = u* - Δt G Δφ / (φ_f ε_f A) on faces with G > 0; p += ρ φ in the cells."""
    nx, ny, nz, px, py, pz, N, c, i, j, k, n_c, per_c, ic, P, f = face_context(t, dims)
    if per_c != 0 and ic == 0:
        return
    g = G[f]
    if g > 0.0:
        ie, je, ke = shift(i, j, k, c, 1, nx, ny, nz, px, py, pz)
        E = cell_flat(ie, je, ke, ny, nz)
        area = h[0] * h[1] * h[2] / h[c]
        if per_c == 0 and ic == 0:
            ef = open_frac[E] * eps_new[E]
        elif per_c == 0 and ic == n_c:
            ef = open_frac[P] * eps_new[P]
        else:
            ef = min(open_frac[P], open_frac[E]) * 0.5 * (eps_new[P] + eps_new[E])
        vel[f] = vel_star[f] - dt * g * (phi[E] - phi[P]) / (ef * area)
    else:
        vel[f] = vel_star[f]
    if per_c != 0 and ic == n_c:
        # keep the periodic image (face 0 = face n) in step for output and coupling
        if c == 0:
            vel[c * N + cell_flat(0, j, k, ny, nz)] = vel[f]
        elif c == 1:
            vel[c * N + cell_flat(i, 0, k, ny, nz)] = vel[f]
        else:
            vel[c * N + cell_flat(i, j, 0, ny, nz)] = vel[f]
    if c == 0 and ic >= 1 and flags[P] == FLUID:
        pressure[P] += rho * phi[P]


@kernel
def continuity_balance(t, vel, eps_old, eps_new, open_frac, mass_source, flags, dims, h,
                       dt, inv_rho, mode, out_a, out_b, out_c):
    """Discrete gas-mass balance of interior cell t [m³/s]:
    net = Σ_faces φ_f ε_f u·n A + V φ (ε' - ε)/Δt - V S_m/ρ.

    mode 0: out_a = -net/Δt (pressure right-hand side);
    mode 1: out_a = |net|, out_b = Σ|face fluxes| + |storage| + |source| (scale),
            out_c = Σ_d max|u_d|/h_d (CFL rate, 1/s).
    """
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
        out_a[P] = 0.0
        if mode == 1:
            out_b[P] = 0.0
            out_c[P] = 0.0
        return
    vol = h[0] * h[1] * h[2]
    net = 0.0
    scale = 0.0
    rate = 0.0
    phi_p = open_frac[P]
    e_p = eps_new[P]
    for d in range(3):
        area = vol / h[d]
        n_d = axis_size(d, nx, ny, nz)
        bnd = axis_flag(d, px, py, pz) == 0
        idd = component(i, j, k, d)
        a, b, c = shift(i, j, k, d, 1, nx, ny, nz, px, py, pz)
        E = cell_flat(a, b, c, ny, nz)
        u_p = vel[d * N + P]
        ef = face_mass_fraction(bnd and idd == n_d, flags[E] == FLUID, phi_p,
                                open_frac[E], e_p, eps_new[E])
        flux = ef * u_p * area
        net += flux
        scale += abs(flux)
        a, b, c = shift(i, j, k, d, -1, nx, ny, nz, px, py, pz)
        W = cell_flat(a, b, c, ny, nz)
        u_m = vel[d * N + W]
        ef = face_mass_fraction(bnd and idd == 1, flags[W] == FLUID, phi_p,
                                open_frac[W], e_p, eps_new[W])
        flux = ef * u_m * area
        net -= flux
        scale += abs(flux)
        rate += max(abs(u_p), abs(u_m)) / h[d]
    storage = vol * phi_p * (e_p - eps_old[P]) / dt
    src = vol * mass_source[P] * inv_rho
    net += storage - src
    if mode == 0:
        out_a[P] = -net / dt
    else:
        out_a[P] = abs(net)
        out_b[P] = scale + abs(storage) + abs(src)
        out_c[P] = rate
