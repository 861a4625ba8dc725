"""CLI behaviour: bad input -> exit 2 naming the key, nothing written; exact restart."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from granulab.cli import CASES_DIR

GRANULAB = [sys.executable, "-m", "granulab.cli"]

BASE = """
[case]
name = "tiny"
[run]
end_time = 0.004
dt = {dt}
max_impact_velocity = 1.0
output_interval = 0.001
checkpoint_interval = 0.001
[domain]
lo = [-0.001, -0.001, -0.001]
hi = [0.011, 0.011, 0.021]
[dem]
normal = "{normal}"
[[materials]]
name = "glass"
density = 2500.0
youngs_modulus = 5.0e6
poisson_ratio = 0.3
[[interactions]]
materials = ["glass", "glass"]
restitution = 0.9
friction = 0.3
rolling_friction = 0.05
[[walls]]
name = "box"
type = "box"
lo = [0.0, 0.0, 0.0]
hi = [0.01, 0.01, 0.02]
material = "glass"
[[particles]]
material = "glass"
count = 40
size = {{ kind = "mono", diameter = {diameter} }}
region = {{ type = "box", lo = [0.0, 0.0, 0.0], hi = [0.01, 0.01, 0.02] }}
"""


def write_case(tmp_path, **kw) -> Path:
    vals = {"dt": 1e-5, "normal": "hertz", "diameter": 2e-3}
    vals.update(kw)
    p = tmp_path / "case.toml"
    p.write_text(BASE.format(**vals))
    return p


def run_cli(*args, **kw):
    """``granulab ARGS`` in a process of its own (what a user's shell runs)."""
    return subprocess.run([*GRANULAB, *map(str, args)], capture_output=True, text=True,
                          timeout=kw.pop("timeout", 600), **kw)


def invoke(*args):
    """``granulab ARGS`` in this process (typer's runner: the same commands, exit codes and
    stderr, without the ~3-4 s of a Python start and the imports; CI time), as a
    ``CompletedProcess``.  The tests that need a process of its own (signals, a real exit
    status) use :func:`run_cli`."""
    from typer.testing import CliRunner

    from granulab.cli import app

    r = CliRunner().invoke(app, [str(a) for a in args])
    if r.exception is not None and not isinstance(r.exception, SystemExit):
        raise r.exception
    return subprocess.CompletedProcess(args, r.exit_code, r.stdout, r.stderr)


@pytest.mark.parametrize("mutate, key_words", [
    ({"dt": 1e-3}, ["dt", "largest allowed", "contact"]),
    ({"normal": "hooke"}, ["dem.normal", "hertz", "linear"]),
    ({"diameter": -2e-3}, ["particles.0.size.diameter", "greater than 0"]),
])
def test_bad_input_exit_2_and_nothing_written(tmp_path, mutate, key_words):
    case = write_case(tmp_path, **mutate)
    out = tmp_path / "out"
    # the first case as a user's shell runs it (the process's exit status), the others in
    # this process
    r = (run_cli if "dt" in mutate else invoke)("run", case, "--out", out)
    assert r.returncode == 2, r.stderr
    msg = " ".join(r.stderr.split())
    assert str(case.name) in msg
    for w in key_words:
        assert w in msg, (w, msg)
    assert not out.exists()


def test_help_shows_the_units_in_brackets():
    # help texts are plain text: "[s]" is a unit, not (swallowed) rich markup
    r = invoke("run", "--help")
    assert r.returncode == 0 and "simulated time to reach [s]" in " ".join(r.stdout.split())


def test_check_runs_the_builders_name_checks_without_running(tmp_path):
    ok = invoke("check", write_case(tmp_path))
    assert ok.returncode == 0 and "ok" in ok.stderr, ok.stderr
    bad = invoke("check", write_case(tmp_path, normal="hooke"))
    msg = " ".join(bad.stderr.split())
    assert bad.returncode == 2 and "[dem.normal] unknown normal model 'hooke'; allowed: hertz, linear" in msg, msg
    assert not (tmp_path / "results").exists()


def test_missing_material_pair_and_unknown_key(tmp_path):
    text = write_case(tmp_path).read_text()
    text = text.replace('material = "glass"\n[[particles]]', 'material = "steel"\n[[particles]]')
    text += '\n[[materials]]\nname = "steel"\ndensity = 7800.0\nyoungs_modulus = 5e6\npoisson_ratio = 0.3\n'
    (tmp_path / "pair.toml").write_text(text)
    r = invoke("run", tmp_path / "pair.toml", "--out", tmp_path / "o1")
    assert r.returncode == 2
    assert "missing material pair" in r.stderr and "steel" in r.stderr
    (tmp_path / "key.toml").write_text(write_case(tmp_path).read_text().replace("[run]", "[run]\nend_tme = 1.0"))
    r = invoke("run", tmp_path / "key.toml", "--out", tmp_path / "o2")
    assert r.returncode == 2 and "run.end_tme" in r.stderr and "unknown key" in r.stderr
    r = invoke("run", tmp_path / "nope.toml", "--out", tmp_path / "o3")
    assert r.returncode == 2 and "not found" in r.stderr
    (tmp_path / "bad.toml").write_text("[run\nend_time = 1")
    r = invoke("run", tmp_path / "bad.toml", "--out", tmp_path / "o4")
    assert r.returncode == 2 and "TOML" in r.stderr
    assert not any((tmp_path / f"o{k}").exists() for k in range(1, 5))


def _final_state(out: Path) -> dict:
    from granulab.io import load_latest_checkpoint

    ck = load_latest_checkpoint(out)
    o = np.argsort(ck.arrays["pid"])
    return {"time": ck.time, "step": ck.step, **{k: ck.arrays[k][o] for k in ("x", "v", "w")}}


def _interrupt_after_checkpoints(case, out, n: int, sig) -> None:
    """Run ``case`` into ``out`` and send ``sig`` once ``n`` checkpoints exist (mid-run)."""
    p = subprocess.Popen([*GRANULAB, "run", str(case), "--out", str(out)], env=dict(os.environ),
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 300
    while time.time() < deadline:
        ck = out / "checkpoints"
        if ck.exists() and len(list(ck.glob("ckpt_*.npz"))) >= n:
            break
        time.sleep(0.05)
    p.send_signal(sig)
    p.communicate(timeout=300)
    if sig == signal.SIGINT and p.returncode == 0:
        pytest.skip("run finished before the signal arrived")  # pragma: no cover


@pytest.fixture(scope="module")
def tiny_reference(tmp_path_factory):
    """The tiny case and the final state of its uninterrupted run (one run for both
    signals)."""
    d = tmp_path_factory.mktemp("tiny")
    case = write_case(d)
    r = run_cli("run", case, "--out", d / "ref")
    assert r.returncode == 0, r.stderr
    return case, _final_state(d / "ref")


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGKILL])
def test_interrupted_run_resumes_bit_identically(tmp_path, sig, tiny_reference):
    case, a = tiny_reference
    out = tmp_path / "int"
    _interrupt_after_checkpoints(case, out, 2, sig)
    r = run_cli("run", "--resume", out)
    assert r.returncode == 0, r.stderr
    b = _final_state(out)
    assert a["step"] == b["step"]
    for k in ("x", "v", "w"):
        assert np.array_equal(a[k], b[k]), k


