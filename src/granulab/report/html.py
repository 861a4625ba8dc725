"""``report.html``: one self-contained page per results directory (DESIGN.md principle 7).

Figures are embedded as base64 PNG (``data:image/png;base64,...``), the style sheet is
inline, there is no script and no external reference, so the file opens in any browser
from disk, can be mailed or archived on its own.  Written atomically.
"""
from __future__ import annotations

import base64
import html
import logging
import math
import time
from datetime import datetime
from pathlib import Path
from typing import Any

from ..analysis.run_analysis import load_or_analyze
from ..io import atomic_write_text
from ..results import Results
from .analysis_tables import collision_rows, spray_zone_rows
from .agglomerate_figures import AGGLOMERATE_FIGURES
from .figures import FIGURES, FigureOut
from .wet_figures import WET_FIGURES
from .spray_figures import SPRAY_FIGURES
from .thermal_figures import THERMAL_FIGURES

log = logging.getLogger(__name__)

__all__ = ["REPORT_FILE_NAME", "build_report_html", "write_report"]

REPORT_FILE_NAME = "report.html"

_CSS = """
:root { --ink:#1b1f24; --muted:#5a6472; --line:#d8dde3; --accent:#1f4e79; --bg:#f6f7f9; }
* { box-sizing:border-box; }
body { margin:0; font:15px/1.5 -apple-system,"Segoe UI",Roboto,"Helvetica Neue",Arial,sans-serif;
       color:var(--ink); background:var(--bg); }
header { background:var(--accent); color:#fff; padding:28px 40px 22px; }
header h1 { margin:0 0 4px; font-size:26px; font-weight:600; letter-spacing:.2px; }
header p.desc { margin:0 0 14px; max-width:70em; opacity:.92; }
header .kind { font-size:12px; text-transform:uppercase; letter-spacing:1px; opacity:.8; }
dl.meta { display:flex; flex-wrap:wrap; gap:6px 28px; margin:0; }
dl.meta div { min-width:9em; }
dl.meta dt { font-size:11px; text-transform:uppercase; letter-spacing:.8px; opacity:.75; }
dl.meta dd { margin:0; font-size:16px; font-weight:600; }
main { max-width:1080px; margin:0 auto; padding:24px 40px 48px; }
section { background:#fff; border:1px solid var(--line); border-radius:6px; padding:18px 24px;
          margin:0 0 20px; }
h2 { font-size:18px; margin:0 0 12px; color:var(--accent); font-weight:600; }
table { border-collapse:collapse; width:100%; font-size:14px; }
th, td { text-align:left; padding:5px 10px; border-bottom:1px solid var(--line); vertical-align:top; }
th { width:32%; color:var(--muted); font-weight:500; }
td.num { font-variant-numeric:tabular-nums; }
figure { margin:0; }
figure img { max-width:100%; height:auto; display:block; margin:0 auto; }
figcaption { color:var(--muted); font-size:13px; margin-top:8px; }
p.note { color:var(--muted); font-style:italic; margin:0; }
details summary { cursor:pointer; color:var(--accent); }
pre { background:var(--bg); border:1px solid var(--line); padding:12px; overflow:auto;
      font-size:12.5px; line-height:1.4; }
footer { color:var(--muted); font-size:12px; text-align:center; padding:0 0 24px; }
@media print { body { background:#fff; } section { break-inside:avoid; border:none; } }
"""


def _e(x: Any) -> str:
    return html.escape(str(x), quote=True)


def _num(x: Any, unit: str = "", digits: int = 4) -> str:
    """A number for a table cell: 4 significant digits, '—' for None/NaN."""
    if x is None:
        return "—"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, int):
        s = f"{x:,}".replace(",", "\u202f")
    else:
        xf = float(x)
        if not math.isfinite(xf):
            return "—"
        s = f"{xf:.{digits}g}"
    return f"{s} {unit}".strip()


def _duration(seconds: float | None) -> str:
    if seconds is None:
        return "—"
    s = float(seconds)
    if s < 120:
        return f"{s:.1f} s"
    h, rem = divmod(int(round(s)), 3600)
    m, sec = divmod(rem, 60)
    return f"{h} h {m:02d} min" if h else f"{m} min {sec:02d} s"


def _vec(v, unit: str = "m") -> str:
    return "(" + ", ".join(f"{float(a):.4g}" for a in v) + f") {unit}"


def _size(spec) -> str:
    k = spec.kind
    if k == "mono":
        return f"mono, d = {spec.diameter * 1e3:.4g} mm"
    if k == "normal":
        return f"normal, mean {spec.mean * 1e3:.4g} mm, std {spec.std * 1e3:.4g} mm"
    if k == "lognormal":
        return f"lognormal, median {spec.mean * 1e3:.4g} mm, σ_g {spec.sigma:.4g}"
    return f"table of {len(spec.diameters or [])} diameters ({spec.basis} basis)"


def _rows(rows: list[tuple[str, str]]) -> str:
    return "<table>" + "".join(f"<tr><th>{_e(k)}</th><td class=\"num\">{_e(v)}</td></tr>"
                               for k, v in rows) + "</table>"


