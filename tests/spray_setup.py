"""A small DEM-only case with a spray-zone cone, shared by the spray tests."""
from __future__ import annotations

import math

import numpy as np

from granulab.config import load_case

CASE = """
[case]
name = "spray_paths"
[run]
end_time = {end}
dt = 1e-4
device = "cpu"
output_interval = {out}
checkpoint_interval = {ck}
[domain]
lo = [-0.5, -0.5, -0.5]
hi = [0.5, 0.5, 0.5]
[dem]
gravity = [0.0, 0.0, 0.0]
[[materials]]
name = "p"
density = 1000.0
youngs_modulus = 1e6
poisson_ratio = 0.3
[[interactions]]
materials = ["p", "p"]
restitution = 0.9
friction = 0.0
[[particles]]
material = "p"
count = {n}
size = {{ kind = "mono", diameter = 2e-2 }}
region = {{ type = "box", lo = [-0.4, -0.4, -0.4], hi = [0.4, 0.4, 0.4] }}
method = "lattice"
[output]
vtk = false
report = false
[spray]
model = "{model}"
mass_flow = {mdot}
zone = {{ type = "cone", origin = [0.0, 0.0, 0.2], direction = [0.0, 0.0, -1.0], half_angle = 30.0, length = 0.3 }}
"""
TAN = math.tan(math.radians(30.0))


def spray_case(tmp_path, n, end=0.3, model="none", mdot=0.0, out=0.05, ck=1.0, extra=""):
    """The case with n particles (lattice; tests place them), a 30 deg cone spray zone with
    its apex at z = 0.2 m pointing down, 0.3 m long; ``extra``: TOML appended to [spray]."""
    p = tmp_path / "case.toml"
    p.write_text(CASE.format(n=n, end=end, model=model, mdot=mdot, out=out, ck=ck) + extra)
    return load_case(p)


def place(sim, x, v):
    """Put the particles at x (N, 3) [m] with velocities v (N, 3) [m/s]."""
    be, st = sim.backend, sim.state
    st.x[...] = be.asarray(np.asarray(x, float))
    st.v[...] = be.asarray(np.asarray(v, float))
    st.contacts.valid = False


