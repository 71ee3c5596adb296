"""``workbench report RESULTS_DIR [--format html,pdf] [--interactive|--static]``: re-render a
saved study's report.

Reads only results.json and arrays.npz (nothing is recomputed); the HTML is interactive by
default (plotly figures embedded, still one offline file; ``--static``: images only), the PDF
always prints the static figures. The size of each file written goes to stderr; the last line
on stdout is the path of the report (the PDF when it was written, else the HTML).
"""

from __future__ import annotations

import sys
from pathlib import Path

from workbench.errors import InputError


def add_arguments(parser, name: str) -> None:
    parser.add_argument("results_dir", metavar="RESULTS_DIR",
                        help="a study's results folder (with results.json and arrays.npz)")
    parser.add_argument("--format", default="html,pdf", metavar="FORMATS",
                        help="comma-separated: html, pdf (default: html,pdf)")
    parser.add_argument("--pdf-timeout", type=float, default=120.0, metavar="S",
                        help="seconds allowed to the PDF engine (default 120)")
    mode = parser.add_mutually_exclusive_group()
    mode.add_argument("--interactive", dest="interactive", action="store_true", default=True,
                      help="HTML with interactive 3D robots, surfaces, maps and plots, embedded "
                           "(one offline file; the default)")
    mode.add_argument("--static", dest="interactive", action="store_false",
                      help="HTML with static images only (smaller)")


def run(args) -> int:
    d = Path(args.results_dir)
    if not (d / "results.json").is_file():
        raise InputError("no results.json here (expected a study results folder)",
                         source=str(d))
    formats = [f.strip() for f in args.format.split(",") if f.strip()]
    from workbench.reporting import render_report

    paths = render_report(d, formats=formats, pdf_timeout=args.pdf_timeout,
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


def _size(n: int) -> str:
    """``n`` bytes for people: ``1.6 MB``, ``830 kB``."""
    if n >= 1e6:
        return f"{n / 1e6:.1f} MB"
    if n >= 1e3:
        return f"{n / 1e3:.0f} kB"
    return f"{n} B"