def _case_rows(case, results_dir: Path) -> list[tuple[str, str]]:
    r = case.run
    rows = [
        ("results directory", str(results_dir.resolve())),
        ("domain", f"{_vec(case.domain.lo)} to {_vec(case.domain.hi)}"),
        ("time step dt", _num(r.dt, "s")),
        ("end time (case) / output interval", f"{_num(r.end_time, 's')} / {_num(r.output_interval, 's')}"),
        ("device / seed", f"{r.device} / {r.seed}"),
        ("contact models", f"normal {case.dem.normal}, tangential {case.dem.tangential}, "
                           f"rolling {case.dem.rolling}"),
        ("gravity", _vec(case.dem.gravity, "m/s²")),
    ]
    for m in case.materials:
        rows.append((f"material {m.name}", f"ρ = {m.density:.4g} kg/m³, E = {m.youngs_modulus:.3g} Pa, "
                                           f"ν = {m.poisson_ratio:.3g}"))
    for it in case.interactions:
        extra = [f"e = {it.restitution:.3g}", f"μ = {it.friction:.3g}"]
        if getattr(it, "rolling_friction", None):
            extra.append(f"μ_r = {it.rolling_friction:.3g}")
        rows.append((f"interaction {' – '.join(it.materials)}", ", ".join(extra)))
    if case.from_run is not None:
        rows.append(("particles from run", f"{case.from_run.dir} at "
                     + (f"t = {case.from_run.time:g} s" if case.from_run.time is not None else "its last snapshot")))
    for b in case.particles:
        if b.file is not None:
            rows.append((f"particles {b.name}", f"from file {b.file} ({b.format}, unit {b.unit}), "
                                                f"default material {b.material}"))
            continue
        count = _num(b.count) if b.count is not None else "lattice-filled"
        rows.append((f"particles {b.name}", f"{count} × {b.material}, {_size(b.size)}, "
                                            f"{b.method} fill"))
    for p in case.pour:
        rate = f"{p.rate:.4g} 1/s" if p.rate is not None else f"{p.mass_rate:.4g} kg/s"
        rows.append((f"pour {p.name}", f"{p.material}, {_size(p.size)}, {rate}"))
    for o in case.outlets:
        rows.append((f"outlet {o.name}", f"{o.region.type} region"))
    if case.walls:
        rows.append(("walls", ", ".join(f"{w.name} ({w.type}, {w.material})" for w in case.walls)))
    g = case.gas
    if g is not None:
        ext = [float(h) - float(lo) for lo, h in zip(case.domain.lo, case.domain.hi)]
        dx = [e / n * 1e3 for e, n in zip(ext, g.cells)]
        rows.append(("gas grid", f"{' × '.join(str(int(n)) for n in g.cells)} cells of "
                                 f"{' × '.join(f'{d:.3g}' for d in dx)} mm"))
        rows.append(("gas", f"ρ = {g.density:.4g} kg/m³, μ = {g.viscosity:.4g} Pa s, "
                            f"turbulence {g.turbulence}"))
        for b in g.boundaries:
            desc = f"{b.type} on {b.face}"
            v = getattr(b, "velocity", None)
            if b.type == "inlet":
                if v is not None:
                    desc += f", {v:.4g} m/s"
                if getattr(b, "mass_flow", None) is not None:
                    desc += f", {b.mass_flow:.4g} kg/s"
                if getattr(b, "schedule", None):
                    desc += f", schedule of {len(b.schedule)} steps"
            rows.append((f"gas boundary {b.name}", desc))
        for j in g.jets:
            rows.append((f"gas jet {j.name}", f"{j.mass_flow:.4g} kg/s, d = {j.diameter * 1e3:.3g} mm"))
        c = case.coupling
        rows.append(("coupling", f"drag {c.drag}, void fraction {c.void_fraction}, "
                                 f"≤ {c.substeps} DEM steps per gas step, ε_min = {c.eps_min:.3g}"))
    return rows


def _summary_rows(s: dict) -> list[tuple[str, str]]:
    second = f"t ≥ {s['t_from']:.4g} s" if s.get("t_from") is not None else "second half"
    rows = [
        ("particles (end)", _num(s["particles"])),
        ("simulated time", _num(s["end_time"], "s")),
        ("wall time (from log.txt)", _duration(s["wall_time"])),
        ("output rows / particle snapshots / fluid snapshots",
         f"{s['output_rows']} / {s['particle_snapshots']} / {s['fluid_snapshots']}"),
        (f"mean bed height ({second})", _num(None if s["bed_height_mean"] is None
                                             else s["bed_height_mean"] * 1e3, "mm")),
        (f"mean kinetic energy ({second})", _num(s["kinetic_energy_mean"], "J")),
        (f"mean contacts ({second})", _num(s["contacts_mean"])),
    ]
    if s["coupled"]:
        dp, sd = s.get("bed_pressure_drop_mean"), s.get("bed_pressure_drop_std")
        rows.append((f"mean bed pressure drop ({second})",
                     _num(dp, "Pa") + (f" ± {sd:.3g} Pa (std)" if dp is not None and sd is not None else "")))
        w = s.get("bed_weight_per_area")
        rows.append(("buoyant bed weight / area", _num(w, "Pa")))
        if dp is not None and w:
            rows.append(("pressure drop / bed weight", _num(dp / w, digits=3)))
        rows.append(("mean gas fraction (domain)", _num(s.get("gas_fraction_mean"))))
    return rows