LIQUID_VARIANTS = {f"rotor/grohn_rotor_wet_{v}" for v in
                   ("b_5vol", "c_low_tension", "d_high_viscosity", "e_coating")}
# seed 004 at 3 u_mf: the 2 u_mf case with another gas velocity and spray-zone polygon
# (tests/test_seed004_cases.py checks both); name-checked, not a second 65 892-cell gas build.
# Seed 003 cases 3 and 4: case 2 (cohesive) with other distributor flows (name-checked;
# case 2 runs here, and test_apparatus.py builds cases 1 and 2 at full size)
VELOCITY_VARIANTS = {"top_spray/borner_top_spray_3umf", "bottom_spray/xps_bottom_spray_case3",
                     "bottom_spray/xps_bottom_spray_case4"}
# the cases that also write their HTML report here: the main job, one without gas, one wet
# (the report's own tests are tests/test_results_report.py; 8 figures cost 10-16 s a case)
REPORTED = {"default", "dem/settling", "rotor/rotor_small_wet"}


@pytest.mark.parametrize("name", [p.relative_to(CASES_DIR).with_suffix("").as_posix()
                                  for p in sorted(CASES_DIR.rglob("*.toml"))
                                  if p.relative_to(CASES_DIR).parts[0] not in ("flowsheets", "studies")])
