"""Direct drivers of the thermal kernels for the thermal tests (no case file needed)."""
from __future__ import annotations

import numpy as np

from granulab.thermal import conduction as cond
from granulab.thermal import film

GAS = dict(rho_g=1.2, mu_g=1.8e-5, k_g=0.0257, c_pg=1006.0, d_v=2.5e-5)
PROPS = dict(pressure=101325.0, c_s=840.0, c_l=4186.0, c_pv=1880.0, k_l=0.6, rho_l=1000.0,
             latent0=2.501e6, h_crit=10e-6, t_spray=293.15, t_init=293.15, x_w=1.0,
             rho_s=1500.0, growth=1, transfer_id=1, saturation_id=1)


class Particles:
    """Host arrays of N particles and one call of the particle kernel per interval."""

    def __init__(self, be, radius, density=1500.0, temperature=293.15, **over):
        xp = be.xp
        r = np.atleast_1d(np.asarray(radius, dtype=float))
        n = r.size
        self.be, self.n = be, n
        self.props = {**PROPS, **GAS, **over}
        g = self.props
        self.props["pr"] = g["mu_g"] * g.pop("c_pg") / g["k_g"]
        self.props["sc"] = g["mu_g"] / (g["rho_g"] * g["d_v"])
        m = 4.0 / 3.0 * np.pi * r ** 3 * density
        a = {"temperature": np.full(n, temperature), "film_temperature": np.full(n, temperature),
             "liquid": np.zeros(n), "film_solids": np.zeros(n), "layer": np.zeros(n),
             "spray": np.zeros((n, 3)), "seen": np.zeros(n), "radius": r.copy(), "mass": m,
             "inertia": 0.4 * m * r * r, "v": np.zeros((n, 3)), "u_gas": np.zeros((n, 3)),
             "eps_p": np.ones(n), "t_gas": np.full(n, temperature), "y_gas": np.zeros(n),
             "q_cond": np.zeros(n), "out": np.zeros((n, film.OUT_WIDTH))}
        self.a = {k: xp.asarray(v) for k, v in a.items()}

    def __getitem__(self, k):
        return self.a[k]

    def host(self, k):
        return np.array(self.be.to_host(self.a[k]))

    def step(self, interval, gas_on=1):
        film.thermal_particle_body(self.be, self.n, **self.a, interval=float(interval),
                                   gas_on=int(gas_on), **self.props)
        return np.array(self.be.to_host(self.a["out"])).sum(axis=0)


def conduction_rates(be, start, j, touch, in_start, in_k, x, radius, temperature, k_eff):
    """(N,) conduction heat into each particle [W] from the half list (start, j, touch)."""
    xp = be.xp
    arr = {k: xp.asarray(np.asarray(v)) for k, v in dict(
        start=np.asarray(start, np.int64), nbr_j=np.asarray(j, np.int32),
        touch=np.asarray(touch, np.int8), x=x, radius=radius, temperature=temperature).items()}
    n = len(radius)
    q_pair = xp.zeros(len(j))
    cond.pair_heat_body(be, n, **arr, k_eff=float(k_eff), q_pair=q_pair)
    q = xp.zeros(n)
    qw = xp.zeros(n)
    cond.gather_heat_body(be, n, start=arr["start"], in_start=xp.asarray(np.asarray(in_start, np.int64)),
                          in_k=xp.asarray(np.asarray(in_k, np.int32)), q_pair=q_pair,
                          wall_tally=xp.zeros((n, 1, 4), dtype=np.float32),
                          material=xp.zeros(n, dtype=np.int32), radius=arr["radius"],
                          temperature=arr["temperature"], e_star_wall=xp.ones((1, 1)),
                          k_eff_wall=1.0, t_wall=0.0, walls_on=0, q_cond=q, q_wall=qw)
    return np.array(be.to_host(q))
