"""Parameter studies on dask.distributed (granulab.study, ``granulab study``).

* a 6-run study of the default case (2 gas velocities x 3 spray rates) on a LocalCluster
  gives summary.csv / summary.html whose numbers are the runs' own and follow the
  overrides (liquid sprayed = spray rate x end time; the spray zone's mass flow is the
  override; particle number conserved; the pressure drop differs with the velocity);
* a worker killed (SIGKILL) mid-run: the run is started again from its checkpoint; killed
  again, it is recorded as failed and the others finish; the same command then continues
  it from its checkpoint (the result bit-identical to an uninterrupted twin run) and
  leaves the finished runs alone;
* bad study files: clear messages naming file, key and value, exit code 2, nothing written.
"""
from __future__ import annotations

import base64
import csv
import json
import os
import re
import signal
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from granulab.cli import app
from granulab.errors import CaseError
from granulab.study import load_study, plan_runs, run_study

END = 0.0034  # 200 steps of 1.7e-5 s: the shortest run with a gas step and two output rows
COMMON = f"""
[common]
"run.end_time" = {END}
"run.output_interval" = 0.0017
"run.checkpoint_interval" = 0.0017
output = {{ vtk = false, report = false }}
"""
OUTPUTS = ["stats.liquid_sprayed.final", "stats.bed_pressure_drop.mean", "stats.particles",
           "summary.bed_height_mean", "analysis.spray_zone.zone.mass_flow"]


def _write(tmp_path: Path, text: str, name: str = "study.toml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def _csv_rows(path: Path) -> list[dict]:
    with path.open(newline="") as fh:
        return list(csv.DictReader(fh))


def test_six_run_study_on_a_local_cluster(tmp_path):
    from distributed import LocalCluster

    study = _write(tmp_path, f"""
name = "six"
base = "default"
outputs = {json.dumps(OUTPUTS)}
{COMMON}
[grid]
apparatus.params.velocity = [1.12, 1.68]      # TOML dotted key (unquoted) = quoted key
"spray.mass_flow" = [0.82e-5, 1.64e-5, 3.28e-5]
""")
    out = tmp_path / "out"
    # an existing scheduler (the --scheduler path), sized by the rule: 2 cores // 1 thread
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                      env={"NUMBA_NUM_THREADS": "1"}) as cluster:
        res = run_study(study, out=out, scheduler=cluster.scheduler_address)
    assert res.complete and sorted(res.executed) == sorted(r["id"] for r in res.runs)
    rows = _csv_rows(out / "summary.csv")
    assert len(rows) == 6
    assert list(rows[0]) == ["run", "status", "apparatus.params.velocity", "spray.mass_flow", *OUTPUTS,
                             "wall_time_s", "error"]
    assert [r["run"] for r in rows] == [
        "000-velocity-1.12_mass_flow-8.2e-06", "001-velocity-1.12_mass_flow-1.64e-05",
        "002-velocity-1.12_mass_flow-3.28e-05", "003-velocity-1.68_mass_flow-8.2e-06",
        "004-velocity-1.68_mass_flow-1.64e-05", "005-velocity-1.68_mass_flow-3.28e-05"]
    dp = {}
    for r in rows:
        assert r["status"] == "done" and r["error"] == ""
        mdot, u = float(r["spray.mass_flow"]), float(r["apparatus.params.velocity"])
        # the zone model sprays mdot every step: sum of 200 increments mdot dt -> round-off only
        assert float(r["stats.liquid_sprayed.final"]) == pytest.approx(mdot * END, rel=1e-12)
        assert float(r["analysis.spray_zone.zone.mass_flow"]) == mdot  # the override reached the run
        assert float(r["stats.particles"]) == 3000.0  # no outlet: number conserved
        # the summary's numbers are the run's own: its stats.csv (10 digits), second half
        run_dir = out / "runs" / r["run"]
        st = _csv_rows(run_dir / "stats.csv")
        t = np.array([float(s["time"]) for s in st])
        late = t >= 0.5 * t[-1]
        mean_dp = np.mean([float(s["bed_pressure_drop"]) for s, ok in zip(st, late) if ok])
        assert float(r["stats.bed_pressure_drop.mean"]) == pytest.approx(mean_dp, rel=1e-9)
        assert json.loads((run_dir / "study-done.json").read_text())["outputs"]["stats.particles"] == 3000.0
        dp.setdefault(mdot, {})[u] = float(r["stats.bed_pressure_drop.mean"])
    for by_u in dp.values():  # the gas velocity changes the bed's pressure drop (> 10 %)
        assert abs(by_u[1.68] - by_u[1.12]) > 0.1 * abs(by_u[1.12])
    man = json.loads((out / "manifest.json").read_text())
    assert [(r["status"], r["attempts"], r["error"]) for r in man["runs"]] == [("done", 1, None)] * 6
    assert all(r["wall_time"] > 0 for r in man["runs"])
    page = (out / "summary.html").read_text()
    assert page.count("<tr>") == 7  # header + 6 runs
    pngs = re.findall(r'src="data:image/png;base64,([^"]+)"', page)
    # every output (5) against every numeric varied key (2)
    assert len(pngs) == 10
    assert all(base64.b64decode(p)[:8] == b"\x89PNG\r\n\x1a\n" for p in pngs)


