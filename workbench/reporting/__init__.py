"""Reports: figures (SVG, :mod:`svgplot`), HTML (jinja2) and PDF.

``render_report(StudyResult.load(results_dir), formats=("html", "pdf"))`` writes
``report.html`` (self-contained) and ``report.pdf`` (QtWebEngine in a child process; this
package never imports Qt itself) into a study's results folder.
"""

from workbench.reporting.report import SECTIONS, ReportPaths, fmt, render_html, render_report

__all__ = ["SECTIONS", "ReportPaths", "fmt", "render_html", "render_report"]
