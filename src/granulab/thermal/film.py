"""Film drying and particle heating: seed 000's film energy and mass balances, one
explicit-implicit update per particle (:func:`thermal_particle_body`).

Seed 000 slide "heat and mass transfer" (air a, film f, particle p, theta in deg C):

    Q_af = alpha_af A_film (theta_air - theta_film)
    Q_ap = alpha_ap (A_p - A_film) (theta_air - theta_p)
    Q_pf = alpha_pf A_film (theta_p - theta_film)
    dH_film/dt = H_susp + Q_pf - H_vap + Q_af

completed here by (each an assumption the seed leaves open, stated in the docstrings):

* the particle:  m_p c_s dT_p/dt = Q_ap - Q_pf + Q_cond  (002 eq (6) with the film);
* the evaporation: Mdot_vap = beta rho_g A_film (Y_sat(T_film) - Y_air), >= 0 (the gas at
  the film surface is saturated; no condensation), beta = Sh D_v / d_p;
* enthalpies relative to T_ref = 273.15 K: film H_f = (m_l c_l + m_sf c_s)(T_f - T_ref)
  (liquid and the suspension solids not yet deposited), vapour h_v = L0 + c_pv (T - T_ref),
  so the heat of vaporisation at the film is L(T_f) = L0 + (c_pv - c_l)(T_f - T_ref)
  (Kirchhoff's law with constant heat capacities), H_vap = Mdot_vap h_v(T_f);
* alpha_af = alpha_ap = Nu k_g / d_p (the same gas-side coefficient on wet and dry
  surface), alpha_pf = 2 k_l / h_f (conduction across half the film of thickness
  h_f = m_l / (rho_l A_film));
* constant-rate period while h_f >= h_c (A_film fixed, the film thins); falling-rate
  period below the critical thickness h_c: the wetted fraction phi and h_f shrink
  together, phi ~ h_f ~ sqrt(m_l), so the rate falls as sqrt(m_l) and the film dries in a
  finite time; a film that received liquid without a wetted fraction (phi = 0) wets
  min(1, m_l / (rho_l h_c A_p)) of the surface.

Layering (000 slide "heat and mass transfer and particle growth"):

    dR_p/dt = Mdot_vap (1 - x_w) / (4 pi R_p^2 x_w rho_s),

x_w the *water* part of the suspension (000 PBM slide: "x_w water part in suspension",
M_e = M_susp (1 - x_w)): for each kg of water evaporated, (1 - x_w)/x_w kg of solids
stay on the particle.  (Issue 14 calls x_w the solids fraction; with (1 - x_w)/x_w that
reading would leave M x_w of solids from M of suspension, which contradicts the seed's
PBM slide, so the seed's reading is used: ``[spray] solids_fraction`` = 1 - x_w.)  The
solids of the sprayed suspension are held in the film (``film_solids``) and deposited at
that rate, the rest when the film has dried; the particle volume grows by the deposited
mass / rho_s, its mass by the mass.

Time integration over one thermal interval T (many DEM steps): backward Euler for the
two temperatures with the evaporation rate linearised about T_f (Newton's first step),
then every energy and mass is booked *with the fluxes of the solved temperatures*, so
what the particle and the film gain is exactly what the gas loses (energy and water are
conserved to round-off whatever T is); T only sets the accuracy (first order).
"""
from __future__ import annotations

import math

from ..backend import kernel, physics
from .correlations import transfer_number
from .saturation import saturation_humidity

T_REF = 273.15  # K, reference of all enthalpies (module doc)

# columns of the per-particle exchange output (N, OUT_WIDTH)
(OUT_E_GAS, OUT_W_GAS, OUT_E_SPRAY, OUT_W_SPRAY, OUT_S_SPRAY, OUT_E_POUR, OUT_GROWTH,
 OUT_E_WALL) = range(8)
OUT_WIDTH = 8


@physics
def film_heat_flows(alpha_a, alpha_pf, A_p, A_film, T_air, T_p, T_film):
    """(Q_af, Q_ap, Q_pf) [W]: air -> film, air -> dry particle surface, particle -> film
    (000 slide "heat and mass transfer")."""
    q_af = alpha_a * A_film * (T_air - T_film)
    q_ap = alpha_a * (A_p - A_film) * (T_air - T_p)
    q_pf = alpha_pf * A_film * (T_p - T_film)
    return q_af, q_ap, q_pf


@physics
def evaporation_rate(beta, rho_g, A_film, Y_sat, Y_air):
    """Mdot_vap = beta rho_g A_film (Y_sat - Y_air) [kg/s], 0 once the gas is saturated."""
    return max(beta * rho_g * A_film * (Y_sat - Y_air), 0.0)