def test_every_shipped_case_runs_a_few_steps(tmp_path, name):
    from granulab.config import load_case
    from granulab.preflight import check_case
    from granulab.simulation import Simulation

    case = load_case(CASES_DIR / f"{name}.toml")
    if name in LIQUID_VARIANTS | VELOCITY_VARIANTS:
        # seed 001 cases (b)-(e) are case (a) with other liquid values: every name check
        # (granulab check), not a second 243 670-cell gas build each (CI time)
        check_case(case)
        return
    # reduced size for CI: fewer particles, a few steps
    for blk in case.particles:
        if blk.count is not None:  # (a file group keeps its file)
            blk.count = min(blk.count, 200)
    case.run.output_interval = case.run.dt * 5
    case.run.checkpoint_interval = case.run.dt * 10
    case.output.report = case.output.report and name in REPORTED
    sim = Simulation(case, out_dir=tmp_path / "out", device="cpu")
    s = sim.run(until=case.run.dt * 10)
    assert s.steps == 10
    assert np.all(np.isfinite(sim.state.x))
    assert (tmp_path / "out" / "particles.pvd").exists()
    assert (tmp_path / "out" / "results.h5").exists()
    assert (tmp_path / "out" / "report.html").exists() == (name in REPORTED)


def test_scale_link_cli_reproduces_table_3_3():
    # 002 table 3.3: d_p 1 -> 4 mm, rho_p 1460 -> 366 kg/m^3, Ar = 35 275.76 (g = 9.8)
    r = invoke("scale", "link", "--d-p", "0.001", "--rho-p", "1460", "--rho-g", "1.18415",
                "--nu-g", "1.85e-5", "--k", "4", "--bed-mass", "2", "--g", "9.8")
    assert r.returncode == 0, r.stderr
    assert "35275.8" in r.stdout and "0.004" in r.stdout and "365.888" in r.stdout
    r = invoke("scale", "link", "--d-p", "-0.001", "--rho-p", "1460", "--k", "4", "--bed-mass", "2")
    assert r.returncode == 2 and "d_p" in r.stderr


def test_default_results_directory_is_never_overwritten(tmp_path):
    case = write_case(tmp_path)
    for _ in range(2):
        r = run_cli("run", case, "--until", "0.0002", cwd=tmp_path)
        assert r.returncode == 0, r.stderr
    assert (tmp_path / "results" / "tiny" / "case.toml").exists()
    assert (tmp_path / "results" / "tiny-1" / "case.toml").exists()


@pytest.fixture(scope="module")
def apparatus_reference(tmp_path_factory):
    """The default main job at reduced size and its uninterrupted run's directory (one
    run for both signals)."""
    import tomllib

    from granulab.config import case_from_dict, dump_case

    tmp = tmp_path_factory.mktemp("apparatus")
    d = tomllib.loads((CASES_DIR / "default.toml").read_text())
    d["particles"][0]["count"] = 300
    # 590 steps (12 gas steps), a checkpoint every 74: interrupted after the third
    d["run"].update(end_time=0.01, output_interval=0.00125, checkpoint_interval=0.00125)
    d["output"] = {"vtk": False, "report": False}
    case = tmp / "small.toml"
    case.write_text(dump_case(case_from_dict(d, str(case))))
    ref = tmp / "ref"
    assert run_cli("run", case, "--out", ref).returncode == 0
    return case, ref


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGKILL])
def test_interrupted_apparatus_run_resumes_bit_identically(tmp_path, sig, apparatus_reference):
    # The default main job (top-spray apparatus: gas, jets, spray-zone tracking, probes)
    # at reduced size, interrupted after its third checkpoint: the resumed run ends in
    # exactly the state, gas, liquid and spray-zone passes of the uninterrupted one.
    case, ref = apparatus_reference
    out = tmp_path / "int"
    _interrupt_after_checkpoints(case, out, 3, sig)
    r = run_cli("run", "--resume", out)
    assert r.returncode == 0, r.stderr
    from granulab.io import ResultsStore, load_latest_checkpoint

    a, b = load_latest_checkpoint(ref), load_latest_checkpoint(out)
    assert a.step == b.step
    oa, ob = np.argsort(a.arrays["pid"]), np.argsort(b.arrays["pid"])
    for k in ("x", "v", "w", "liquid", "residence", "coll", "temperature", "film_temperature",
              "layer_mass", "radius"):
        assert np.array_equal(a.arrays[k][oa], b.arrays[k][ob]), k
    for k in ("gas_vel", "gas_pressure"):
        assert np.array_equal(a.arrays[k], b.arrays[k]), k
    with ResultsStore(ref / "results.h5", "r") as s1, ResultsStore(out / "results.h5", "r") as s2:
        sa, sb = s1.read_series("dem"), s2.read_series("dem")
        assert np.array_equal(sa["time"], sb["time"])
        assert np.array_equal(sa["liquid_on_particles"], sb["liquid_on_particles"])
