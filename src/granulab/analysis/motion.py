"""Particle motion about an apparatus axis: PRN, RMP and poloidal ring-cell maps
(001 section 4.1-4.3, Table 4, Figs 3 and 5-7).

Cylindrical frame of the apparatus: axis through ``axis_point`` along the unit vector
``axis_dir`` (the "central vertical axis"); ``r`` distance from the axis, ``theta`` the
azimuth (counter-clockwise looking against ``axis_dir``, i.e. right-handed about it),
``z`` the axial coordinate from ``axis_point``.  Velocity components ``u_r``,
``u_theta``, ``u_z``; the poloidal plane is (r, z) (001: "the poloidal velocity is the
velocity component composed of the z-velocity and the radial velocity").
"""
from __future__ import annotations

import math

import numpy as np

from .validation import AnalysisInputError, as_axis, as_edges, as_times, as_trajectory, as_vectors

__all__ = [
    "cylindrical_components",
    "poloidal_map",
    "rotation_number_and_radial_movement",
    "time_average_poloidal",
]


def _frame(axis_dir: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors e1, e2 with (e1, e2, axis_dir) right-handed orthonormal."""
    trial = np.array([1.0, 0.0, 0.0]) if abs(axis_dir[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = trial - np.dot(trial, axis_dir) * axis_dir
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(axis_dir, e1)


def _cylindrical_coordinates(points: np.ndarray, axis_point, axis_dir):
    """``r`` [m], ``theta`` [rad] in (-pi, pi], ``z`` [m] of points (..., 3)."""
    e1, e2 = _frame(axis_dir)
    d = points - axis_point
    a, b, z = d @ e1, d @ e2, d @ axis_dir
    return np.hypot(a, b), np.arctan2(b, a), z


def cylindrical_components(positions, velocities, axis_point, axis_dir) -> dict:
    """Cylindrical coordinates and velocity components about an apparatus axis (001 §4.2).

    ``positions``, ``velocities`` (N, 3) [m], [m/s].  Returns (N,) arrays ``r`` [m],
    ``theta`` [rad], ``z`` [m], ``u_r``, ``u_theta``, ``u_z`` [m/s] (``u_theta`` positive
    right-handed about ``axis_dir``).  On the axis (r = 0) the radial direction is
    undefined; there ``u_r = u_theta = 0`` is returned.
    """
    x = as_vectors(positions, None, "positions")
    v = as_vectors(velocities, x.shape[0], "velocities")
    p, a = as_axis(axis_point, axis_dir)
    e1, e2 = _frame(a)
    d = x - p
    dz = d @ a
    radial = d - dz[:, None] * a
    r = np.sqrt(np.einsum("ij,ij->i", radial, radial))
    safe = np.where(r > 0.0, r, 1.0)
    e_r = np.where((r > 0.0)[:, None], radial / safe[:, None], 0.0)
    e_t = np.cross(a, e_r)
    return {
        "r": r, "theta": np.arctan2(d @ e2, d @ e1), "z": dz,
        "u_r": np.einsum("ij,ij->i", v, e_r),
        "u_theta": np.einsum("ij,ij->i", v, e_t),
        "u_z": v @ a,
    }


def rotation_number_and_radial_movement(times, positions, axis_point, axis_dir) -> tuple[float, float]:
    """Particle rotation number PRN [1/s] and radial movement proportion RMP [-] (001 §4.2, Table 4).

    ``times`` (T,) [s], T >= 2; ``positions`` (T, N, 3) [m].

    * PRN, 001: "the number of 360-degree rotations of all the particles around the
      central vertical axis of the process chamber per second", per particle (001
      table 4 gives 0.73-0.87 s^-1 for a rotor at 1.67 s^-1, so it is per particle):
      ``PRN = sum_i sum_k dtheta_ik / (2 pi N (t_end - t_0))``, the net (signed,
      right-handed about ``axis_dir``) revolutions per particle per second; the same as
      averaging each particle's revolutions per second.  ``dtheta`` is the azimuth change
      between samples wrapped into (-pi, pi], so it is exact while ``|omega dt| < pi``.
    * RMP, 001: "the proportion of the radial velocity to the total velocity of the
      particles in the xy-plane": ``RMP = sum |dr| / sum sqrt(dr^2 + (r_mid dtheta)^2)``
      over all particles and sampling intervals, i.e. mean |u_r| over mean |u_xy| with
      the cylindrical increments (``r_mid`` the interval's mean radius), so a rigid
      rotation has RMP = 0 at any sampling and a purely radial motion RMP = 1.  001
      prints it in %.  NaN if nothing moves.

    A particle passing (near) the axis has an ill-defined azimuth step there; its
    contribution to PRN is then noise of up to half a turn.
    """
    t = as_times(times, "times", min_count=2)
    x = as_trajectory(positions, t.size)
    if x.shape[1] < 1:
        raise AnalysisInputError("positions must hold at least one particle")
    p, a = as_axis(axis_point, axis_dir)
    r, theta, _ = _cylindrical_coordinates(x, p, a)
    dtheta = np.angle(np.exp(1j * np.diff(theta, axis=0)))      # wrapped into (-pi, pi]
    dr = np.diff(r, axis=0)
    r_mid = 0.5 * (r[1:] + r[:-1])
    prn = float(dtheta.sum() / (2.0 * math.pi * x.shape[1] * (t[-1] - t[0])))
    planar = np.sqrt(dr * dr + (r_mid * dtheta) ** 2).sum()
    rmp = float(np.abs(dr).sum() / planar) if planar > 0.0 else math.nan
    return prn, rmp


def _ring_cells(r_edges, z_edges):
    re = as_edges(r_edges, "r_edges")
    ze = as_edges(z_edges, "z_edges")
    if re[0] < 0.0:
        raise AnalysisInputError(f"r_edges must start at >= 0 m, got {re[0]}")
    volume = math.pi * np.diff(re * re)[:, None] * np.diff(ze)[None, :]
    return re, ze, volume


def _poloidal_sums(positions, velocities, radii, axis_point, axis_dir, re, ze, omega) -> dict:
    """Per ring cell (nr, nz): particle count, particle volume and the sums of u_r, u_theta,
    u_z, |u_pol| and |omega| over the particles whose centres lie in the cell."""
    x = as_vectors(positions, None, "positions")
    n = x.shape[0]
    v = as_vectors(velocities, n, "velocities")
    rad = np.asarray(radii, dtype=np.float64).ravel()
    if rad.shape != (n,):
        raise AnalysisInputError(f"radii must have shape ({n},), got {rad.shape}")
    c = cylindrical_components(x, v, axis_point, axis_dir)
    ir = np.searchsorted(re, c["r"], side="right") - 1
    iz = np.searchsorted(ze, c["z"], side="right") - 1
    ir = np.where(c["r"] == re[-1], re.size - 2, ir)           # closed outer edges
    iz = np.where(c["z"] == ze[-1], ze.size - 2, iz)
    ok = (ir >= 0) & (ir < re.size - 1) & (iz >= 0) & (iz < ze.size - 1)
    shape = (re.size - 1, ze.size - 1)
    flat = np.ravel_multi_index((ir[ok], iz[ok]), shape)

    def cell_sum(values):
        return np.bincount(flat, weights=values[ok], minlength=shape[0] * shape[1]).reshape(shape)

    sums = {
        "count": cell_sum(np.ones(n)),
        "solid_volume": cell_sum(math.pi / 6.0 * (2.0 * rad) ** 3),
        "u_r": cell_sum(c["u_r"]),
        "u_theta": cell_sum(c["u_theta"]),
        "u_z": cell_sum(c["u_z"]),
        "speed_poloidal": cell_sum(np.hypot(c["u_r"], c["u_z"])),
        "r": cell_sum(c["r"]),
    }
    if omega is not None:
        w = as_vectors(omega, n, "omega")
        sums["omega"] = cell_sum(np.sqrt(np.einsum("ij,ij->i", w, w)))
    return sums


def _maps_from_sums(sums: dict, volume: np.ndarray, n_snapshots: int, re, ze) -> dict:
    count = sums["count"]
    occupied = count > 0
    safe = np.where(occupied, count, 1.0)

    def mean(key):
        return np.where(occupied, sums[key] / safe, np.nan)

    out = {
        "r_edges": re.copy(), "z_edges": ze.copy(), "cell_volume": volume,
        "n_snapshots": int(n_snapshots),
        "count": count / n_snapshots,
        "solid_fraction": sums["solid_volume"] / (n_snapshots * volume),
        "r_mean": mean("r"),
        "u_r": mean("u_r"), "u_theta": mean("u_theta"), "u_z": mean("u_z"),
        "speed_poloidal_mean": mean("speed_poloidal"),
    }
    out["u_poloidal"] = np.hypot(out["u_r"], out["u_z"])
    if "omega" in sums:
        out["omega"] = mean("omega")
    return out


def poloidal_map(positions, velocities, radii, axis_point, axis_dir, r_edges, z_edges, omega=None) -> dict:
    """Poloidal (r, z) ring-cell maps of one snapshot (001 §4.1-4.3, Figs 3, 5-7).

    ``positions``, ``velocities`` (N, 3) [m], [m/s]; ``radii`` (N,) [m]; ``r_edges``
    (nr + 1,) [m] from >= 0, ``z_edges`` (nz + 1,) [m] along ``axis_dir`` from
    ``axis_point``; optional ``omega`` (N, 3) [rad/s] particle angular velocities.  A
    particle belongs to the ring cell holding its centre (particles outside the edges
    are ignored).  Returns (nr, nz) arrays:

    * ``solid_fraction``: particle volume (by centre) / ring-cell volume
      ``pi (r_o^2 - r_i^2) dz`` [-] (001 §4.1: "the volume of particles located within
      this ... grid ... divided by the volume of the associated ring cell");
    * ``u_theta``, ``u_r``, ``u_z`` [m/s]: count-weighted cell means (each particle one
      vote, independent of its size; NaN in empty cells), ``u_poloidal =
      sqrt(u_r^2 + u_z^2)`` of those means (the length of the Fig 6 arrows) and
      ``speed_poloidal_mean`` the mean of each particle's ``sqrt(u_r^2 + u_z^2)``;
    * ``omega`` [rad/s] the mean angular speed |omega| (Fig 7), only if ``omega`` given;
    * ``count`` particles per cell, ``r_mean`` [m] their mean radius, ``cell_volume``
      [m^3], and the edges.
    """
    re, ze, volume = _ring_cells(r_edges, z_edges)
    sums = _poloidal_sums(positions, velocities, radii, axis_point, axis_dir, re, ze, omega)
    return _maps_from_sums(sums, volume, 1, re, ze)


def time_average_poloidal(snapshots, axis_point, axis_dir, r_edges, z_edges) -> dict:
    """Time-averaged poloidal maps over snapshots (001 §4.1: every 10 ms from 1.5 s to 2 s).

    ``snapshots``: iterable of ``(positions (N,3), velocities (N,3), radii (N,))`` or
    ``(positions, velocities, radii, omega (N,3))`` tuples (N may change between
    snapshots).  Sums are accumulated over all snapshots before dividing:

    * ``solid_fraction`` = mean over snapshots of the cell's particle volume, divided by
      the ring-cell volume (001's order of operations);
    * velocity maps are pooled count-weighted means: sum over snapshots and particles
      divided by the total count in the cell (not the mean of per-snapshot cell means,
      which would over-weight sparsely occupied snapshots); ``count`` is per snapshot.

    Returns the same keys as :func:`poloidal_map` (``omega`` only if every snapshot has
    it) plus ``n_snapshots``.
    """
    re, ze, volume = _ring_cells(r_edges, z_edges)
    total = None
    n = 0
    for snap in snapshots:
        if len(snap) not in (3, 4):
            raise AnalysisInputError("each snapshot must be (positions, velocities, radii[, omega])")
        omega = snap[3] if len(snap) == 4 else None
        sums = _poloidal_sums(snap[0], snap[1], snap[2], axis_point, axis_dir, re, ze, omega)
        if total is None:
            total = sums
        else:
            if ("omega" in total) != ("omega" in sums):
                total.pop("omega", None)
                sums.pop("omega", None)
            for key in total:
                total[key] = total[key] + sums[key]
        n += 1
    if n == 0:
        raise AnalysisInputError("time_average_poloidal needs at least one snapshot")
    return _maps_from_sums(total, volume, n, re, ze)