def _kill_attempts(run_dir: Path, killed: list, kills: int = 2, timeout: float = 180.0) -> None:
    """SIGKILL the worker process of each of the first ``kills`` attempts at the run in
    ``run_dir``: the first once the run's ``latest`` checkpoint pointer names its
    checkpoint at step 100 of 200 (t = 0.0017 s; checkpoint and pointer are replaced
    atomically, the pointer last), each later one as soon as it has started."""
    t0 = time.monotonic()
    while len(killed) < kills and time.monotonic() - t0 < timeout:
        time.sleep(0.01)
        try:
            att = json.loads((run_dir / "study-attempts.json").read_text())
        except (OSError, ValueError):
            continue
        if len(att) != len(killed) + 1 or (run_dir / "study-done.json").exists():
            continue
        if not killed:
            latest = run_dir / "checkpoints" / "latest"
            if not latest.is_file() or latest.read_text().strip() != "ckpt_000000000100.npz":
                continue
        os.kill(att[-1]["pid"], signal.SIGKILL)
        killed.append(att[-1]["pid"])


def test_killed_worker_is_retried_reported_and_the_same_command_finishes_the_study(tmp_path):
    study = _write(tmp_path, f"""
name = "kill"
base = "default"
outputs = ["stats.liquid_sprayed.final", "stats.kinetic_energy.final"]
{COMMON}
[[runs]]
name = "victim"
"spray.mass_flow" = 1.64e-5

[[runs]]
name = "twin"               # the same case as the victim, never interrupted
"spray.mass_flow" = 1.64e-5

[[runs]]
name = "other"
"spray.mass_flow" = 3.28e-5

[cluster]
workers = 2
retries = 1                 # a run whose worker dies is started once more
""")
    out = tmp_path / "out"
    runs = {n: out / "runs" / f"{i:03d}-{n}" for i, n in enumerate(("victim", "twin", "other"))}
    killed: list = []
    # the victim's worker is killed mid-run, and again in the retry: the run fails
    killer = threading.Thread(target=_kill_attempts, args=(runs["victim"], killed), daemon=True)
    killer.start()
    cli = CliRunner()
    first = cli.invoke(app, ["study", str(study), "--out", str(out)])
    killer.join(timeout=5)
    assert len(killed) == 2, first.output
    assert first.exit_code == 5, first.output  # some runs failed
    man = {r["id"]: r for r in json.loads((out / "manifest.json").read_text())["runs"]}
    v = man["000-victim"]
    assert v["status"] == "failed" and v["attempts"] == 2
    assert "worker process running it died (killed or out of memory) on each of 2 attempt(s)" in v["error"]
    assert not (runs["victim"] / "study-done.json").exists()
    assert (man["001-twin"]["status"], man["002-other"]["status"]) == ("done", "done")
    att = json.loads((runs["victim"] / "study-attempts.json").read_text())
    assert [a["pid"] for a in att] == killed
    # the automatic retry continued from the checkpoint at step 100
    assert att[0]["resumed_from"] is None and att[1]["resumed_from"] == pytest.approx(0.0017, rel=1e-12)
    before = {n: (runs[n] / "study-done.json").stat().st_mtime_ns for n in ("twin", "other")}
    att_before = {n: (runs[n] / "study-attempts.json").read_text() for n in ("twin", "other")}

    second = cli.invoke(app, ["study", str(study), "--out", str(out)])
    assert second.exit_code == 0, second.output
    assert "(1 run now)" in second.output
    man = {r["id"]: r for r in json.loads((out / "manifest.json").read_text())["runs"]}
    assert [man[k]["status"] for k in sorted(man)] == ["done"] * 3
    # the finished runs were not redone: markers untouched, one execution each
    assert {n: (runs[n] / "study-done.json").stat().st_mtime_ns for n in ("twin", "other")} == before
    assert {n: (runs[n] / "study-attempts.json").read_text() for n in ("twin", "other")} == att_before
    assert (man["001-twin"]["attempts"], man["002-other"]["attempts"]) == (1, 1)
    # the victim's third execution continued from its checkpoint ...
    att = json.loads((runs["victim"] / "study-attempts.json").read_text())
    assert len(att) == 3 and man["000-victim"]["attempts"] == 3
    assert att[2]["resumed_from"] == pytest.approx(0.0017, rel=1e-12)
    assert "resumed from checkpoint" in (runs["victim"] / "log.txt").read_text()
    # ... and ended bit-identical to its uninterrupted twin (CPU continuation is exact)
    assert (runs["victim"] / "stats.csv").read_text() == (runs["twin"] / "stats.csv").read_text()
    rows = {r["run"]: r for r in _csv_rows(out / "summary.csv")}
    assert rows["000-victim"]["stats.kinetic_energy.final"] == rows["001-twin"]["stats.kinetic_energy.final"]
    assert float(rows["002-other"]["stats.liquid_sprayed.final"]) == pytest.approx(3.28e-5 * END, rel=1e-12)
    # a third call has nothing to run
    third = cli.invoke(app, ["study", str(study), "--out", str(out), "--dry-run"])
    assert third.exit_code == 0 and "3 runs (0 to run)" in third.output