@physics
def latent_heat(L0, c_pv, c_l, T):
    """Heat of vaporisation L(T) = L0 + (c_pv - c_l)(T - T_ref) [J/kg] (module doc)."""
    return L0 + (c_pv - c_l) * (T - T_REF)


@physics
def growth_rate(m_dot_vap, x_w, R_p, rho_s):
    """000: dR_p/dt = Mdot_vap (1 - x_w) / (4 pi R_p^2 x_w rho_s) [m/s]; x_w the water
    part of the suspension [-]."""
    return m_dot_vap * (1.0 - x_w) / (4.0 * math.pi * R_p * R_p * x_w * rho_s)


@physics
def layered_radius(R_p, m_s, rho_s):
    """Radius [m] after a solids mass m_s [kg] of density rho_s joins a sphere of radius
    R_p: (R_p^3 + 3 m_s / (4 pi rho_s))^(1/3) (volume conserved; integrates 000's dR/dt)."""
    return (R_p * R_p * R_p + 3.0 * m_s / (4.0 * math.pi * rho_s)) ** (1.0 / 3.0)


@kernel
def thermal_particle_body(i, temperature, film_temperature, liquid, film_solids, layer, spray,
                          seen, radius, mass, inertia, v, u_gas, eps_p, t_gas, y_gas, q_cond,
                          out, interval, gas_on, transfer_id, saturation_id, rho_g, mu_g, k_g,
                          pr, sc, d_v, pressure, c_s, c_l, c_pv, k_l, rho_l, latent0,
                          h_crit, t_spray, t_init, x_w, rho_s, growth):
    """One thermal interval ``interval`` [s] of particle i (module doc).

    State (N,) [K, kg, m, kg m^2]: temperature, film_temperature, liquid (film water),
    film_solids (suspension solids in the film), layer (deposited solids), seen (spray
    received at the last update), radius, mass, inertia; spray (N, 3) (received [kg],
    hits, wetted fraction phi).  Gas at the particle: t_gas [K], y_gas [-], eps_p [-],
    u_gas (N, 3) [m/s] (v (N, 3) [m/s] the particle velocity); q_cond (N,) [W]
    conduction into the particle.  ``out`` (N, OUT_WIDTH): energy [J] and water [kg] to
    the gas, spray enthalpy, water and solids received, enthalpy of newly poured
    particles [J], radius growth [m], heat from the walls [J] (columns OUT_*).
    ``interval`` 0 books the newly sprayed suspension only.
    """
    for c in range(out.shape[1]):
        out[i, c] = 0.0
    tp = temperature[i]
    tf = film_temperature[i]
    m_p = mass[i]
    if tp <= 0.0:  # a particle poured since the last update: it enters at t_init
        tp = t_init
        tf = t_init
        out[i, OUT_E_POUR] = m_p * c_s * (t_init - T_REF)
    m_l = liquid[i]
    m_sf = film_solids[i]
    # the suspension received since the last update: water stays in the film's liquid,
    # solids go to film_solids; it enters at t_spray
    new = spray[i, 0] - seen[i]
    seen[i] = spray[i, 0]
    if new > 0.0:
        s_new = (1.0 - x_w) * new if growth != 0 else 0.0
        w_new = new - s_new
        m_before = m_l - new
        if m_before < 0.0:
            m_before = 0.0
        e_f = (m_before * c_l + m_sf * c_s) * (tf - T_REF)
        e_new = (w_new * c_l + s_new * c_s) * (t_spray - T_REF)
        m_l = m_before + w_new
        m_sf += s_new
        tf = T_REF + (e_f + e_new) / (m_l * c_l + m_sf * c_s)
        out[i, OUT_E_SPRAY] = e_new
        out[i, OUT_W_SPRAY] = w_new
        out[i, OUT_S_SPRAY] = s_new
    r = radius[i]
    T = interval
    if T > 0.0:
        d = 2.0 * r
        a_p = math.pi * d * d
        phi = spray[i, 2]
        if m_l <= 0.0:
            phi = 0.0
        elif phi <= 0.0:
            phi = min(1.0, m_l / (rho_l * h_crit * a_p))
        a_f = phi * a_p
        alpha = 0.0
        beta = 0.0
        tg = tp
        yg = 0.0
        if gas_on != 0:
            wx = u_gas[i, 0] - v[i, 0]
            wy = u_gas[i, 1] - v[i, 1]
            wz = u_gas[i, 2] - v[i, 2]
            e = eps_p[i]
            re_p = e * rho_g * math.sqrt(wx * wx + wy * wy + wz * wz) * d / mu_g
            alpha = transfer_number(transfer_id, e, re_p, pr) * k_g / d
            beta = transfer_number(transfer_id, e, re_p, sc) * d_v / d
            tg = t_gas[i]
            yg = y_gas[i]
        qc = q_cond[i]
        c_p = m_p * c_s
        c_f = m_l * c_l + m_sf * c_s
        dm = 0.0
        if a_f > 0.0 and c_f > 0.0:
            h_f = m_l / (rho_l * a_f)
            a_dry = alpha * (a_p - a_f)
            b = 2.0 * k_l / h_f * a_f
            cw = alpha * a_f
            m0 = evaporation_rate(beta, rho_g, a_f, saturation_humidity(saturation_id, tf, pressure), yg)
            m1 = (evaporation_rate(beta, rho_g, a_f,
                                   saturation_humidity(saturation_id, tf + 0.01, pressure), yg) - m0) / 0.01
            lat = latent_heat(latent0, c_pv, c_l, tf)
            # backward Euler, evaporation linearised about tf:
            # [c_p + T(a+b)] tp' - T b tf' = c_p tp + T (a tg + qc)
            # -T b tp' + [c_f + T(cw + b + L m1)] tf' = c_f tf + T (cw tg - L m0 + L m1 tf)
            a11 = c_p + T * (a_dry + b)
            a12 = -T * b
            a22 = c_f + T * (cw + b + lat * m1)
            r1 = c_p * tp + T * (a_dry * tg + qc)
            r2 = c_f * tf + T * (cw * tg - lat * m0 + lat * m1 * tf)
            det = a11 * a22 - a12 * a12
            tp1 = (r1 * a22 - a12 * r2) / det
            tf1 = (a11 * r2 - a12 * r1) / det
            dm = T * max(m0 + m1 * (tf1 - tf), 0.0)
            if dm >= m_l * (1.0 - 1e-9):
                dm = m_l
            q_af, q_ap, q_pf = film_heat_flows(alpha, 2.0 * k_l / h_f, a_p, a_f, tg, tp1, tf1)
            e_p = c_p * (tp - T_REF) + T * (q_ap - q_pf + qc)
            e_f = c_f * (tf - T_REF) + T * (q_af + q_pf) - dm * (latent0 + c_pv * (tf1 - T_REF))
            out[i, OUT_E_GAS] = -T * (q_af + q_ap) + dm * c_pv * (tf1 - T_REF)
            out[i, OUT_W_GAS] = dm
            m_l1 = m_l - dm
            if m_l1 <= 0.0:
                m_l1 = 0.0
                phi = 0.0
            elif h_f < h_crit:  # falling-rate period: phi and h_f shrink as sqrt(m_l)
                phi = phi * math.sqrt(m_l1 / m_l)
            m_l = m_l1
        else:
            a_all = alpha * a_p
            tp1 = (c_p * tp + T * (a_all * tg + qc)) / (c_p + T * a_all)
            q_ap = a_all * (tg - tp1)
            e_p = c_p * (tp - T_REF) + T * (q_ap + qc)
            e_f = c_f * (tf - T_REF)
            out[i, OUT_E_GAS] = -T * q_ap
        # layering: (1 - x_w)/x_w kg of solids per kg of water evaporated, all once dry
        ds = 0.0
        if m_sf > 0.0:
            if m_l <= 0.0:
                ds = m_sf
            elif x_w > 0.0:
                ds = min(m_sf, dm * (1.0 - x_w) / x_w)
        if ds > 0.0:
            c_f1 = m_l * c_l + m_sf * c_s
            e_move = ds * c_s * e_f / c_f1
            e_f -= e_move
            e_p += e_move
            m_sf -= ds
            if m_sf < 0.0:
                m_sf = 0.0
            m_p += ds
            r1n = layered_radius(r, ds, rho_s)
            out[i, OUT_GROWTH] = r1n - r
            r = r1n
            layer[i] += ds
            mass[i] = m_p
            radius[i] = r
            inertia[i] = 0.4 * m_p * r * r
        c_f = m_l * c_l + m_sf * c_s
        tp = T_REF + e_p / (m_p * c_s) if c_f > 0.0 else T_REF + (e_p + e_f) / (m_p * c_s)
        tf = T_REF + e_f / c_f if c_f > 0.0 else tp
        spray[i, 2] = phi
    temperature[i] = tp
    film_temperature[i] = tf
    liquid[i] = m_l
    film_solids[i] = m_sf
