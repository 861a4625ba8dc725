"""The study's summary: ``summary.csv`` (one row per run: id, status, the varied case
keys, the chosen outputs, wall time, error) and ``summary.html`` (the same table and a
comparison plot of each output against each numeric varied key, one line per
combination of the other varied keys; self-contained, figures embedded as PNG).
Both written atomically.
"""
from __future__ import annotations

import base64
import csv
import html
import io
import json
import math
from datetime import datetime
from pathlib import Path
from typing import Any

from ..io.atomic import atomic_write_bytes, atomic_write_text

__all__ = ["write_summary", "summary_rows", "comparison_plots"]


def _cell(v) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else ""
    if isinstance(v, (list, dict)):
        return json.dumps(v)
    return str(v)


def summary_rows(records: list[dict], keys: list[str], outputs: list[str]) -> tuple[list[str], list[list[str]]]:
    """Header and rows of summary.csv."""
    header = ["run", "status", *keys, *outputs, "wall_time_s", "error"]
    rows = []
    for r in records:
        vals = r.get("outputs") or {}
        rows.append([r["id"], r["status"], *(_cell(r["overrides"].get(k)) for k in keys),
                     *(_cell(vals.get(o)) for o in outputs), _cell(r.get("wall_time")),
                     (r.get("error") or "").replace("\n", " ")])
    return header, rows


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def comparison_plots(records: list[dict], keys: list[str], outputs: list[str]) -> list[tuple[str, bytes]]:
    """(title, PNG) of each output against each numeric varied key with at least two
    values; one line per combination of the other varied keys (finished runs only)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    done = [r for r in records if r["status"] == "done"]
    figs = []
    for k in keys:
        xs = [r["overrides"].get(k) for r in records]
        if not all(_is_number(x) for x in xs) or len(set(xs)) < 2:
            continue
        others = [o for o in keys if o != k]
        for out in outputs:
            groups: dict[str, list[tuple[float, float]]] = {}
            for r in done:
                y = (r.get("outputs") or {}).get(out)
                if not _is_number(y):
                    continue
                label = ", ".join(f"{o.split('.')[-1]} = {_cell(r['overrides'].get(o))}" for o in others
                                  if o in r["overrides"]) or "runs"
                groups.setdefault(label, []).append((float(r["overrides"][k]), float(y)))
            if not groups:
                continue
            fig, ax = plt.subplots(figsize=(6.4, 3.8))
            for label, pts in groups.items():
                pts.sort()
                ax.plot([p[0] for p in pts], [p[1] for p in pts], "o-", label=label)
            ax.set_xlabel(k)
            ax.set_ylabel(out)
            ax.set_title(f"{out} vs {k}", fontsize=10)
            ax.grid(alpha=0.3)
            if len(groups) > 1 or others:
                ax.legend(fontsize=8)
            buf = io.BytesIO()
            fig.savefig(buf, format="png", dpi=100, bbox_inches="tight")
            plt.close(fig)
            figs.append((f"{out} vs {k}", buf.getvalue()))
    return figs


_CSS = """
body{margin:0;font:15px/1.5 -apple-system,"Segoe UI",Roboto,Arial,sans-serif;color:#1b1f24;background:#f6f7f9}
header{background:#1f4e79;color:#fff;padding:24px 40px}header h1{margin:0 0 4px;font-size:24px}
main{max-width:1180px;margin:0 auto;padding:24px 40px}
section{background:#fff;border:1px solid #d8dde3;border-radius:6px;padding:16px 22px;margin:0 0 18px;overflow-x:auto}
h2{font-size:18px;margin:0 0 10px;color:#1f4e79}table{border-collapse:collapse;font-size:13px}
th,td{text-align:left;padding:3px 8px;border-bottom:1px solid #d8dde3}td.num{font-variant-numeric:tabular-nums}
td.failed{color:#b00020}figure{display:inline-block;margin:6px}img{max-width:100%}
footer{color:#5a6472;font-size:12px;text-align:center;padding:0 0 20px}
"""


def _e(x) -> str:
    return html.escape(str(x), quote=True)


def _html(info: dict[str, Any], header: list[str], rows: list[list[str]], figs: list[tuple[str, bytes]]) -> str:
    from .. import __version__

    n_done = sum(1 for r in rows if r[1] == "done")
    parts = [f"<header><div>granulab study</div><h1>{_e(info['name'])}</h1><p>{_e(info.get('description', ''))}</p>"
             f"<p>{n_done} of {len(rows)} runs finished · base case {_e(info.get('base', ''))}</p></header><main>"]

    def fmt(v: str) -> str:
        try:
            return f"{float(v):.6g}"
        except ValueError:
            return v

    head = "".join(f"<th>{_e(h)}</th>" for h in header)
    body = "".join("<tr>" + "".join(
        f"<td class=\"{'failed' if (j == 1 and c != 'done') else 'num'}\">{_e(fmt(c) if 1 < j < len(r) - 1 else c)}</td>"
        for j, c in enumerate(r)) + "</tr>" for r in rows)
    parts.append(f"<section><h2>Runs</h2><table><tr>{head}</tr>{body}</table></section>")
    if figs:
        parts.append("<section><h2>Comparison plots</h2>" + "".join(
            f"<figure><img alt=\"{_e(t)}\" src=\"data:image/png;base64,{base64.b64encode(png).decode('ascii')}\">"
            f"<figcaption>{_e(t)}</figcaption></figure>" for t, png in figs) + "</section>")
    parts.append("</main>")
    parts.append(f"<footer>granulab {_e(__version__)} · {datetime.now():%Y-%m-%d %H:%M}</footer>")
    return ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            f"<title>{_e(info['name'])} · granulab study</title><style>{_CSS}</style></head><body>\n"
            + "\n".join(parts) + "\n</body></html>\n")


def write_summary(out_dir: str | Path, info: dict[str, Any], records: list[dict], keys: list[str],
                  outputs: list[str]) -> tuple[Path, Path]:
    """Write ``summary.csv`` and ``summary.html`` into ``out_dir``; returns their paths.
    ``info``: name, description, base of the study."""
    d = Path(out_dir)
    header, rows = summary_rows(records, keys, outputs)
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerows([header, *rows])
    atomic_write_text(d / "summary.csv", buf.getvalue())
    page = _html(info, header, rows, comparison_plots(records, keys, outputs))
    atomic_write_bytes(d / "summary.html", page.encode("utf-8"))
    return d / "summary.csv", d / "summary.html"