BAD = [
    # (study text, what the message must contain)
    ('base = "default"\noutputs = ["stats.particles"]\nspeed = 3\n[grid]\n"spray.mass_flow" = [1e-5]\n',
     ["[speed] unknown key", "allowed here: name, description, base"]),
    ('base = "default"\noutputs = ["stats.particles"]\n[grid]\n"run.end_tme" = [0.1, 0.2]\n',
     ["[run.end_tme] unknown case key", "'end_tme' is not a key of [run]", "nearby keys: run.end_time"]),
    ('base = "default"\noutputs = ["stats.particles"]\n[grid]\n"sprai.mass_flow" = [1e-5]\n',
     ["[sprai.mass_flow] unknown case key", "nearby keys: spray.mass_flow"]),
    ('base = "default"\noutputs = ["stats.particles"]\n[grid]\n"spray.mass_flow" = []\n',
     ["[grid]", "'spray.mass_flow' has an empty list of values"]),
    ('base = "default"\noutputs = ["stats.particles"]\n[grid]\n',
     ["the study has no runs"]),
    ('base = "default"\noutputs = ["stats.particles"]\n[grid]\n"spray.mass_flow" = [1e-5, -1.0]\n',
     ["run 001-mass_flow--1", "[spray.mass_flow]", "(got -1.0)"]),
    ('base = "default"\noutputs = ["stats.particles"]\n[grid]\n"apparatus.params.velocty" = [1.0]\n',
     ["run 000-velocty-1", "velocty"]),
    ('base = "default"\noutputs = ["bed_height"]\n[grid]\n"spray.mass_flow" = [1e-5]\n',
     ["[outputs]", "use stats.<column>"]),
    ('base = "no_such_case"\noutputs = ["stats.particles"]\n[grid]\n"spray.mass_flow" = [1e-5]\n',
     ["[base] case 'no_such_case' not found"]),
    ('base = "default"\noutputs = ["stats.particles"]\n[grid]\n"materials.3.density" = [300.0]\n',
     ["[materials.3.density] index 3 is out of range: the base case has 2 item(s)"]),
    ('base = "default"\noutputs = ["stats.particles"]\n[cluster]\nworkers = 0\n[grid]\n"run.dt" = [1e-5]\n',
     ["[cluster.workers]", "(got 0)"]),
    ('base = "default"\noutputs = ["stats.particles"]\n[[runs]]\nname = "../evil"\n"run.dt" = 1e-5\n',
     ["[runs] runs.0.name must be letters, digits", "(got '../evil')"]),
]


