"""The thermal subsystem in whole runs (issue 14).

* an adiabatic closed box (fixed wet particles hotter than the gas, 2 x 2 x 2 gas cells)
  conserves total enthalpy and total water (gas + particles + films + pending exchange)
  to 1e-9 relative over 10^4 DEM steps, while heat and vapour do move;
* the laptop heated top-spray case: inlet/outlet enthalpy and vapour flows, spray,
  drying and growth close the energy, water, solids and liquid ledgers to 1e-9; its
  declared fields reach results.h5 and the size distribution is a series;
* a case error names the key.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from granulab.config import load_case
from granulab.errors import CaseError
from granulab.results import Results
from granulab.simulation import Simulation

CASES = Path(__file__).resolve().parents[1] / "src" / "granulab" / "cases"

BOX = """
[case]
name = "thermal_box"
[run]
end_time = 0.1
dt = 1e-5
output_interval = 0.02
checkpoint_interval = 1.0
max_impact_velocity = 0.1
[domain]
lo = [0.0, 0.0, 0.0]
hi = [0.008, 0.008, 0.008]
[dem]
gravity = [0.0, 0.0, 0.0]
[[materials]]
name = "p"
density = 1500.0
youngs_modulus = 1e7
poisson_ratio = 0.3
[[interactions]]
materials = ["p", "p"]
restitution = 0.9
friction = 0.3
[[particles]]
name = "bed"
material = "p"
count = 8
size = { kind = "mono", diameter = 2e-3 }
region = { type = "box", lo = [0.001, 0.001, 0.001], hi = [0.007, 0.007, 0.007] }
method = "lattice"
fixed = true
[gas]
cells = [2, 2, 2]
transport_scalars = true
initial_temperature = 293.15
[coupling]
substeps = 10
[thermal]
initial_temperature = 330.0
"""


def test_closed_box_conserves_enthalpy_and_water(tmp_path):
    f = tmp_path / "box.toml"
    f.write_text(BOX)
    sim = Simulation(load_case(f), out_dir=tmp_path / "out")
    st = sim.state
    st.liquid[...] = 2e-8
    st.spray[:, 2] = 0.4
    summary = sim.run()
    assert sim.state.step_count == 10_000
    led = sim.context.ledgers
    en, wa = led["energy"].row(), led["water"].row()
    for row in (en, wa):
        assert row["relative_residual"] < 1e-9, row
    # not trivial: the particles cooled, the gas warmed, water evaporated into the gas
    assert en["stock_gas_sensible"] > 1.5 * en["initial_gas_sensible"]
    assert en["stock_particles"] < en["initial_particles"]
    assert wa["stock_vapour"] > 0.05 * wa["initial_films"]
    assert en["stock_gas_latent"] > 0.0
    del summary


def test_heated_top_spray_case_balances(tmp_path):
    case = load_case(CASES / "top_spray" / "top_spray_thermal_small.toml")
    case.particles[0].count = 300
    # the run stops between outputs and between thermal updates (560 steps, interval 50):
    # the ledgers must close at its end too, not only at the outputs
    case.run.end_time = 0.00952
    case.run.output_interval = 0.005
    sim = Simulation(case, out_dir=tmp_path / "out")
    sim.run()
    led = sim.context.ledgers
    rows = {n: led[n].row() for n in ("energy", "water", "solids", "liquid")}
    for n, row in rows.items():
        assert row["relative_residual"] < 1e-9, (n, row)
    en = rows["energy"]
    assert en["in_inlet_sensible"] > 0.0 and en["out_outlet_sensible"] > 0.0
    assert en["stock_particles"] > en["initial_particles"]  # 50 C air heats the bed
    landed = rows["liquid"]["in_sprayed"] - rows["liquid"]["out_overspray"]
    assert landed > 0.0 and rows["water"]["in_sprayed"] == pytest.approx(0.8 * landed, rel=1e-9)
    assert rows["solids"]["in_sprayed"] == pytest.approx(0.2 * (rows["liquid"]["in_sprayed"]
                                                               - rows["liquid"]["out_overspray"]), rel=1e-9)
    res = Results(tmp_path / "out")
    snap = res.particles(-1)
    for k in ("temperature", "film_temperature", "layer_mass", "film_solids"):
        assert k in snap
    assert np.all(snap["temperature"] > 293.0)
    series = res.series_arrays("size_distribution")
    assert len(series["time"]) >= 2 and np.all(series["d50"] > 7e-3)


def test_thermal_without_gas_scalars_is_a_case_error(tmp_path):
    text = (CASES / "top_spray" / "top_spray_thermal_small.toml").read_text()
    f = tmp_path / "bad.toml"
    f.write_text(text.replace("transport_scalars = true", "transport_scalars = false"))
    with pytest.raises(CaseError, match=r"gas\.transport_scalars"):
        Simulation(load_case(f), out_dir=tmp_path / "out")
    f.write_text(text.replace('transfer = "ranz_marshall"', 'transfer = "nope"'))
    with pytest.raises(CaseError, match=r"thermal\.transfer.*gunn, ranz_marshall"):
        Simulation(load_case(f), out_dir=tmp_path / "out")


def test_thermal_with_liquid_bridges_is_refused(tmp_path):
    # bridge liquid is in neither the film heat balance nor the water/energy ledgers: the
    # combination is refused by name before anything is written (not silently unbalanced)
    text = (CASES / "rotor" / "rotor_small_wet.toml").read_text()
    f = tmp_path / "wet_thermal.toml"
    f.write_text(text + "\n[thermal]\n")
    case = load_case(f)
    case.gas.transport_scalars = True
    for blk in case.particles:
        blk.count = 50
    with pytest.raises(CaseError, match=r"(?s)wet_thermal\.toml.*\[thermal\] with dem\.cohesion = \"liquid_bridge\""):
        Simulation(case, out_dir=tmp_path / "out")
    assert not (tmp_path / "out").exists()


def test_thermal_update_after_a_resort_reads_each_particles_own_gas_fraction(tmp_path):
    """Issue 17, on one process: the gas fraction at the particles of the last gas step
    (``eps_p``, read by the transfer correlations at the next thermal update) is a
    per-particle array of the state.  A neighbour-list re-sort between a gas step and
    the next thermal update (every ``resort_every`` rebuilds) permutes every registered
    per-particle array; ``eps_p`` held by the coupler outside the state (until issue 17)
    stayed in the old row order, and the update gave each particle another particle's
    gas fraction.  Here the rows are permuted after a gas step and the update is the
    same, per particle id, to the bit, as without the permutation (conduction off: its
    pair sums would run in another order); the control (eps_p left in the old rows)
    shows the update depends on it."""
    case = load_case(CASES / "top_spray" / "top_spray_thermal_small.toml")
    case.particles[0].count = 300
    case.thermal.conduction = False
    case.output.report = case.output.vtk = False
    sim = Simulation(case, out_dir=tmp_path / "out")
    sim.run(until=60 * case.run.dt)  # gas steps at 0 and 50, a thermal update at 50
    st, th, be = sim.state, sim.subsystem("thermal"), sim.backend
    assert sim.coupler.gas_steps == 2 and st.step_count == 60
    eps = np.array(be.to_host(st.eps_p))  # copies: on the CPU to_host returns the state's own array
    assert np.ptp(eps) > 1e-3  # the gas fraction varies over the bed: a swap matters
    names = ("temperature", "film_temperature", "liquid", "film_solids", "layer_mass", "radius")
    saved = {k: np.array(v) for k, v in st.to_host().items()}
    bank = np.array(be.to_host(th.bank))

    def update(order=None, misalign=False):
        st.load_host({k: v.copy() for k, v in saved.items()}, st.time, st.step_count,
                     contacts_valid=False)
        th.bank[...] = be.asarray(bank)
        if order is not None:
            st.permute(be.asarray(order))
            if misalign:  # the coupler's array before issue 17: not permuted
                st.eps_p[...] = be.asarray(eps)
        th.update(th.interval * th.dt)
        by_id = np.argsort(be.to_host(st.pid))
        return {k: be.to_host(getattr(st, k))[by_id] for k in names}

    ref = update()
    order = np.random.default_rng(1).permutation(st.n)
    assert np.count_nonzero(order != np.arange(st.n)) > 250
    got = update(order)
    for k in names:
        assert np.array_equal(got[k], ref[k]), k
    bad = update(order, misalign=True)
    assert not np.array_equal(bad["temperature"], ref["temperature"])
