"""The commands over a saved study's results folder, read through
:meth:`workbench.studies.results.StudyResult.load` (the reporting layer below renders what it
is given and reads no folder itself):

``workbench report RESULTS_DIR [--format html,pdf] [--interactive|--static]`` re-renders the
report. Reads only results.json and arrays.npz (nothing is recomputed); the HTML is interactive
by default (plotly figures embedded, still one offline file; ``--static`` or the study's
``[report] interactive = false``: images only), the PDF
always prints the static figures. The size of each file written goes to stderr; the last line
on stdout is the path of the report (the PDF when it was written, else the HTML).

``workbench export RESULTS_DIR --format csv [-o DIR]`` writes every saved array as CSV
(:mod:`workbench.reporting.export`).
"""

from __future__ import annotations

import sys
from pathlib import Path

from workbench.errors import InputError


def add_arguments(parser, name: str) -> None:
    if name == "export":
        parser.add_argument("results_dir", metavar="RESULTS_DIR",
                            help="a study's results folder (with results.json and arrays.npz)")
        parser.add_argument("--format", default="csv", metavar="FORMAT",
                            help="file format: csv (default)")
        parser.add_argument("-o", "--output", metavar="DIR",
                            help="folder for the files (default: RESULTS_DIR/csv)")
        return
    parser.add_argument("results_dir", metavar="RESULTS_DIR",
                        help="a study's results folder (with results.json and arrays.npz)")
    parser.add_argument("--format", default="html,pdf", metavar="FORMATS",
                        help="comma-separated: html, pdf (default: html,pdf)")
    parser.add_argument("--pdf-timeout", type=float, default=120.0, metavar="S",
                        help="seconds allowed to the PDF engine (default 120)")
    mode = parser.add_mutually_exclusive_group()
    mode.add_argument("--interactive", dest="interactive", action="store_true", default=None,
                      help="HTML with interactive 3D robots, surfaces, maps and plots, embedded "
                           "(one offline file; the default unless the study says [report] "
                           "interactive = false)")
    mode.add_argument("--static", dest="interactive", action="store_false",
                      help="HTML with static images only (smaller)")


def run(args) -> int:
    if args.command == "export":
        return _export(args)
    d = Path(args.results_dir)
    if not (d / "results.json").is_file():
        raise InputError("no results.json here (expected a study results folder)",
                         source=str(d))
    formats = [f.strip() for f in args.format.split(",") if f.strip()]
    from workbench.reporting import render_report
    from workbench.studies.results import StudyResult

    res = StudyResult.load(d)
    if args.interactive is None:       # what the study asked for (interactive by default)
        args.interactive = (res.study.get("report") or {}).get("interactive", True) is not False
    paths = render_report(res, formats=formats, pdf_timeout=args.pdf_timeout,
                          interactive=args.interactive)
    for m in paths.messages:
        print(m, file=sys.stderr)
    for fmt_, p in paths.items():
        kind = ""
        if fmt_ == "html":
            from workbench.reporting.report import LAST_DRAW
            n = LAST_DRAW["processes"]
            kind = (f" ({'interactive' if args.interactive else 'static'}; figures drawn in "
                    f"{n} process{'es' if n != 1 else ''}, {LAST_DRAW['seconds']:.1f} s)")
        print(f"{p}: {_size(p.stat().st_size)}{kind}", file=sys.stderr)
    for fmt_, p in paths.items():
        if fmt_ != "pdf" and "pdf" in paths:
            print(p)
    print(paths["pdf"] if "pdf" in paths else paths["html"])
    return 0


def _export(args) -> int:
    from workbench.reporting.export import FORMATS, export_csv
    from workbench.studies.results import StudyResult

    if args.format not in FORMATS:
        raise InputError(f"unknown export format {args.format!r} (expected csv)", "--format")
    files = export_csv(StudyResult.load(args.results_dir), args.output)
    print(f"workbench export: {len(files) - 1} arrays", file=sys.stderr)
    print(files[-1])
    return 0


def _size(n: int) -> str:
    """``n`` bytes for people: ``1.6 MB``, ``830 kB``."""
    if n >= 1e6:
        return f"{n / 1e6:.1f} MB"
    if n >= 1e3:
        return f"{n / 1e3:.0f} kB"
    return f"{n} B"
