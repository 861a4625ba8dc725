"""HTML report of a results directory (DESIGN.md principle 7).

``write_report(dir)`` (and ``granulab report DIR``) writes ``dir/report.html``: a single
self-contained page -- figures embedded as base64 PNG, inline style, no scripts, no
external references -- with the case summary and the run's key figures.
"""
from .html import REPORT_FILE_NAME, build_report_html, write_report

__all__ = ["REPORT_FILE_NAME", "build_report_html", "write_report"]
