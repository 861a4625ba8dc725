"""granulab.Results reads a results directory back; report.html is self-contained.

Two tiny runs made here: a DEM-only box of 40 beads and a 300-bead coupled bed derived
from the shipped umf_sweep case (as tests/test_coupling.py does).
"""
from __future__ import annotations

import re
import shutil
import subprocess
import sys
import tomllib

import numpy as np
import pytest

from granulab.cli import CASES_DIR

GRANULAB = [sys.executable, "-m", "granulab.cli"]
PNG = "data:image/png;base64,"

DEM_CASE = """
[case]
name = "tiny_dem"
description = "40 glass beads settle in a small box"
[run]
end_time = 0.003
dt = 1e-5
max_impact_velocity = 1.0
output_interval = 0.001
checkpoint_interval = 0.003
[domain]
lo = [-0.001, -0.001, -0.001]
hi = [0.011, 0.011, 0.021]
[[materials]]
name = "glass"
density = 2500.0
youngs_modulus = 5.0e6
poisson_ratio = 0.3
[[interactions]]
materials = ["glass", "glass"]
restitution = 0.9
friction = 0.3
[[walls]]
name = "box"
type = "box"
lo = [0.0, 0.0, 0.0]
hi = [0.01, 0.01, 0.02]
material = "glass"
[[particles]]
material = "glass"
count = 40
size = { kind = "mono", diameter = 2e-3 }
region = { type = "box", lo = [0.0, 0.0, 0.0], hi = [0.01, 0.01, 0.02] }
"""

DEM_STEPS, DEM_EVERY = 300, 100          # 4 output rows: t = 0, 1, 2, 3 ms
GAS_STEPS, GAS_EVERY = 150, 50           # 4 output rows


def _small_coupled_case():
    # as tests/test_coupling.py::_small_coupled_case: 300 beads, air at 0.8 m/s from t = 0
    from granulab.config import load_case

    case = load_case(CASES_DIR / "fluidisation" / "umf_sweep.toml")
    case.particles[0].count = 300
    case.gas.boundaries[0].schedule = [[0.0, 0.8]]
    case.coupling.substeps = 7
    case.run.output_interval = GAS_EVERY * case.run.dt
    case.run.checkpoint_interval = 1000 * case.run.dt
    return case


@pytest.fixture(scope="module")
def dem_dir(tmp_path_factory):
    from granulab.config import case_from_dict
    from granulab.simulation import Simulation

    case = case_from_dict(tomllib.loads(DEM_CASE))
    out = tmp_path_factory.mktemp("dem") / "run"
    Simulation(case, out_dir=out, device="cpu").run(until=DEM_STEPS * case.run.dt)
    return out


@pytest.fixture(scope="module")
def gas_dir(tmp_path_factory):
    from granulab.simulation import Simulation

    case = _small_coupled_case()
    out = tmp_path_factory.mktemp("gas") / "run"
    Simulation(case, out_dir=out, device="cpu").run(until=GAS_STEPS * case.run.dt)
    return out


def _store(d):
    from granulab.io import ResultsStore

    return ResultsStore(d / "results.h5", mode="r")


# --------------------------------------------------------------------------- Results
def test_results_exported_and_not_a_results_dir(tmp_path):
    import granulab
    from granulab.results import NotAResultsDirectoryError, Results

    assert granulab.Results is Results and "Results" in granulab.__all__
    with pytest.raises(NotAResultsDirectoryError, match="not a results directory"):
        Results(tmp_path / "missing")
    with pytest.raises(NotAResultsDirectoryError, match="neither results.h5 nor stats.csv"):
        Results(tmp_path)


