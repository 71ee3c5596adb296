"""A fixed layout for the report's figures, computed from estimated text sizes.

matplotlib's constrained layout measures every tick label, title and axis label by laying the
text out, then the figure is drawn a second time: on the report's figures that was about 40 %
of their drawing time. The report's figures are all of one shape (a grid of panels, maybe a
suptitle, a colour bar on the right, a legend below), so their margins can be computed from
the texts themselves: the tick labels the axes will draw (their locator and formatter, without
drawing), the titles and axis labels, and the advance widths of DejaVu Sans (the report's font),
which :func:`text_width` sums per character. :func:`apply` sets the grid's margins and gaps in
inches and places the colour bar and the legend; nothing is measured by drawing.

Use::

    fig = Figure(figsize=(w, h))            # no layout engine
    axs = fig.subplots(...)
    ... plot ...
    colorbar_right(fig, mappable, label)   # optional
    legend_below(fig, handles, ncol)       # optional
    apply(fig)                              # before saving
"""

from __future__ import annotations

import numpy as np

#: advance widths of DejaVu Sans in em (its hmtx table / 2048 units); other characters 0.62
_WIDTHS = {**{d: 0.636 for d in "0123456789"}, ".": 0.318, ",": 0.318, " ": 0.318,
           "-": 0.361, "\u2212": 0.838, "+": 0.838, "(": 0.390, ")": 0.390, "/": 0.337,
           ":": 0.337, "=": 0.838, "i": 0.278, "l": 0.278, "j": 0.278, "t": 0.392, "f": 0.352,
           "r": 0.411, "I": 0.295, "m": 0.974, "w": 0.818, "M": 0.863, "W": 0.989,
           "\u03bb": 0.592, "\u03ba": 0.579, "\u03c8": 0.708, "\u0394": 0.684}
PT = 1.0 / 72.0                      # inch per point
PAD = 4.0 * PT                        # pad between an axes' parts (tick labels, labels)
EDGE = 5.0 * PT                       # figure edge


def text_width(s: str, size_pt: float) -> float:
    """Estimated width (in) of a one-line text in DejaVu Sans at ``size_pt``."""
    s = s.replace("$", "")
    return sum(_WIDTHS.get(ch, 0.62) for ch in s) * size_pt * PT


def _lines(s: str) -> int:
    return s.count("\n") + 1 if s else 0


def _tick_labels(axis) -> list[str]:
    """The major tick labels ``axis`` will draw (within its view), from its locator and
    formatter, without drawing."""
    lo, hi = sorted(axis.get_view_interval())
    locs = [v for v in axis.get_majorticklocs() if lo - 1e-9 * (hi - lo) <= v <= hi + 1e-9 * (hi - lo)]
    fmt = axis.get_major_formatter()
    fmt.set_locs(locs)
    return [fmt(v, i) for i, v in enumerate(locs)]


def _size(text) -> float:
    return float(text.get_fontsize())


def _labels_on(axis, side: str) -> bool:
    kw = axis.get_tick_params(which="major")
    return bool(kw.get(f"label{side}", side in ("left", "bottom"))) and axis.get_visible()


def _needs(ax) -> dict:
    """Space (in) each side of an axes needs outside its box: tick labels, labels, title."""
    out = {"left": PAD, "bottom": PAD, "top": PAD, "right": PAD}
    ytl = _tick_labels(ax.yaxis) if _labels_on(ax.yaxis, "left") else []
    if ytl:
        fs = float(ax.yaxis.get_major_ticks()[0].label1.get_fontsize())
        out["left"] += max(text_width(t, fs) for t in ytl) + 3.5 * PT + PAD
    if ax.get_ylabel():
        out["left"] += _lines(ax.get_ylabel()) * 1.25 * _size(ax.yaxis.label) * PT + PAD
    if _labels_on(ax.xaxis, "bottom") and _tick_labels(ax.xaxis):
        fs = float(ax.xaxis.get_major_ticks()[0].label1.get_fontsize())
        out["bottom"] += 1.2 * fs * PT + 3.5 * PT + PAD
        off = ax.xaxis.get_major_formatter().get_offset()
        if off:
            out["bottom"] += 1.2 * fs * PT
    if ax.get_xlabel():
        out["bottom"] += _lines(ax.get_xlabel()) * 1.25 * _size(ax.xaxis.label) * PT + PAD
    title = ax.title.get_text() or ax._left_title.get_text() or ax._right_title.get_text()
    if title:
        out["top"] += _lines(title) * 1.3 * _size(ax.title) * PT + 6.0 * PT
    if ax.yaxis.get_major_formatter().get_offset():
        out["top"] += 1.3 * 8.0 * PT
    return out