def _figure_html(f: FigureOut) -> str:
    parts = [f"<section id=\"{_e(f.key)}\"><h2>{_e(f.title)}</h2>"]
    if f.png is not None:
        b64 = base64.b64encode(f.png).decode("ascii")
        parts.append(f"<figure><img alt=\"{_e(f.title)}\" src=\"data:image/png;base64,{b64}\">"
                     f"<figcaption>{_e(f.caption)}</figcaption></figure>")
        if f.note:
            parts.append(f"<p class=\"note\">{_e(f.note)}</p>")
    else:
        parts.append(f"<p class=\"note\">Figure skipped: {_e(f.note)}</p>")
    parts.append("</section>")
    return "".join(parts)


def make_figures(results: Results) -> list[FigureOut]:
    """Every report figure (a failing figure becomes a note; the error is logged)."""
    series = results.series_arrays("dem")
    out = []
    for fn in (*FIGURES, *AGGLOMERATE_FIGURES, *SPRAY_FIGURES, *WET_FIGURES, *THERMAL_FIGURES):
        try:
            fig = fn(results, series)
            if fig is not None:  # None: the figure does not apply to this run
                out.append(fig)
        except Exception as err:  # one broken figure must not cost the whole report
            log.exception("report figure %s failed", fn.__name__)
            out.append(FigureOut(fn.__name__.removeprefix("fig_"), fn.__doc__.splitlines()[0],
                                 note=f"could not be drawn ({type(err).__name__}: {err})"))
    return out


def build_report_html(results: Results) -> str:
    """The report page of ``results`` as one HTML string (self-contained)."""
    from .._version import __version__

    case = results.case
    s = results.summary()
    figs = make_figures(results)
    now = datetime.now().strftime("%Y-%m-%d %H:%M")
    kind = "CFD–DEM (coupled gas and particles)" if s["coupled"] else "DEM only"
    meta = [("run date", s.get("run_started") or "—"), ("particles", _num(s["particles"])),
            ("simulated time", _num(s["end_time"], "s")), ("wall time", _duration(s["wall_time"])),
            ("report generated", now)]
    meta_html = "".join(f"<div><dt>{_e(k)}</dt><dd>{_e(v)}</dd></div>" for k, v in meta)
    toml = results.case_toml or ""
    try:
        data = load_or_analyze(results)
    except Exception:  # noqa: BLE001 - the report still shows everything else
        log.exception("analysis for the report failed")
        data = {}
    spray_rows, coll_rows = spray_zone_rows(data), collision_rows(data)
    body = [
        "<header>",
        f"<div class=\"kind\">granulab results · {_e(kind)}</div>",
        f"<h1>{_e(case.case.name)}</h1>",
        f"<p class=\"desc\">{_e(case.case.description)}</p>" if case.case.description else "",
        f"<dl class=\"meta\">{meta_html}</dl>",
        "</header><main>",
        f"<section id=\"summary\"><h2>Results summary</h2>{_rows(_summary_rows(s))}</section>",
        (f"<section id=\"spray_zone\"><h2>Spray zone (seed 004 table 4)</h2>{_rows(spray_rows)}</section>"
         if spray_rows else ""),
        (f"<section id=\"collisions\"><h2>Compartments and collisions</h2>{_rows(coll_rows)}</section>"
         if coll_rows else ""),
        f"<section id=\"case\"><h2>Case</h2>{_rows(_case_rows(case, results.dir))}"
        f"<details><summary>Resolved case file (case.toml)</summary><pre>{_e(toml)}</pre>"
        "</details></section>",
        *(_figure_html(f) for f in figs),
        "</main>",
        f"<footer>granulab {_e(__version__)} · {_e(results.dir.resolve())} · "
        f"rebuild with <code>granulab report {_e(results.dir)}</code></footer>",
    ]
    return ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            "<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">"
            f"<meta name=\"generator\" content=\"granulab {_e(__version__)}\">"
            f"<title>{_e(case.case.name)} · granulab report</title>"
            f"<style>{_CSS}</style></head><body>\n" + "\n".join(b for b in body if b)
            + "\n</body></html>\n")


def write_report(results_dir: str | Path | Results) -> Path:
    """Write ``<results_dir>/report.html`` atomically and return its path.

    ``results_dir`` is a results directory (or a :class:`~granulab.Results`); raises
    :class:`~granulab.results.NotAResultsDirectoryError` if it is not one.
    """
    results = results_dir if isinstance(results_dir, Results) else Results(results_dir)
    t0 = time.perf_counter()
    text = build_report_html(results)
    path = atomic_write_text(results.dir / REPORT_FILE_NAME, text)
    log.info("report written to %s in %.2f s", path, time.perf_counter() - t0)
    return path