def test_dem_series_particles_and_summary(dem_dir):
    from granulab import Results

    r = Results(dem_dir)
    assert r.case.case.name == "tiny_dem" and not r.is_coupled
    s = r.series_arrays()
    n_out = DEM_STEPS // DEM_EVERY + 1
    times = r.times("particles")
    assert len(s["time"]) == len(times) == n_out
    np.testing.assert_allclose(times, np.arange(n_out) * DEM_EVERY * 1e-5, atol=1e-12)
    np.testing.assert_array_equal(s["time"], times)
    assert list(s)[0] == "time" and np.all(s["particles"] == 40)
    # the same numbers as stats.csv (10 significant digits there)
    csv_rows = (dem_dir / "stats.csv").read_text().splitlines()
    assert len(csv_rows) == n_out + 1
    # the last particle snapshot, as ResultsStore reads it
    p = r.particles()
    with _store(dem_dir) as st:
        snap = st.read_snapshot("particles", -1)
        first = st.read_snapshot("particles", 0)
    assert p["time"] == snap.time == times[-1]
    assert set(p) == {"x", "v", "w", "radius", "pid", "material", "time"}
    for k, a in snap.arrays.items():
        assert p[k].shape == a.shape and p[k].dtype == a.dtype, k
        np.testing.assert_array_equal(p[k], a)
    assert p["x"].shape == (40, 3) and p["radius"].shape == (40,)
    np.testing.assert_array_equal(r.particles(0)["x"], first.arrays["x"])
    np.testing.assert_array_equal(r.particles(-n_out)["x"], first.arrays["x"])
    with pytest.raises(IndexError):
        r.particles(n_out)
    # series(): a DataFrame with pandas, else the dict; frame() says how to get pandas
    try:
        import pandas  # noqa: F401
    except ImportError:
        assert isinstance(r.series(), dict)
        with pytest.raises(ImportError, match="pip install pandas"):
            r.frame()
    else:
        assert len(r.series()) == n_out and list(r.frame().columns)[0] == "time"
    sm = r.summary()
    assert sm["particles"] == 40 and sm["coupled"] is False
    assert sm["end_time"] == pytest.approx(DEM_STEPS * 1e-5)
    assert sm["output_rows"] == sm["particle_snapshots"] == n_out and sm["fluid_snapshots"] == 0
    assert sm["wall_time"] is not None and sm["wall_time"] >= 0
    late = s["time"] >= sm["t_from"] - 1e-12
    assert sm["t_from"] == pytest.approx(0.5 * DEM_STEPS * 1e-5)
    assert sm["bed_height_mean"] == pytest.approx(np.mean(s["bed_height"][late]))
    assert "bed_pressure_drop_mean" not in sm
    with pytest.raises(KeyError, match="no \\[gas\\]"):
        r.fluid_edges()


def test_compartment_speeds_by_hand(dem_dir):
    from granulab import Results

    r = Results(dem_dir)
    comps = r.compartments()
    assert [c["name"] for c in comps] == ["bottom", "middle", "top"]
    snaps = [r.particles(k) for k in range(len(r.times()))]
    lo = min(np.min(p["x"][:, 2] - p["radius"]) for p in snaps)
    hi = max(np.max(p["x"][:, 2] + p["radius"]) for p in snaps)
    assert comps[0]["z_lo"] == pytest.approx(lo) and comps[-1]["z_hi"] == pytest.approx(hi)
    assert comps[1]["z_lo"] == pytest.approx(lo + (hi - lo) / 3)
    t, speeds = r.compartment_speeds()
    p = snaps[-1]
    z, sp = p["x"][:, 2], np.linalg.norm(p["v"], axis=1)
    m = (z >= comps[0]["z_lo"]) & (z < comps[0]["z_hi"])
    assert np.any(m)
    assert speeds["bottom"][-1] == pytest.approx(np.mean(sp[m]))
    assert len(t) == len(speeds["top"]) == len(snaps)


def test_coupled_fluid_snapshots_and_averages(gas_dir):
    from granulab import Results

    r = Results(gas_dir)
    case = r.case
    assert r.is_coupled
    n_out = GAS_STEPS // GAS_EVERY + 1
    s = r.series_arrays("dem")
    assert len(s["time"]) == n_out == len(r.times("fluid")) == len(r.times("particles"))
    nx, ny, nz = case.gas.cells
    f = r.fluid()
    ex, ey, ez = f["edges"]
    assert f["eps_g"].shape == (nx, ny, nz) and f["velocity"].shape == (nx, ny, nz, 3)
    assert (len(ex), len(ey), len(ez)) == (nx + 1, ny + 1, nz + 1)
    np.testing.assert_allclose([ex[0], ey[0], ez[0]], case.domain.lo)
    np.testing.assert_allclose([ex[-1], ey[-1], ez[-1]], case.domain.hi, rtol=1e-12)
    np.testing.assert_allclose(np.diff(ez), (case.domain.hi[2] - case.domain.lo[2]) / nz)
    # time average by hand from the stored snapshots
    with _store(gas_dir) as st:
        snaps = [st.read_snapshot("fluid", i) for i, _ in st.list_snapshots("fluid")]
    t_from = r.default_t_from("fluid")
    assert t_from == pytest.approx(0.5 * GAS_STEPS * case.run.dt)
    late = [sn for sn in snaps if sn.time >= t_from - 1e-12]
    assert 1 < len(late) < len(snaps)
    avg = r.time_average_fluid("eps_g")
    eps_min = case.coupling.eps_min
    assert avg.shape == (nx, ny, nz)
    assert np.all(avg >= eps_min - 1e-12) and np.all(avg <= 1.0 + 1e-12)
    # divided void fraction conserves the solid volume: 300 beads of 1 mm
    cell = np.prod((np.asarray(case.domain.hi) - np.asarray(case.domain.lo)) / np.asarray([nx, ny, nz]))
    assert np.sum(1.0 - avg) * cell == pytest.approx(300 * np.pi / 6 * 1e-9, rel=1e-9)
    np.testing.assert_allclose(avg, np.mean([sn.arrays["eps_g"] for sn in late], axis=0),
                               rtol=1e-14, atol=1e-15)
    np.testing.assert_allclose(r.time_average_fluid("eps_g", t_from=0.0),
                               np.mean([sn.arrays["eps_g"] for sn in snaps], axis=0), rtol=1e-14)
    np.testing.assert_allclose(r.time_average_fluid("solid_fraction"), 1.0 - avg, rtol=1e-13)
    vel = r.time_average_fluid("velocity", t_from=snaps[-1].time)
    np.testing.assert_array_equal(vel, snaps[-1].arrays["velocity"])
    with pytest.raises(ValueError, match="no fluid snapshot"):
        r.time_average_fluid("eps_g", t_from=1.0)
    with pytest.raises(KeyError, match="available"):
        r.time_average_fluid("nonsense")
    sm = r.summary()
    late_rows = s["time"] >= sm["t_from"] - 1e-12
    assert sm["bed_pressure_drop_mean"] == pytest.approx(np.mean(s["bed_pressure_drop"][late_rows]))
    # buoyant bed weight / area: 300 beads of 1 mm, glass 2500 kg/m^3 in a 16 x 16 mm column
    w = 300 * np.pi / 6 * 1e-9 * (2500.0 - 1.204) * 9.81 / 0.016 ** 2
    assert sm["bed_weight_per_area"] == pytest.approx(w, rel=1e-9)
    assert sm["fluid_snapshots"] == n_out


