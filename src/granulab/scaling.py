"""Similarity scaling of a fluidised bed: fewer, larger particles with the same dynamics.

Two published rules, both keeping the Archimedes number and a particle Reynolds number by
letting the gas viscosity grow with the particle diameter (``nu_g ∝ d_p``) and the
particle buoyant density shrink (``rho_p - rho_g ∝ 1/d_p``, gas density unchanged):

* :func:`link_scaling` -- Link et al. (2009) as applied in 002 eqs (12)-(14), table 3.3:
  the diameter ratio ``k = d_p2/d_p1`` is chosen; ``U_mf``, ``Ar`` and ``Re_mf`` are kept;
  the particle number follows from keeping the solids volume, ``N_2 = N_1 / k^3``.
* :func:`borner_scaling` -- Börner et al. (2016), 004 eqs (7)-(17): the particle-number
  ratio ``k_s = N_p2/N_p`` is chosen; bed mass, ``Ar`` and ``Re`` are kept (``St`` then
  follows); droplets are scaled with the gas viscosity (004 eqs (16)-(17)).

Gas viscosity here is always the kinematic ``nu_g`` [m^2/s] (002 table 3.3 "γ",
004 table 2), ``mu_g = rho_g nu_g``.  Each function returns a frozen dataclass holding the
original and the scaled :class:`ParticleSystem`; ``.invariants(system)`` recomputes the
dimensionless numbers from one system alone, and ``.table()`` gives the rows
``(name, original, scaled, unit)`` that ``granulab scale`` prints.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from scipy.optimize import brentq

from granulab.coupling.drag import (
    CHITESTER_C1,
    CHITESTER_C2,
    STANDARD_GRAVITY,
    drag_di_felice,
)
from granulab.errors import CaseError

__all__ = [
    "BORNER_CONSERVE", "BornerScaling", "DropletSystem", "LinkScaling", "ParticleSystem",
    "ScalingError", "borner_scaling", "fixed_bed_height", "link_scaling",
]

Row = tuple[str, float, float, str]


class ScalingError(CaseError):
    """Invalid input to a similarity scaling."""


def _positive(name: str, value: float, unit: str = "") -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ScalingError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(v) or v <= 0.0:
        raise ScalingError(f"{name} = {value!r} {unit}".rstrip() + "; allowed: finite and > 0")
    return v


def _denser(rho: float, rho_g: float, name: str = "rho_p") -> None:
    if rho <= rho_g:
        raise ScalingError(
            f"{name} = {rho!r} kg/m^3 must exceed the gas density rho_g = {rho_g!r} kg/m^3"
        )


@dataclass(frozen=True)
class ParticleSystem:
    """Particles and gas of one system (SI units).

    ``N_p`` is kept unrounded (a scaled count such as 40 878.8); round it when inserting.
    """

    d_p: float    #: particle diameter [m]
    rho_p: float  #: particle density [kg/m^3]
    rho_g: float  #: gas density [kg/m^3]
    nu_g: float   #: kinematic gas viscosity [m^2/s]
    N_p: float    #: number of particles [-]
    g: float = STANDARD_GRAVITY  #: gravitational acceleration [m/s^2]

    @property
    def mu_g(self) -> float:
        """Dynamic gas viscosity ``rho_g nu_g`` [Pa s]."""
        return self.rho_g * self.nu_g

    @property
    def particle_mass(self) -> float:
        """``rho_p pi d_p^3 / 6`` [kg]."""
        return self.rho_p * math.pi / 6.0 * self.d_p ** 3

    @property
    def bed_mass(self) -> float:
        """``m_bed = N_p rho_p pi d_p^3 / 6`` [kg] (004 eq (12))."""
        return self.N_p * self.particle_mass

    @property
    def solids_volume(self) -> float:
        """``N_p pi d_p^3 / 6`` [m^3]."""
        return self.N_p * math.pi / 6.0 * self.d_p ** 3

    @property
    def archimedes(self) -> float:
        """``Ar = g d_p^3 (rho_p - rho_g) / (nu_g^2 rho_g)`` [-] (002 eq (13), 004 eq (7))."""
        return self.g * self.d_p ** 3 * (self.rho_p - self.rho_g) / (self.nu_g ** 2 * self.rho_g)

    def reynolds(self, u: float) -> float:
        """``Re = d_p u / nu_g`` [-] at superficial gas velocity ``u`` [m/s] (004 eq (8))."""
        return self.d_p * u / self.nu_g

    def stokes_number(self, u: float, eps_g: float = 1.0) -> float:
        """``St = F_d / (nu_g rho_g d_p u)`` [-] (004 eq (9)), ``F_d`` by Di Felice (001 eq (5)).

        ``F_d`` is the drag at slip ``u`` [m/s] in gas fraction ``eps_g`` (``Re_p = eps_g Re``).
        """
        Re_p = eps_g * self.reynolds(u)
        F_d = drag_di_felice(eps_g, Re_p, self.d_p, self.mu_g, 1.0) * u
        return F_d / (self.nu_g * self.rho_g * self.d_p * u)


def _system_rows(o: ParticleSystem, s: ParticleSystem) -> list[Row]:
    return [
        ("number of particles N_p", o.N_p, s.N_p, "-"),
        ("particle diameter d_p", o.d_p, s.d_p, "m"),
        ("particle density rho_p", o.rho_p, s.rho_p, "kg/m^3"),
        ("kinematic gas viscosity nu_g", o.nu_g, s.nu_g, "m^2/s"),
        ("dynamic gas viscosity mu_g", o.mu_g, s.mu_g, "Pa s"),
        ("gas density rho_g", o.rho_g, s.rho_g, "kg/m^3"),
        ("bed mass m_bed", o.bed_mass, s.bed_mass, "kg"),
        ("gravity g", o.g, s.g, "m/s^2"),
    ]


# ----------------------------------------------------------------------------- Link

@dataclass(frozen=True)
class LinkScaling:
    """Result of :func:`link_scaling` (002 eqs (12)-(14), table 3.3)."""

    k: float                  #: diameter ratio d_p2 / d_p1 [-]
    original: ParticleSystem
    scaled: ParticleSystem

    @staticmethod
    def invariants(system: ParticleSystem) -> dict[str, float]:
        """``Ar`` (eq (13)), ``Re_mf`` (eq (14)), ``U_mf`` and ``U_mf_eq12`` of one system.

        ``U_mf = Re_mf nu_g / d_p`` is the dimensionally consistent form;
        ``U_mf_eq12 = Re_mf nu_g / (rho_g d_p)`` is 002 eq (12) exactly as printed (it treats
        the viscosity as dynamic while eq (13) treats it as kinematic); table 3.3 prints
        the latter (0.343 m/s).  Both are invariant under the scaling (rho_g is kept).
        """
        Ar = system.archimedes
        Re_mf = math.sqrt(CHITESTER_C1 ** 2 + CHITESTER_C2 * Ar) - CHITESTER_C1
        return {
            "Ar": Ar,
            "Re_mf": Re_mf,
            "U_mf": Re_mf * system.nu_g / system.d_p,
            "U_mf_eq12": Re_mf * system.nu_g / (system.rho_g * system.d_p),
        }

    def table(self) -> list[Row]:
        """Rows ``(name, original, scaled, unit)`` in the order of 002 table 3.3."""
        o, s = self.original, self.scaled
        io, is_ = self.invariants(o), self.invariants(s)
        rows = [("scaling factor k = d_p2/d_p1", 1.0, self.k, "-")] + _system_rows(o, s)
        rows += [
            ("minimum fluidisation velocity U_mf (002 eq (12) as printed)",
             io["U_mf_eq12"], is_["U_mf_eq12"], "m/s"),
            ("minimum fluidisation velocity U_mf = Re_mf nu_g / d_p", io["U_mf"], is_["U_mf"], "m/s"),
            ("Archimedes number Ar", io["Ar"], is_["Ar"], "-"),
            ("Reynolds number Re_mf at U_mf", io["Re_mf"], is_["Re_mf"], "-"),
        ]
        return rows


def link_scaling(d_p: float, rho_p: float, rho_g: float, nu_g: float, k: float, *,
                 bed_mass: float | None = None, N_p: float | None = None,
                 g: float = STANDARD_GRAVITY) -> LinkScaling:
    """Scale particles ``k`` times larger keeping ``U_mf``, ``Ar`` and ``Re_mf`` (002 eqs (12)-(14)).

    Keeping ``Ar ∝ d_p^3 (rho_p - rho_g)/nu_g^2`` (eq (13)) fixes ``Re_mf`` (eq (14)); keeping
    ``U_mf ∝ Re_mf nu_g / d_p`` (eq (12)) at constant ``rho_g`` then needs
    ``nu_g2 = k nu_g``, hence ``rho_p2 - rho_g = (rho_p - rho_g)/k`` and ``d_p2 = k d_p``.
    The solids volume (bed height) is kept: ``N_2 = N_1 / k^3``.  Give the original bed
    as ``bed_mass`` [kg] or ``N_p``; ``nu_g`` is kinematic [m^2/s].
    """
    d_p = _positive("d_p", d_p, "m")
    rho_p = _positive("rho_p", rho_p, "kg/m^3")
    rho_g = _positive("rho_g", rho_g, "kg/m^3")
    nu_g = _positive("nu_g", nu_g, "m^2/s")
    k = _positive("k", k)
    g = _positive("g", g, "m/s^2")
    _denser(rho_p, rho_g)
    if (bed_mass is None) == (N_p is None):
        raise ScalingError("link_scaling: give exactly one of bed_mass [kg] or N_p")
    m_p = rho_p * math.pi / 6.0 * d_p ** 3
    N1 = _positive("N_p", N_p) if N_p is not None else _positive("bed_mass", bed_mass, "kg") / m_p
    original = ParticleSystem(d_p, rho_p, rho_g, nu_g, N1, g)
    scaled = ParticleSystem(
        d_p=k * d_p,
        rho_p=(rho_p - rho_g) / k + rho_g,
        rho_g=rho_g,
        nu_g=k * nu_g,
        N_p=N1 / k ** 3,
        g=g,
    )
    return LinkScaling(k, original, scaled)


# --------------------------------------------------------------------------- Börner

@dataclass(frozen=True)
class DropletSystem:
    """Spray droplets treated as discrete elements (004 §2.3.1)."""

    d_d: float                     #: droplet diameter [m]
    rho_d: float                   #: droplet (liquid) density [kg/m^3]
    rate: float | None = None      #: droplet creation rate [1/s]
    mass_flow: float | None = None  #: liquid mass flow [kg/s]


@dataclass(frozen=True)
class BornerScaling:
    """Result of :func:`borner_scaling` (004 eqs (7)-(17), table 2)."""

    k_s: float                #: particle-number ratio N_p2 / N_p (004 eq (10)) [-]
    original: ParticleSystem
    scaled: ParticleSystem
    u: float | None = None    #: superficial gas velocity, unchanged [m/s]
    eps_g: float = 1.0        #: gas fraction at which St is evaluated [-]
    droplets_original: DropletSystem | None = None
    droplets_scaled: DropletSystem | None = None

    @property
    def k(self) -> float:
        """Diameter ratio ``d_p2 / d_p`` [-]."""
        return self.scaled.d_p / self.original.d_p

    def invariants(self, which: str = "original") -> dict[str, float]:
        """Bed mass, ``Ar`` (eq (7)), ``Re`` (eq (8)), ``St`` (eq (9)), ``Ar_d`` of one system."""
        if which not in ("original", "scaled"):
            raise ScalingError(f"which = {which!r}; allowed: 'original', 'scaled'")
        s = self.original if which == "original" else self.scaled
        out = {"bed_mass": s.bed_mass, "Ar": s.archimedes}
        if self.u is not None:
            out["Re"] = s.reynolds(self.u)
            out["St"] = s.stokes_number(self.u, self.eps_g)
        d = self.droplets_original if which == "original" else self.droplets_scaled
        if d is not None:
            out["Ar_d"] = s.g * d.d_d ** 3 * (d.rho_d - s.rho_g) / (s.nu_g ** 2 * s.rho_g)
        return out

    def table(self) -> list[Row]:
        """Rows ``(name, original, scaled, unit)`` in the spirit of 004 table 2."""
        o, s = self.original, self.scaled
        rows = [("scaling factor k_s = N_p2/N_p", 1.0, self.k_s, "-"),
                ("diameter ratio d_p2/d_p", 1.0, self.k, "-")] + _system_rows(o, s)
        do, ds = self.droplets_original, self.droplets_scaled
        if do is not None and ds is not None:
            rows += [("droplet diameter d_d", do.d_d, ds.d_d, "m"),
                     ("droplet density rho_d", do.rho_d, ds.rho_d, "kg/m^3")]
            if do.rate is not None and ds.rate is not None:
                rows.append(("droplet rate N_d (liquid mass flow kept)", do.rate, ds.rate, "1/s"))
                rows.append(("liquid mass flow", do.mass_flow, ds.mass_flow, "kg/s"))
        io, is_ = self.invariants("original"), self.invariants("scaled")
        names = {"Ar": ("Archimedes number Ar", "-"), "Re": ("Reynolds number Re = d_p u/nu_g", "-"),
                 "St": ("Stokes number St = F_d/(nu_g rho_g d_p u)", "-"),
                 "Ar_d": ("droplet Archimedes number Ar_d", "-")}
        for key, (label, unit) in names.items():
            if key in io:
                rows.append((label, io[key], is_[key], unit))
        return rows


def fixed_bed_height(solids_volume: float, area: float, packing: float) -> float:
    """Height [m] of a fixed bed of ``solids_volume`` [m^3] over the cross-section ``area``
    [m^2] at the solid fraction ``packing`` [-]: ``h = V_s / (A phi)``."""
    V = _positive("solids_volume", solids_volume, "m^3")
    A = _positive("area", area, "m^2")
    phi = _positive("packing", packing)
    if phi >= 1.0:
        raise ScalingError(f"packing = {packing!r}; allowed: 0 < packing < 1")
    return V / (A * phi)


def _d2_mass(N1: float, N2: float, d1: float, rho1: float, rho_g: float) -> float:
    """004 eq (11) (bed mass kept, eq (12)) with eq (15): ``N2 pi/6 (d1 drho1 d2^2 +
    rho_g d2^3) = m_bed`` (drho1 = rho1 - rho_g), increasing in d2, solved by ``brentq``."""
    m_bed = N1 * rho1 * math.pi / 6.0 * d1 ** 3
    drho1 = rho1 - rho_g

    def mass_residual(d2: float) -> float:
        rho2 = d1 / d2 * drho1 + rho_g
        return N2 * rho2 * math.pi / 6.0 * d2 ** 3 - m_bed

    # at d_hi the rho_g term alone makes the residual >= 0
    d_hi = math.sqrt(m_bed / (N2 * math.pi / 6.0 * d1 * drho1))
    return brentq(mass_residual, 1e-6 * d_hi, d_hi, xtol=1e-15 * d_hi, rtol=1e-14, maxiter=500)


def _d2_solids_volume(N1: float, N2: float, d1: float, rho1: float, rho_g: float) -> float:
    """Solids volume (fixed-bed height) kept instead of eq (11): ``d2 = d1 (N1/N2)^(1/3)``."""
    return d1 * (N1 / N2) ** (1.0 / 3.0)


#: What fixes the scaled diameter in :func:`borner_scaling`: ``"mass"`` (004 eq (11), the
#: paper's rule) or ``"solids_volume"`` (the fixed bed keeps its height; the only reading
#: that fits seed 004's 100 000 particles into its vessel, see tests/test_seed004_cases.py).
BORNER_CONSERVE = {"mass": _d2_mass, "solids_volume": _d2_solids_volume}


def borner_scaling(N_p: float, d_p: float, rho_p: float, rho_g: float, nu_g: float,
                   N_p_scaled: float, *, u: float | None = None, eps_g: float = 1.0,
                   d_droplet: float | None = None, rho_droplet: float | None = None,
                   spray_mass_flow: float | None = None, conserve: str = "mass",
                   g: float = STANDARD_GRAVITY) -> BornerScaling:
    """Reduce the particle number to ``N_p_scaled`` keeping bed mass, ``Ar`` and ``Re`` (004).

    Solves 004 eq (11) ``d_p2 = (6 m_bed / (pi rho_p2 N_p2))^(1/3)`` together with
    eq (15) ``rho_p2 = (d_p/d_p2)(rho_p - rho_g) + rho_g`` (eq (13) with eq (14)) for
    ``d_p2`` (scipy ``brentq`` on the resulting cubic), then eq (14)
    ``nu_g2 = (d_p2/d_p) nu_g``.  ``conserve = "solids_volume"`` replaces eq (11) by an
    unchanged solids volume ``d_p2 = d_p (N_p/N_p2)^(1/3)`` (eqs (13)-(17) unchanged: Ar
    and Re are still kept, the bed mass falls by ``d_p/d_p2``); keys of
    :data:`BORNER_CONSERVE`.  Droplets (``d_droplet``, ``rho_droplet`` given):
    eq (16) ``d_d2 = d_d1 nu_g2/nu_g1`` and eq (17)
    ``rho_d2 = Ar_d nu_g2^2 rho_g / (d_d2^3 g) + rho_g`` with the droplet Archimedes number
    of the original system.  With ``spray_mass_flow`` [kg/s] the droplet rates of both
    systems carry the same liquid mass flow (004 does not state its rule; see tests).
    ``u`` [m/s] (optional) is the superficial gas velocity for ``Re`` and ``St``.
    """
    N1 = _positive("N_p", N_p)
    N2 = _positive("N_p_scaled", N_p_scaled)
    d1 = _positive("d_p", d_p, "m")
    rho1 = _positive("rho_p", rho_p, "kg/m^3")
    rho_g = _positive("rho_g", rho_g, "kg/m^3")
    nu1 = _positive("nu_g", nu_g, "m^2/s")
    g = _positive("g", g, "m/s^2")
    eps_g = _positive("eps_g", eps_g)
    if eps_g > 1.0:
        raise ScalingError(f"eps_g = {eps_g!r}; allowed: 0 < eps_g <= 1")
    if u is not None:
        u = _positive("u", u, "m/s")
    _denser(rho1, rho_g)
    if conserve not in BORNER_CONSERVE:
        raise ScalingError(f"conserve = {conserve!r}; allowed: {', '.join(BORNER_CONSERVE)}")
    original = ParticleSystem(d1, rho1, rho_g, nu1, N1, g)
    drho1 = rho1 - rho_g
    d2 = BORNER_CONSERVE[conserve](N1, N2, d1, rho1, rho_g)
    nu2 = d2 / d1 * nu1                      # 004 eq (14)
    rho2 = d1 / d2 * drho1 + rho_g           # 004 eq (15)
    scaled = ParticleSystem(d2, rho2, rho_g, nu2, N2, g)

    drop1 = drop2 = None
    if (d_droplet is None) != (rho_droplet is None):
        raise ScalingError("borner_scaling: give both d_droplet [m] and rho_droplet [kg/m^3], or neither")
    if d_droplet is not None:
        dd1 = _positive("d_droplet", d_droplet, "m")
        rhod1 = _positive("rho_droplet", rho_droplet, "kg/m^3")
        _denser(rhod1, rho_g, "rho_droplet")
        Ar_d = g * dd1 ** 3 * (rhod1 - rho_g) / (nu1 ** 2 * rho_g)
        dd2 = dd1 * nu2 / nu1                              # 004 eq (16)
        rhod2 = Ar_d * nu2 ** 2 * rho_g / (dd2 ** 3 * g) + rho_g  # 004 eq (17)
        rate1 = rate2 = mdot = None
        if spray_mass_flow is not None:
            mdot = _positive("spray_mass_flow", spray_mass_flow, "kg/s")
            rate1 = mdot / (rhod1 * math.pi / 6.0 * dd1 ** 3)
            rate2 = mdot / (rhod2 * math.pi / 6.0 * dd2 ** 3)
        drop1 = DropletSystem(dd1, rhod1, rate1, mdot)
        drop2 = DropletSystem(dd2, rhod2, rate2, mdot)
    elif spray_mass_flow is not None:
        raise ScalingError("borner_scaling: spray_mass_flow needs d_droplet and rho_droplet")
    return BornerScaling(N2 / N1, original, scaled, u, eps_g, drop1, drop2)