def colorbar_right(fig, mappable, label: str = "", width_in: float = 0.14):
    """A colour bar on the right of the grid, placed by :func:`apply`; returns the Colorbar."""
    cax = fig.add_axes((0.9, 0.1, 0.02, 0.8))
    cb = fig.colorbar(mappable, cax=cax)
    if label:
        cb.set_label(label)
    fig._wb_colorbar = (cax, cb, width_in)
    return cb


def legend_below(fig, handles, ncol: int, fontsize: float = 8.0):
    """A legend centred below the grid, in ``ncol`` columns, placed by :func:`apply`."""
    leg = fig.legend(handles=handles, loc="lower center", ncol=ncol, frameon=False,
                     fontsize=fontsize, bbox_to_anchor=(0.5, 0.0),
                     bbox_transform=fig.transFigure, borderaxespad=0.3)
    rows = int(np.ceil(len(handles) / max(ncol, 1)))
    fig._wb_legend = (leg, rows * 1.45 * fontsize * PT + 8.0 * PT)
    return leg


def apply(fig) -> None:
    """Set the margins and gaps of the figure's panel grid from their texts; place the colour
    bar and the legend. Panels are the axes with a subplot spec (one grid per figure)."""
    panels = [ax for ax in fig.axes if ax.get_subplotspec() is not None
              and getattr(ax, "name", "") != "3d" and ax.get_visible()]
    cbar = getattr(fig, "_wb_colorbar", None)
    if cbar is not None:
        panels = [ax for ax in panels if ax is not cbar[0]]
    W, H = fig.get_size_inches()
    if not panels:
        return
    gs = panels[0].get_subplotspec().get_gridspec()
    nrows, ncols = gs.get_geometry()
    left = np.full(ncols, PAD)
    right = np.full(ncols, PAD)
    top = np.full(nrows, PAD)
    bottom = np.full(nrows, PAD)
    for ax in panels:
        ss = ax.get_subplotspec()
        need = _needs(ax)
        r0, r1 = ss.rowspan.start, ss.rowspan.stop - 1
        c0, c1 = ss.colspan.start, ss.colspan.stop - 1
        left[c0] = max(left[c0], need["left"])
        right[c1] = max(right[c1], need["right"])
        top[r0] = max(top[r0], need["top"])
        bottom[r1] = max(bottom[r1], need["bottom"])
    m_left = left[0] + EDGE
    m_right = right[-1] + EDGE
    m_top = top[0] + EDGE
    m_bottom = bottom[-1] + EDGE
    sup = getattr(fig, "_suptitle", None)
    if sup is not None and sup.get_text():
        sup_h = _lines(sup.get_text()) * 1.3 * _size(sup) * PT + 4.0 * PT
        m_top += sup_h
        sup.set_y(1.0 - (EDGE + 0.5 * sup_h) / H)
        sup.set_va("center")
    if cbar is not None:
        cax, cb, width = cbar
        labels = _tick_labels(cax.yaxis)
        fs = float(cax.yaxis.get_major_ticks()[0].label1.get_fontsize()) if labels else 8.0
        tick_w = max((text_width(t, fs) for t in labels), default=0.0)
        lab = cax.get_ylabel()
        cb_need = 0.18 + width + 3.5 * PT + PAD + tick_w + \
            (1.25 * _size(cax.yaxis.label) * PT + PAD if lab else 0.0)
        m_right += cb_need
    leg = getattr(fig, "_wb_legend", None)
    if leg is not None:
        m_bottom += leg[1]
    wspace_in = float(np.max(right[:-1] + left[1:])) if ncols > 1 else 0.0
    hspace_in = float(np.max(bottom[:-1] + top[1:])) if nrows > 1 else 0.0
    aw = (W - m_left - m_right - wspace_in * (ncols - 1)) / ncols
    ah = (H - m_top - m_bottom - hspace_in * (nrows - 1)) / nrows
    aw, ah = max(aw, 0.2), max(ah, 0.2)
    gs.update(left=m_left / W, right=1.0 - m_right / W, bottom=m_bottom / H, top=1.0 - m_top / H,
              wspace=wspace_in / aw, hspace=hspace_in / ah)
    for ax in panels:
        ax.set_position(ax.get_subplotspec().get_position(fig))
    if cbar is not None:
        cax, cb, width = cbar
        grid_h = H - m_top - m_bottom
        h = 0.8 * grid_h
        x = W - m_right + 0.18
        y = m_bottom + 0.5 * (grid_h - h)
        cax.set_position((x / W, y / H, width / W, h / H))
    if leg is not None:
        leg[0].set_bbox_to_anchor((0.5, EDGE / H * 0.5), transform=fig.transFigure)
