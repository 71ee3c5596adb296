"""Shared figure plumbing for the report: deterministic SVG/PNG output, robot colours.

Every report figure goes through :func:`figure_svg`, which fixes the SVG hash salt, drops the
date metadata and prefixes element ids so that several inline SVGs can share one HTML page.
The same figure therefore gives the same bytes on every run (the report is byte-identical when
re-rendered from saved results).
"""

from __future__ import annotations

import base64
import io
import re

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402


RC = {
    "svg.hashsalt": "workbench-report",
    "svg.fonttype": "none",          # text stays text: searchable in the PDF, small files
    "font.family": "DejaVu Sans",
    "font.size": 9.0,
    "axes.titlesize": 9.5,
    "axes.labelsize": 9.0,
    "legend.fontsize": 8.0,
    "xtick.labelsize": 8.0,
    "ytick.labelsize": 8.0,
    "axes.grid": True,
    "grid.alpha": 0.35,
    "grid.linewidth": 0.5,
    "lines.linewidth": 1.4,
    "figure.dpi": 100,
    "savefig.bbox": None,            # figure_layout places everything inside the figure
    "path.simplify": True,
}


def new_figure(width_in: float = 7.0, height_in: float = 3.0, **kw):
    """A figure with the report's style (use inside :func:`style`)."""
    return plt.figure(figsize=(width_in, height_in), **kw)


class style:
    """Context manager applying :data:`RC` (matplotlib rc_context)."""

    def __enter__(self):
        self._ctx = matplotlib.rc_context(RC)
        self._ctx.__enter__()
        return self

    def __exit__(self, *exc):
        return self._ctx.__exit__(*exc)


_ID_RE = re.compile(r'\bid="([^"]+)"')


def figure_svg(fig, prefix: str) -> str:
    """Deterministic inline SVG of a figure (closed afterwards).

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    prefix : str
        Unique per figure in the page; every ``id`` and reference is prefixed with it.

    Returns
    -------
    str
        ``<svg ...>...</svg>`` without the XML prolog, ids namespaced.
    """
    buf = io.StringIO()
    with matplotlib.rc_context({"svg.hashsalt": RC["svg.hashsalt"], "svg.fonttype": "none"}):
        fig.savefig(buf, format="svg", metadata={"Date": None, "Creator": None})
    plt.close(fig)
    svg = buf.getvalue()
    svg = svg[svg.index("<svg"):]
    ids = set(_ID_RE.findall(svg))
    if ids:
        svg = _ID_RE.sub(lambda m: f'id="{prefix}-{m.group(1)}"', svg)
        svg = re.sub(r'(url\(#|href="#)([^")]+)',
                     lambda m: m.group(1) + (f"{prefix}-{m.group(2)}" if m.group(2) in ids
                                             else m.group(2)), svg)
    # responsive: let CSS set the width, keep the aspect ratio
    svg = re.sub(r'<svg([^>]*?) width="([\d.]+)pt" height="([\d.]+)pt"',
                 r'<svg\1 class="fig" width="\2pt" height="\3pt"', svg, count=1)
    return svg


def image_png_base64(img) -> str:
    """PNG data URI of an image array (H, W, 3|4), uint8 or float in [0, 1]."""
    import numpy as np

    a = np.asarray(img)
    if a.dtype != np.uint8:
        a = np.clip(a, 0.0, 1.0)
    buf = io.BytesIO()
    plt.imsave(buf, a, format="png", metadata={"Software": None})
    return "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode("ascii")