@pytest.mark.parametrize("text,expect", BAD, ids=[f"bad{k}" for k in range(len(BAD))])
def test_bad_study_files_exit_2_naming_file_key_and_value(tmp_path, text, expect):
    study = _write(tmp_path, text)
    res = CliRunner().invoke(app, ["study", str(study), "--out", str(tmp_path / "out")])
    assert res.exit_code == 2, res.output
    flat = " ".join(res.output.split())
    assert str(study) in flat.replace(" ", "") or str(study) in flat
    for piece in expect:
        assert piece in flat, (piece, flat)
    assert not (tmp_path / "out").exists()  # nothing written


def test_dotted_keys_by_name_and_index_reach_the_case(tmp_path):
    study = _write(tmp_path, f"""
base = "default"
outputs = ["stats.particles"]
{COMMON}
[[runs]]
"materials.alumina.density" = 300.0
"interactions.1.friction" = 0.4
"domain.lo.0" = -0.08
""")
    (run,) = plan_runs(load_study(study))
    c = run.case
    assert (c.materials[0].density, c.interactions[1].friction, c.domain.lo[0]) == (300.0, 0.4, -0.08)
    assert c.run.end_time == END and c.output.vtk is False
    assert run.id == "000-density-300_friction-0.4_0--0.08"
    with pytest.raises(CaseError, match=r"no item named 'steel'; the base case has: alumina, wall"):
        plan_runs(load_study(_write(tmp_path, 'base = "default"\noutputs = ["stats.particles"]\n'
                                              '[[runs]]\n"materials.steel.density" = 1.0\n', "b.toml")))


def test_shipped_studies_plan_six_runs_each():
    from granulab.clikit import CASES_DIR

    for name, key in (("default_design_space", "spray.mass_flow"),
                      ("gpcg1_design_space", "apparatus.params.inlet_temperature")):
        runs = plan_runs(load_study(CASES_DIR / "studies" / f"{name}.toml"))
        assert len(runs) == 6 and len({r.id for r in runs}) == 6
        assert all(key in r.overrides for r in runs)
    g = plan_runs(load_study(CASES_DIR / "studies" / "gpcg1_design_space.toml"))
    # seed 002 table 3.4: the mass flows of 80/110/130 m^3/h at 30 and 50 degC
    assert sorted({r.case.apparatus.params["mass_flow"] for r in g}) == [0.0263, 0.0362, 0.0428]
    assert sorted({r.case.apparatus.params["inlet_temperature"] for r in g}) == [303.15, 323.15]



def test_shipped_seed001_study_is_the_five_case_files():
    # cases/studies/grohn_rotor_wet.toml: one base case (b) and five named points; each
    # point's liquid keys equal those of the shipped case file of the same letter, so
    # the study and the five cases (validation/seed001_rotor_wet.py) run the same physics
    from granulab.clikit import CASES_DIR
    from granulab.config import load_case

    runs = plan_runs(load_study(CASES_DIR / "studies" / "grohn_rotor_wet.toml"))
    assert [r.id for r in runs] == ["000-a_1vol", "001-b_5vol", "002-c_low_tension",
                                    "003-d_high_viscosity", "004-e_coating"]
    files = ["a_1vol", "b_5vol", "c_low_tension", "d_high_viscosity", "e_coating"]
    for run, name in zip(runs, files):
        ref = load_case(CASES_DIR / "rotor" / f"grohn_rotor_wet_{name}.toml")
        assert run.case.wet.initial_liquid == ref.wet.initial_liquid
        for a, b in zip(run.case.interactions, ref.interactions):
            assert (a.surface_tension, a.liquid_viscosity) == (b.surface_tension, b.liquid_viscosity)
        assert run.case.run.end_time == ref.run.end_time == 2.0


def test_localcluster_sizing_rule_and_study_imports_no_cli():
    from granulab.study import default_workers

    assert [default_workers(t, cores=c) for t, c in ((1, 2), (2, 2), (4, 2), (2, 16), (3, 16))] == [2, 1, 1, 8, 5]
    from test_imports import import_graph

    g = import_graph()
    assert not any("granulab.cli" in g[m] for m in g if m.startswith("granulab.study"))


def test_docs_hold_the_generated_key_reference():
    from granulab.study.reference import study_reference_markdown

    doc = (Path(__file__).resolve().parents[1] / "docs" / "studies.md").read_text()
    assert study_reference_markdown() in doc
