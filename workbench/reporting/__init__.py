"""Reports: figures (SVG, :mod:`svgplot`), HTML (jinja2) and PDF.

``render_report(results_dir, formats=("html", "pdf"))`` reads ``results.json`` and
``arrays.npz`` of a study's results directory and writes ``report.html`` (self-contained) and
``report.pdf`` (QtWebEngine in a child process; this package never imports Qt itself).
"""

from workbench.reporting.report import SECTIONS, ReportPaths, fmt, render_html, render_report

__all__ = ["SECTIONS", "ReportPaths", "fmt", "render_html", "render_report"]