# --------------------------------------------------------------------------- report
def _check_self_contained(text: str) -> None:
    assert text.startswith("<!DOCTYPE html>")
    assert "http://" not in text and "https://" not in text
    assert "<script" not in text.lower() and "<link" not in text.lower()
    assert not re.search(r"""(src|href)\s*=\s*["'](?!data:|#)""", text)


def test_report_dem_only(dem_dir):
    from granulab.report import write_report

    path = write_report(dem_dir)
    assert path == dem_dir / "report.html"
    text = path.read_text()
    _check_self_contained(text)
    # pressure+bed height (bed height only), compartments, velocity histograms, energy
    assert text.count(PNG) == 4
    assert "Figure skipped: No gas phase" in text
    assert "tiny_dem" in text and "40 glass beads settle" in text
    assert not list(dem_dir.glob(".report.html.*"))  # no temporary file left


def test_report_coupled(gas_dir):
    from granulab.report import write_report

    text = write_report(gas_dir).read_text()
    _check_self_contained(text)
    assert text.count(PNG) == 5
    assert "Figure skipped" not in text
    assert "umf_sweep" in text and "buoyant bed weight" in text


def test_results_and_report_without_hdf5(dem_dir, tmp_path):
    # output.hdf5 = false: the series come from stats.csv; snapshot figures are skipped
    from granulab import Results
    from granulab.report import write_report

    d = tmp_path / "nohdf5"
    shutil.copytree(dem_dir, d, ignore=shutil.ignore_patterns("results.h5", "report.html"))
    a, b = Results(d).series_arrays(), Results(dem_dir).series_arrays()
    assert list(a) == list(b)
    for k in a:
        np.testing.assert_allclose(a[k], b[k], rtol=1e-9, atol=1e-300, err_msg=k)
    text = write_report(d).read_text()
    assert text.count(PNG) == 2 and text.count("Figure skipped") == 3


def test_cli_report(dem_dir):
    path = dem_dir / "report.html"
    path.write_text("stale")
    res = subprocess.run([*GRANULAB, "report", str(dem_dir)], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    assert path.read_text().count(PNG) == 4
    res = subprocess.run([*GRANULAB, "report", "/nonexistent"], capture_output=True, text=True)
    assert res.returncode == 2
    assert "not a results directory" in res.stderr


def test_droplet_figure_before_anything_was_sprayed(tmp_path):
    # a droplet run stopped before its first stats row after t = 0 (seen on the 15 s seed
    # 004 top spray stopped at 4 ms): the overspray ratio 0/0 is NaN, written as null in
    # analysis.json; the figure says n/a instead of failing on None's format
    import json
    from types import SimpleNamespace

    from granulab.report.spray_figures import fig_droplets

    (tmp_path / "analysis.json").write_text(json.dumps({"droplets": {
        "existence_time_cdf": {"t": [0.0, 1e-3, 2e-3], "Q0": [0.0, 0.5, 1.0]},
        "overspray_ratio": None, "on_particles": 2, "on_walls": 0, "lost": 0}}))
    results = SimpleNamespace(dir=tmp_path, case=SimpleNamespace(spray=SimpleNamespace(model="droplets")))
    out = fig_droplets(results, {})
    assert out.png is not None and out.png[:8] == b"\x89PNG\r\n\x1a\n"
