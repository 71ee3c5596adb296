"""A small SVG plotting layer for the report's figures: panels of lines, dots, heat maps and
contour lines, with ticks, labels, legends and a colour bar, written straight to SVG text.

Why not matplotlib: the report's figures are a handful of fixed shapes, and drawing them through
matplotlib's artists (a tick is five artists, every text is laid out twice) cost about 3 s of
CPU per report for some 20 figures, most of it in the tick and text machinery. Here a figure is
a list of plain records; :meth:`Figure.svg` lays it out once from estimated text widths
(:func:`text_width`, DejaVu Sans advance widths: the text stays text and the browser sets
it) and writes the elements. The output is deterministic (the same figure gives the
same bytes), every user string is XML-escaped and element ids carry the figure's prefix, so that
many figures can share one HTML page.

What is drawn the way matplotlib draws it, so that the figures read the same:

* ticks: matplotlib's ``AutoLocator`` rule (the smallest step of 1, 2, 2.5, 5, 10 x 10^k at or
  above the range over the number of bins the axis length allows, at most 9), labels with the
  step's decimals and a ``x10^k`` multiplier outside 1e-4 <= |value| < 1e6;
* 5 % margins around lines and dots, none around images; ``aspect="equal"`` shrinks the box;
* dashes scale with the line width (``--`` 3.7/1.6, ``:`` 1/1.65);
* heat maps: the colour tables of :mod:`colormaps` indexed as matplotlib indexes them
  (``int(256 x)`` clipped), NaN transparent, embedded as PNG (nearest neighbour, upsampled);
* the legend's ``loc="best"``: the candidate place covering the fewest data points.

Coordinates are in points (1/72 in) from the top left corner.
"""

from __future__ import annotations

import base64
import html
import io
import math
from pathlib import Path

import numpy as np

FONT = "DejaVu Sans, Arial, sans-serif"
_DASHES = {"-": None, "--": (3.7, 1.6), ":": (1.0, 1.65), "-.": (6.4, 1.6, 1.0, 1.6)}
_NAMED = {"k": "#000000", "black": "#000000", "white": "#ffffff", "w": "#ffffff",
          "grey": "#808080", "gray": "#808080", "none": "none"}
_STEPS = (1.0, 2.0, 2.5, 5.0, 10.0)
TICK = 3.5          # tick length, pt
PAD = 3.5           # tick to label, pt
GAP = 4.0           # between an axes' parts, pt
EDGE = 5.0          # figure edge, pt


def colour(c) -> str:
    """``#rrggbb`` of a colour: ``#rgb``/``#rrggbb``, a grey level ``"0.55"``, a few names, or
    an RGB tuple in [0, 1]."""
    if isinstance(c, (tuple, list, np.ndarray)):
        r, g, b = (int(round(255 * float(min(max(v, 0.0), 1.0)))) for v in list(c)[:3])
        return f"#{r:02x}{g:02x}{b:02x}"
    s = str(c).strip().lower()
    if s in _NAMED:
        return _NAMED[s]
    if s.startswith("#") and len(s) in (4, 7):
        return s if len(s) == 7 else "#" + "".join(ch * 2 for ch in s[1:])
    try:
        v = float(s)
    except ValueError:
        raise ValueError(f"unknown colour {c!r}") from None
    return colour((v, v, v))


def rgb(c) -> np.ndarray:
    """A colour as floats in [0, 1], shape (3,)."""
    h = colour(c)
    return np.array([int(h[i:i + 2], 16) for i in (1, 3, 5)], dtype=float) / 255.0


def _esc(s) -> str:
    return html.escape(str(s), quote=True)


def _num(v: float) -> str:
    s = f"{v:.2f}".rstrip("0").rstrip(".")
    return "0" if s in ("-0", "") else s


#: advance widths of DejaVu Sans in em (its hmtx table / 2048 units); other characters 0.62
_WIDTHS = {**{d: 0.636 for d in "0123456789"}, ".": 0.318, ",": 0.318, " ": 0.318,
           "-": 0.361, "\u2212": 0.838, "+": 0.838, "(": 0.390, ")": 0.390, "/": 0.337,
           ":": 0.337, "=": 0.838, "i": 0.278, "l": 0.278, "j": 0.278, "t": 0.392, "f": 0.352,
           "r": 0.411, "I": 0.295, "m": 0.974, "w": 0.818, "M": 0.863, "W": 0.989,
           "\u03bb": 0.592, "\u03ba": 0.579, "\u03c8": 0.708, "\u0394": 0.684}


def text_width(s: str, size_pt: float) -> float:
    """Estimated width (in) of a one-line text in DejaVu Sans at ``size_pt``."""
    return sum(_WIDTHS.get(ch, 0.62) for ch in str(s)) * size_pt / 72.0


# --- ticks -----------------------------------------------------------------------------------
def ticks(lo: float, hi: float, nbins: int) -> np.ndarray:
    """Tick values within [lo, hi] by matplotlib's ``MaxNLocator(nbins, steps=[1, 2, 2.5, 5,
    10])`` (its ``_raw_ticks``: the smallest step at or above the range over ``nbins``, smaller
    ones when that leaves fewer than two ticks in view; an offset for ranges far from zero)."""
    if not (np.isfinite(lo) and np.isfinite(hi)) or hi <= lo:
        return np.array([lo]) if np.isfinite(lo) else np.zeros(0)
    nbins = int(min(max(nbins, 1), 9))
    dv = hi - lo
    mean = 0.5 * (hi + lo)
    offset = 0.0 if abs(mean) / dv < 100 else math.copysign(
        10.0 ** (math.log10(abs(mean)) // 1), mean)
    scale = 10.0 ** (math.log10(dv / nbins) // 1)
    base = np.array(_STEPS)
    steps = np.concatenate([0.1 * base[:-1], base, [10 * base[1]]]) * scale
    _lo, _hi = lo - offset, hi - offset
    raw = (_hi - _lo) / nbins
    large = np.nonzero(steps >= raw)[0]
    istep = int(large[0]) if len(large) else len(steps) - 1
    tol = 1e-10
    out = np.zeros(0)
    for step in steps[:istep + 1][::-1]:
        if offset > 0:
            tol = max(1e-10, 10 ** (math.log10(abs(offset / step)) - 12))
        best = (_lo // step) * step
        d, m = divmod(_lo - best, step)
        low = d + 1 if abs(m / step - 1) < tol else d
        d, m = divmod(_hi - best, step)
        high = d if abs(m / step) < tol else d + 1
        out = np.arange(low, high + 1) * step + best
        if np.count_nonzero((out <= _hi) & (out >= _lo)) >= 2:
            break
    out = out + offset
    span = 1e-10 * dv
    out = out[(out >= lo - span) & (out <= hi + span)]
    return np.where(np.abs(out) < 1e-12 * dv, 0.0, out)


def tick_labels(values: np.ndarray) -> tuple[list[str], str]:
    """Labels of tick values and the axis multiplier text (``""`` or ``"×10^k"``)."""
    if len(values) == 0:
        return [], ""
    big = float(np.max(np.abs(values)))
    exp = 0
    if big > 0 and (big < 1e-4 or big >= 1e6):
        exp = int(math.floor(math.log10(big)))
    v = values / 10.0 ** exp
    step = float(np.min(np.diff(v))) if len(v) > 1 else abs(float(v[0])) or 1.0
    dec = max(0, -int(math.floor(math.log10(step) + 1e-9)))
    if len(v) > 1 and abs(round(step / 10.0 ** -dec, 6) % 1.0) > 1e-6:
        dec += 1                                   # 2.5-type steps
    labels = [f"{x:.{dec}f}".replace("-", "\u2212") for x in v]
    labels = [s[1:] if s[0] == "\u2212" and s.strip("\u22120.") == "" else s for s in labels]
    return labels, (f"\u00d710{_sup(exp)}" if exp else "")


def _sup(n: int) -> str:
    return str(n).translate(str.maketrans("-0123456789", "\u207b\u2070\u00b9\u00b2\u00b3"
                                                        "\u2074\u2075\u2076\u2077\u2078\u2079"))


# --- PNG -------------------------------------------------------------------------------------
#: zlib level of the embedded PNG images: the paper study report's 36 images in 74 ms of CPU,
#: as the former hand-written encoder (77 ms, medians of 15), 13 % larger; level 6 takes about
#: 1.7 times as long.
PNG_COMPRESS_LEVEL = 4


def png_bytes(img: np.ndarray) -> bytes:
    """PNG of an image (H, W, 3|4) uint8 (row 0 at the top), encoded by Pillow."""
    from PIL import Image

    a = np.ascontiguousarray(img, dtype=np.uint8)
    if a.ndim != 3 or a.shape[2] not in (3, 4) or a.shape[0] < 1 or a.shape[1] < 1:
        raise ValueError(f"image of shape {a.shape}: expected (H, W, 3 or 4)")
    buf = io.BytesIO()
    Image.fromarray(a).save(buf, format="PNG", compress_level=PNG_COMPRESS_LEVEL)
    return buf.getvalue()


def png_data_uri(img: np.ndarray) -> str:
    return "data:image/png;base64," + base64.b64encode(png_bytes(img)).decode("ascii")


def colour_map(values, vmin: float, vmax: float, cmap: str, alpha: float = 1.0) -> np.ndarray:
    """RGBA uint8 of values through a colour table (NaN: transparent), shape values.shape + (4,)."""
    from workbench.reporting.colormaps import TABLES

    table = TABLES[cmap]
    v = np.asarray(values, dtype=float)
    bad = ~np.isfinite(v)
    span = vmax - vmin if vmax > vmin else 1.0
    with np.errstate(invalid="ignore"):
        x = (np.where(bad, vmin, v) - vmin) / span
    idx = np.clip(np.floor(x * 256.0), 0, 255).astype(np.intp)
    out = np.empty(v.shape + (4,), np.uint8)
    out[..., :3] = table[idx]
    out[..., 3] = np.where(bad, 0, int(round(255 * alpha)))
    out[bad, :3] = 0
    return out


# --- figure ----------------------------------------------------------------------------------
class Axes:
    """One panel: data in its own coordinates, drawn inside its box."""

    def __init__(self, fig, row, col):
        self.fig, self.row, self.col = fig, row, col
        self.items: list[tuple] = []
        self.title = ("", None, 9.5)
        self.xlabel = self.ylabel = ""
        self.xlim = self.ylim = None
        self.equal = False
        self.visible = True
        self.grid = True
        self.spines = "all"
        self.show_xticklabels = True
        self.legend_spec = None
        self.fontsize = 8.0
        self.label_size = 9.0

    # --- content ----------------------------------------------------------------------------
    def plot(self, x, y, color="k", lw=1.4, ls="-", alpha=1.0, label=None):
        x, y = np.asarray(x, float).ravel(), np.asarray(y, float).ravel()
        self.items.append(("line", x, y, colour(color), float(lw), ls, float(alpha), label))

    def scatter(self, x, y, color="k", size=2.0, label=None, marker="o"):
        """Markers of width ``size`` pt: ``"o"`` round dots, ``"ring"`` circles, ``"x"``
        crosses, ``"*"`` five-pointed stars."""
        if marker not in _MARKERS:
            raise ValueError(f"unknown marker {marker!r} (expected one of {', '.join(_MARKERS)})")
        x, y = np.asarray(x, float).ravel(), np.asarray(y, float).ravel()
        self.items.append(("dots", x, y, colour(color), float(size), label, marker))

    def image(self, rgba: np.ndarray, extent):
        """An RGBA uint8 image (rows from bottom to top: row 0 at ``extent[2]``) on
        ``extent = (x0, x1, y0, y1)``."""
        self.items.append(("image", np.asarray(rgba, np.uint8), tuple(map(float, extent))))

    def heat(self, U, V, C, vmin, vmax, cmap="viridis", under=None, under_alpha=0.35):
        """Cell-centred heat map of ``C`` (len(V), len(U)) on the uniform grid U x V; where
        ``C`` is NaN, ``under`` (same shape) at ``under_alpha`` when given (one image: the
        same as drawing ``under`` faded, then ``C`` over it)."""
        U, V = np.asarray(U, float), np.asarray(V, float)
        steps = (np.diff(U), np.diff(V))
        if len(U) < 2 or len(V) < 2 or not all(np.allclose(d, d[0]) for d in steps):
            raise ValueError("a heat map needs a uniform grid of at least 2 x 2 points")
        du, dv = steps[0][0], steps[1][0]
        img = colour_map(C, vmin, vmax, cmap)
        if under is not None:
            below = colour_map(under, vmin, vmax, cmap, under_alpha)
            img = np.where(img[..., 3:4] > 0, img, below)
        self.image(img, (U[0] - du / 2, U[-1] + du / 2, V[0] - dv / 2, V[-1] + dv / 2))

    def contour(self, U, V, F, level=0.5, color="k", lw=1.0, ls="-"):
        """The ``level`` lines of ``F`` (len(V), len(U)) on the grid U x V (contourpy)."""
        import contourpy

        gen = contourpy.contour_generator(np.asarray(U, float), np.asarray(V, float),
                                          np.asarray(F, float), line_type="Separate")
        for seg in gen.lines(level):
            if len(seg) > 1:
                self.items.append(("line", seg[:, 0].copy(), seg[:, 1].copy(), colour(color),
                                   float(lw), ls, 1.0, None))

    def rect(self, x, y, w, h, color="k", lw=1.0):
        xs = np.array([x, x + w, x + w, x, x])
        ys = np.array([y, y, y + h, y + h, y])
        self.items.append(("line", xs, ys, colour(color), float(lw), "-", 1.0, None))

    def set_title(self, text, color=None, size=9.5):
        self.title = (str(text), colour(color) if color is not None else None, size)

    def set_xlabel(self, text):
        self.xlabel = str(text)

    def set_ylabel(self, text):
        self.ylabel = str(text)

    def set_xlim(self, lo, hi):
        self.xlim = (float(lo), float(hi))

    def set_ylim(self, lo, hi):
        self.ylim = (float(lo), float(hi))

    def set_aspect_equal(self):
        self.equal = True

    def legend(self, loc="best", fontsize=8.0):
        self.legend_spec = (loc, float(fontsize))

    def handles(self) -> list[dict]:
        out = []
        for it in self.items:
            if it[0] == "line" and it[7]:
                out.append({"kind": "line", "color": it[3], "lw": it[4], "ls": it[5],
                            "alpha": it[6], "label": it[7]})
            elif it[0] == "dots" and it[5]:
                out.append({"kind": "dot", "color": it[3], "label": it[5], "marker": it[6],
                            "size": it[4]})
        return out

    # --- limits -----------------------------------------------------------------------------
    def _data_limits(self, which):
        """Limits of axis ``which`` (0: x, 1: y) from the content, as matplotlib sets them: 5 %
        margins around lines and dots, none past an image's edge (images are "sticky")."""
        lo, hi, ilo, ihi = math.inf, -math.inf, math.inf, -math.inf
        for it in self.items:
            if it[0] == "image":
                e = it[2][0:2] if which == 0 else it[2][2:4]
                ilo, ihi = min(ilo, *e), max(ihi, *e)
            else:
                v = it[1] if which == 0 else it[2]
                v = v[np.isfinite(v)]
                if len(v):
                    lo, hi = min(lo, float(v.min())), max(hi, float(v.max()))
        if lo > hi:                                    # images only, or nothing
            return (ilo, ihi) if ilo < ihi else (0.0, 1.0)
        lo, hi = min(lo, ilo), max(hi, ihi)
        d = 0.05 * (hi - lo) if hi > lo else (0.05 * abs(lo) or 0.05)
        return (lo if lo == ilo else lo - d), (hi if hi == ihi else hi + d)

    def limits(self):
        return (self.xlim or self._data_limits(0)), (self.ylim or self._data_limits(1))


class Figure:
    """A figure of ``width`` x ``height`` inches with one grid of panels.

    Use::

        fig = Figure(6.4, 3.6)
        ax, = fig.grid(1, 1)[0]
        ax.plot(t, y, color="#0072B2", label="...")
        ax.set_xlabel("time (s)")
        ax.legend()
        svg = fig.svg("fig-id")
    """

    def __init__(self, width_in: float, height_in: float):
        self.W, self.H = 72.0 * float(width_in), 72.0 * float(height_in)
        self.axes: list[list[Axes]] = []
        self.height_ratios = self.width_ratios = None
        self.sharex = False
        self.sup = None
        self.cbar = None
        self.below = None
        self.overlays: list = []           # callable(grid box) -> SVG text

    def grid(self, nrows=1, ncols=1, height_ratios=None, width_ratios=None, sharex=False,
             spines="all", grid=True):
        self.axes = [[Axes(self, r, c) for c in range(ncols)] for r in range(nrows)]
        for row in self.axes:
            for ax in row:
                ax.spines, ax.grid = spines, grid
        self.height_ratios = list(height_ratios) if height_ratios else [1.0] * nrows
        self.width_ratios = list(width_ratios) if width_ratios else [1.0] * ncols
        self.sharex = sharex
        if sharex:
            for row in self.axes[:-1]:
                for ax in row:
                    ax.show_xticklabels = False
        return self.axes

    def suptitle(self, text, color=None, size=9.5):
        self.sup = (str(text), colour(color) if color is not None else "#000000", float(size))

    def colorbar(self, vmin, vmax, cmap, label=""):
        self.cbar = (float(vmin), float(vmax), cmap, str(label))

    def legend_below(self, handles, ncol=1, fontsize=8.0):
        """``handles``: dicts ``{"kind": "line"|"dot"|"patch", "color", "lw", "ls", "label"}``."""
        self.below = (list(handles), max(int(ncol), 1), float(fontsize))

    # --- layout -----------------------------------------------------------------------------
    def _panels(self):
        return [ax for row in self.axes for ax in row if ax.visible]

    def _ticks(self, ax, box):
        (x0, x1), (y0, y1) = ax.limits()
        w, h = box[2], box[3]
        tx = ticks(min(x0, x1), max(x0, x1), math.floor(w / (ax.fontsize * 3)))
        ty = ticks(min(y0, y1), max(y0, y1), math.floor(h / (ax.fontsize * 2)))
        return (x0, x1, tx) + tick_labels(tx), (y0, y1, ty) + tick_labels(ty)

    def _needs(self, ax, xt, yt):
        fs = ax.fontsize
        left = GAP + (max((text_width(s, fs) * 72 for s in yt[3]), default=0)
                      + TICK + PAD if yt[3] else 0)
        if ax.ylabel:
            left += 1.25 * ax.label_size + GAP
        bottom = GAP
        if ax.show_xticklabels and xt[3]:
            bottom += 1.2 * fs + TICK + PAD
        if ax.xlabel and (ax.show_xticklabels or not self.sharex):
            bottom += 1.25 * ax.label_size + GAP
        top = GAP
        if ax.title[0]:
            top += ax.title[0].count("\n") * 1.3 * ax.title[2] + 1.3 * ax.title[2] + 4.0
        if yt[4] or xt[4]:
            top += 1.3 * fs
        right = GAP + (text_width(xt[3][-1], fs) * 36 if xt[3] else 0)
        return left, bottom, top, right

    def _layout(self):
        nr, nc = len(self.axes), len(self.axes[0]) if self.axes else 0
        m_top, m_bottom, m_right = EDGE, EDGE, EDGE
        if self.sup:
            m_top += 1.3 * self.sup[2] * (self.sup[0].count("\n") + 1) + 4.0
        if self.below:
            handles, ncol, fs = self.below
            rows = math.ceil(len(handles) / ncol)
            m_bottom += rows * 1.45 * fs + 8.0
        cb_w = 0.0
        if self.cbar:
            lab = tick_labels(ticks(self.cbar[0], self.cbar[1], 6))[0]
            cb_w = 13.0 + 10.0 + TICK + PAD + max((text_width(s, 8.0) * 72 for s in lab),
                                                  default=0) + (1.25 * 9.0 + GAP
                                                                if self.cbar[3] else 0)
            m_right += cb_w
        boxes = {}
        needs = None
        if not self._panels():       # no 2D panels: the area inside the margins (overlays)
            return {}, (EDGE, m_top, self.W - EDGE - m_right, self.H - m_top - m_bottom), cb_w
        for _ in range(2):      # margins from the tick labels of the previous pass
            left = np.full(nc, GAP)
            right = np.full(nc, GAP)
            top = np.full(nr, GAP)
            bottom = np.full(nr, GAP)
            if needs is not None:
                for ax, (l, b, t, r) in needs.items():
                    left[ax.col] = max(left[ax.col], l)
                    right[ax.col] = max(right[ax.col], r)
                    top[ax.row] = max(top[ax.row], t)
                    bottom[ax.row] = max(bottom[ax.row], b)
            gx = left[0] + EDGE
            gy = top[0] + m_top
            gw = self.W - gx - right[-1] - m_right
            gh = self.H - gy - bottom[-1] - m_bottom
            wspace = float(np.max(right[:-1] + left[1:])) if nc > 1 else 0.0
            hspace = float(np.max(bottom[:-1] + top[1:])) if nr > 1 else 0.0
            cw = np.array(self.width_ratios) / sum(self.width_ratios) * max(gw - wspace * (nc - 1), 20)
            ch = np.array(self.height_ratios) / sum(self.height_ratios) * max(gh - hspace * (nr - 1), 20)
            xs = gx + np.concatenate([[0], np.cumsum(cw[:-1] + wspace)])
            ys = gy + np.concatenate([[0], np.cumsum(ch[:-1] + hspace)])
            needs, boxes = {}, {}
            for ax in self._panels():
                box = [xs[ax.col], ys[ax.row], cw[ax.col], ch[ax.row]]
                xt, yt = self._ticks(ax, box)
                needs[ax] = self._needs(ax, xt, yt)
                boxes[ax] = (box, xt, yt)
        grid_box = (gx, gy, gw, gh)
        for ax, (box, xt, yt) in list(boxes.items()):
            if ax.equal:
                (x0, x1), (y0, y1) = ax.limits()
                sx, sy = box[2] / abs(x1 - x0), box[3] / abs(y1 - y0)
                s = min(sx, sy)
                w, h = abs(x1 - x0) * s, abs(y1 - y0) * s
                box = [box[0] + 0.5 * (box[2] - w), box[1] + 0.5 * (box[3] - h), w, h]
                xt, yt = self._ticks(ax, box)
            boxes[ax] = (box, xt, yt)
        return boxes, grid_box, cb_w

    # --- writing ----------------------------------------------------------------------------
    def svg(self, prefix: str) -> str:
        """The figure as one ``<svg>`` element (no XML prolog); ids start with ``prefix``."""
        prefix = "".join(ch if ch.isalnum() or ch in "-_" else "-" for ch in str(prefix))
        boxes, grid_box, cb_w = self._layout()
        out = [f'<svg xmlns="http://www.w3.org/2000/svg" xmlns:xlink="http://www.w3.org/1999/'
               f'xlink" class="fig" width="{_num(self.W)}pt" height="{_num(self.H)}pt" '
               f'viewBox="0 0 {_num(self.W)} {_num(self.H)}" font-family="{FONT}">',
               f'<rect width="{_num(self.W)}" height="{_num(self.H)}" fill="#ffffff"/>']
        for n, (ax, (box, xt, yt)) in enumerate(boxes.items()):
            out.append(_draw_axes(ax, box, xt, yt, f"{prefix}-c{n}"))
        for draw in self.overlays:
            out.append(draw(grid_box))
        if self.sup:
            text, col, size = self.sup
            out.append(_text(self.W / 2, EDGE + size, text, size, col, "middle"))
        if self.cbar:
            out.append(_colorbar(self, grid_box, cb_w))
        if self.below:
            out.append(_legend_below(self))
        out.append("</svg>")
        return "\n".join(out)

    def save(self, path) -> Path:
        """Write the SVG to ``path`` (atomically); returns the path."""
        from workbench.fileio import write_atomic

        p = Path(path)
        p.parent.mkdir(parents=True, exist_ok=True)
        write_atomic(p, '<?xml version="1.0" encoding="utf-8"?>\n' + self.svg(p.stem) + "\n")
        return p


def _text(x, y, s, size, col="#000000", anchor="start", rotate=None, weight=None):
    lines = str(s).split("\n")
    tr = f' transform="rotate({_num(rotate)} {_num(x)} {_num(y)})"' if rotate is not None else ""
    fw = f' font-weight="{weight}"' if weight else ""
    fill = "" if col in (None, "#000000") else f' fill="{col}"'
    if len(lines) == 1:
        return (f'<text x="{_num(x)}" y="{_num(y)}" font-size="{_num(size)}"{fill}'
                f' text-anchor="{anchor}"{fw}{tr}>{_esc(s)}</text>')
    spans = "".join(f'<tspan x="{_num(x)}" dy="{_num(0 if i == 0 else 1.2 * size)}">'
                    f'{_esc(line)}</tspan>' for i, line in enumerate(lines))
    return (f'<text y="{_num(y)}" font-size="{_num(size)}"{fill} text-anchor="{anchor}"'
            f'{fw}{tr}>{spans}</text>')


def _dash(ls, lw) -> str:
    if isinstance(ls, tuple):
        pattern = ls[1]
    else:
        pattern = _DASHES.get(ls)
    if not pattern:
        return ""
    return ' stroke-dasharray="' + ",".join(_num(p * lw) for p in pattern) + '"'


def simplify(x, y, tol: float = 0.1) -> np.ndarray:
    """Indices of the vertices of a polyline kept by Ramer-Douglas-Peucker with tolerance
    ``tol`` (the same units as x, y): every dropped vertex lies within ``tol`` of the kept
    line (matplotlib simplifies its paths to about 0.1 pt the same way)."""
    n = len(x)
    if n <= 2:
        return np.arange(n)
    keep = np.zeros(n, bool)
    keep[0] = keep[-1] = True
    stack = [(0, n - 1)]
    while stack:
        i, j = stack.pop()
        if j <= i + 1:
            continue
        dx, dy = x[j] - x[i], y[j] - y[i]
        L = math.hypot(dx, dy)
        xs, ys = x[i + 1:j] - x[i], y[i + 1:j] - y[i]
        d = np.abs(xs * dy - ys * dx) / L if L > 0 else np.hypot(xs, ys)
        k = int(np.argmax(d))
        if d[k] > tol:
            m = i + 1 + k
            keep[m] = True
            stack.append((i, m))
            stack.append((m, j))
    return np.flatnonzero(keep)


def _polyline(px, py) -> str:
    """Path data of a polyline in pt, simplified to 0.1 pt (:func:`simplify`); NaN breaks the
    line."""
    ok = np.isfinite(px) & np.isfinite(py)
    parts = []
    edges = np.flatnonzero(np.diff(np.r_[0, ok.astype(np.int8), 0]))
    for a, b in zip(edges[::2], edges[1::2]):         # runs of finite points
        x, y = px[a:b], py[a:b]
        idx = simplify(x, y)
        pts = [f"{_num(u)} {_num(v)}" for u, v in zip(x[idx].tolist(), y[idx].tolist())]
        parts.append("M" + "L".join(pts))
    return "".join(parts)


class _Map:
    """Data to pt within a box."""

    def __init__(self, box, xlim, ylim):
        self.x0, self.y0, self.w, self.h = box
        self.xl, self.yl = xlim, ylim

    def x(self, v):
        return self.x0 + (np.asarray(v, float) - self.xl[0]) / (self.xl[1] - self.xl[0]) * self.w

    def y(self, v):
        return self.y0 + self.h - (np.asarray(v, float) - self.yl[0]) / (self.yl[1] - self.yl[0]) * self.h


def _draw_axes(ax, box, xt, yt, clip_id) -> str:
    x0, y0, w, h = box
    m = _Map(box, (xt[0], xt[1]), (yt[0], yt[1]))
    fs = ax.fontsize
    out = [f'<clipPath id="{clip_id}"><rect x="{_num(x0)}" y="{_num(y0)}" width="{_num(w)}" '
           f'height="{_num(h)}"/></clipPath>']
    if ax.grid:
        d = "".join(f"M{_num(float(m.x(v)))} {_num(y0)}v{_num(h)}" for v in xt[2]) + \
            "".join(f"M{_num(x0)} {_num(float(m.y(v)))}h{_num(w)}" for v in yt[2])
        if d:
            out.append(f'<path d="{d}" stroke="#b0b0b0" stroke-opacity="0.35" '
                       f'stroke-width="0.5" fill="none"/>')
    body = []
    for it in ax.items:
        if it[0] == "image":
            # at its own resolution, drawn nearest-neighbour (pixelated) by the browser and in
            # the PDF it prints
            img, (e0, e1, e2, e3) = it[1], it[2]
            ix0, ix1 = float(m.x(e0)), float(m.x(e1))
            iy0, iy1 = float(m.y(e3)), float(m.y(e2))
            body.append(f'<image x="{_num(min(ix0, ix1))}" y="{_num(min(iy0, iy1))}" '
                        f'width="{_num(abs(ix1 - ix0))}" height="{_num(abs(iy1 - iy0))}" '
                        f'preserveAspectRatio="none" style="image-rendering:pixelated" '
                        f'xlink:href="{png_data_uri(img[::-1])}"/>')
        elif it[0] == "line":
            _, x, y, col, lw, ls, alpha, _lab = it
            d = _polyline(m.x(x), m.y(y))
            if d:
                op = f' stroke-opacity="{_num(alpha)}"' if alpha < 1 else ""
                body.append(f'<path d="{d}" fill="none" stroke="{col}" stroke-width="{_num(lw)}"'
                            f'{op}{_dash(ls, lw)} stroke-linejoin="round"/>')
        elif it[0] == "dots":
            _, x, y, col, size, _lab, marker = it
            px, py = m.x(x), m.y(y)
            ok = np.isfinite(px) & np.isfinite(py)
            body.append(_markers(px[ok], py[ok], col, size, marker))
    if body:
        out.append(f'<g clip-path="url(#{clip_id})">' + "".join(body) + "</g>")
    if ax.spines == "all":
        out.append(f'<rect x="{_num(x0)}" y="{_num(y0)}" width="{_num(w)}" height="{_num(h)}" '
                   f'fill="none" stroke="#000000" stroke-width="0.8"/>')
    else:
        out.append(f'<path d="M{_num(x0)} {_num(y0)}V{_num(y0 + h)}H{_num(x0 + w)}" '
                   f'fill="none" stroke="#000000" stroke-width="0.8"/>')
    # ticks and their labels
    tk = "".join(f"M{_num(float(m.x(v)))} {_num(y0 + h)}v{_num(TICK)}" for v in xt[2]) + \
        "".join(f"M{_num(x0)} {_num(float(m.y(v)))}h{_num(-TICK)}" for v in yt[2])
    if tk:
        out.append(f'<path d="{tk}" stroke="#000000" stroke-width="0.8" fill="none"/>')
    if ax.show_xticklabels:
        for v, s in zip(xt[2], xt[3]):
            out.append(_text(float(m.x(v)), y0 + h + TICK + PAD + 0.8 * fs, s, fs, anchor="middle"))
    ylab_w = max((text_width(s, fs) * 72 for s in yt[3]), default=0.0)
    for v, s in zip(yt[2], yt[3]):
        out.append(_text(x0 - TICK - PAD, float(m.y(v)) + 0.33 * fs, s, fs, anchor="end"))
    if yt[4]:
        out.append(_text(x0, y0 - 0.4 * fs, yt[4], fs))
    if xt[4] and ax.show_xticklabels:
        out.append(_text(x0 + w, y0 + h + TICK + PAD + 2.0 * fs, xt[4], fs, anchor="end"))
    if ax.xlabel and ax.show_xticklabels:
        yy = y0 + h + TICK + PAD + 1.2 * fs + GAP + 0.85 * ax.label_size
        out.append(_text(x0 + w / 2, yy, ax.xlabel, ax.label_size, anchor="middle"))
    if ax.ylabel:
        xx = x0 - TICK - PAD - ylab_w - GAP - 0.3 * ax.label_size
        out.append(_text(xx, y0 + h / 2, ax.ylabel, ax.label_size, anchor="middle", rotate=-90))
    title, tcol, tsize = ax.title
    if title:
        lift = (1.3 * fs if yt[4] else 0.0) + 4.0 + 0.3 * tsize
        n_extra = title.count("\n")
        out.append(_text(x0 + w / 2, y0 - lift - n_extra * 1.2 * tsize, title, tsize, tcol,
                         "middle"))
    if ax.legend_spec is not None:
        out.append(_legend_in(ax, box, m))
    return "\n".join(out)


_MARKERS = ("o", "ring", "x", "*")
_STAR = np.array([(math.sin(k * math.pi / 5) * (1.0 if k % 2 == 0 else 0.4),
                   -math.cos(k * math.pi / 5) * (1.0 if k % 2 == 0 else 0.4)) for k in range(10)])


def _markers(px, py, col, size, marker) -> str:
    """One path of markers of width ``size`` pt at the points (pt)."""
    if not len(px):
        return ""
    pts = list(zip(px.tolist(), py.tolist()))
    r = 0.5 * size
    if marker == "o":            # zero-length segments with round caps: one dot each
        d = "".join(f"M{_num(a)} {_num(b)}h0" for a, b in pts)
        return (f'<path d="{d}" stroke="{col}" stroke-width="{_num(size)}" '
                f'stroke-linecap="round" fill="none"/>')
    if marker == "ring":
        d = "".join(f"M{_num(a - r)} {_num(b)}a{_num(r)} {_num(r)} 0 1 0 {_num(2 * r)} 0"
                    f"a{_num(r)} {_num(r)} 0 1 0 {_num(-2 * r)} 0" for a, b in pts)
        return f'<path d="{d}" stroke="{col}" stroke-width="0.9" fill="none"/>'
    if marker == "x":
        k = r * 0.8
        d = "".join(f"M{_num(a - k)} {_num(b - k)}l{_num(2 * k)} {_num(2 * k)}"
                    f"M{_num(a - k)} {_num(b + k)}l{_num(2 * k)} {_num(-2 * k)}" for a, b in pts)
        return f'<path d="{d}" stroke="{col}" stroke-width="1.2" fill="none"/>'
    star = _STAR * r
    d = "".join("M" + "L".join(f"{_num(a + u)} {_num(b + v)}" for u, v in star.tolist()) + "Z"
                for a, b in pts)
    return f'<path d="{d}" fill="{col}" stroke="none"/>'


def _handle_svg(hd, x, y, length) -> str:
    """A legend key at (x, y) (its vertical centre), ``length`` pt long."""
    col = hd.get("color", "#000000")
    if hd["kind"] == "line":
        lw = float(hd.get("lw", 1.4))
        op = f' stroke-opacity="{_num(hd["alpha"])}"' if hd.get("alpha", 1.0) < 1 else ""
        return (f'<path d="M{_num(x)} {_num(y)}h{_num(length)}" stroke="{col}" '
                f'stroke-width="{_num(lw)}"{op}{_dash(hd.get("ls", "-"), lw)} fill="none"/>')
    if hd["kind"] == "dot":
        size = max(4.0, min(float(hd.get("size", 4.0)), 9.0))
        return _markers(np.array([x + length / 2]), np.array([y]), col, size,
                        hd.get("marker", "o"))
    return (f'<rect x="{_num(x + length * 0.2)}" y="{_num(y - 3.5)}" width="{_num(length * 0.6)}"'
            f' height="7" fill="{col}"/>')


def _legend_box(handles, fs):
    key = 2.0 * fs
    widths = [key + 0.8 * fs + text_width(h["label"], fs) * 72 for h in handles]
    return max(widths) + 0.8 * fs, len(handles) * 1.3 * fs + 0.6 * fs, key


def _legend_in(ax, box, m) -> str:
    handles = ax.handles()
    if not handles:
        return ""
    loc, fs = ax.legend_spec
    bw, bh, key = _legend_box(handles, fs)
    x0, y0, w, h = box
    pad = 0.5 * fs
    spots = {"upper right": (x0 + w - pad - bw, y0 + pad), "upper left": (x0 + pad, y0 + pad),
             "lower left": (x0 + pad, y0 + h - pad - bh),
             "lower right": (x0 + w - pad - bw, y0 + h - pad - bh),
             "right": (x0 + w - pad - bw, y0 + (h - bh) / 2),
             "center left": (x0 + pad, y0 + (h - bh) / 2),
             "center right": (x0 + w - pad - bw, y0 + (h - bh) / 2),
             "lower center": (x0 + (w - bw) / 2, y0 + h - pad - bh),
             "upper center": (x0 + (w - bw) / 2, y0 + pad),
             "center": (x0 + (w - bw) / 2, y0 + (h - bh) / 2)}
    if loc == "best":
        xs, ys = [], []
        for it in ax.items:           # dots, and lines sampled along their segments
            if it[0] not in ("line", "dots"):
                continue
            px, py = m.x(it[1]), m.y(it[2])
            if it[0] == "line" and len(px) > 1:
                t = np.linspace(0.0, len(px) - 1.0, min(4000, 8 * len(px)))
                k = np.minimum(t.astype(int), len(px) - 2)
                f = t - k
                px = px[k] * (1 - f) + px[k + 1] * f
                py = py[k] * (1 - f) + py[k + 1] * f
            xs.append(px)
            ys.append(py)
        px = np.concatenate(xs) if xs else np.zeros(0)
        py = np.concatenate(ys) if ys else np.zeros(0)
        best, bad = "upper right", None
        for name, (lx, ly) in spots.items():
            n = int(np.count_nonzero((px >= lx) & (px <= lx + bw) & (py >= ly) & (py <= ly + bh)))
            if bad is None or n < bad:
                best, bad = name, n
        loc = best
    lx, ly = spots.get(loc, spots["upper right"])
    out = [f'<rect x="{_num(lx)}" y="{_num(ly)}" width="{_num(bw)}" height="{_num(bh)}" '
           f'rx="2" fill="#ffffff" fill-opacity="0.85" stroke="#cccccc" stroke-width="0.8"/>']
    for i, hd in enumerate(handles):
        cy = ly + 0.3 * fs + (i + 0.5) * 1.3 * fs
        out.append(_handle_svg(hd, lx + 0.4 * fs, cy, key))
        out.append(_text(lx + 0.4 * fs + key + 0.8 * fs, cy + 0.33 * fs, hd["label"], fs))
    return "".join(out)


def _legend_below(fig) -> str:
    handles, ncol, fs = fig.below
    if not handles:
        return ""
    key = 2.0 * fs
    rows = math.ceil(len(handles) / ncol)
    cols = [handles[c * rows:(c + 1) * rows] for c in range(ncol)]
    widths = [max((key + 0.8 * fs + text_width(h["label"], fs) * 72 for h in col), default=0)
              for col in cols]
    total = sum(widths) + 2.0 * fs * (len([w for w in widths if w]) - 1)
    x = (fig.W - total) / 2
    y_top = fig.H - EDGE - rows * 1.45 * fs
    out = []
    for col, wcol in zip(cols, widths):
        for r, hd in enumerate(col):
            cy = y_top + (r + 0.5) * 1.45 * fs
            out.append(_handle_svg(hd, x, cy, key))
            out.append(_text(x + key + 0.8 * fs, cy + 0.33 * fs, hd["label"], fs))
        x += wcol + 2.0 * fs
    return "".join(out)


def _colorbar(fig, grid_box, cb_w) -> str:
    vmin, vmax, cmap, label = fig.cbar
    gx, gy, gw, gh = grid_box
    h = 0.8 * gh
    x = fig.W - EDGE - cb_w + 13.0
    y = gy + 0.5 * (gh - h)
    ramp = colour_map(np.linspace(vmin, vmax, 256, endpoint=False)
                      + (vmax - vmin) / 512.0, vmin, vmax, cmap)[::-1, None, :]
    out = [f'<image x="{_num(x)}" y="{_num(y)}" width="10" height="{_num(h)}" '
           f'preserveAspectRatio="none" xlink:href="{png_data_uri(np.repeat(ramp, 2, 1))}"/>',
           f'<rect x="{_num(x)}" y="{_num(y)}" width="10" height="{_num(h)}" fill="none" '
           f'stroke="#000000" stroke-width="0.8"/>']
    tv = ticks(vmin, vmax, max(1, int(h / 16.0)))
    labels, mult = tick_labels(tv)
    span = vmax - vmin if vmax > vmin else 1.0
    wmax = 0.0
    for v, s in zip(tv, labels):
        ty = y + h - (v - vmin) / span * h
        out.append(f'<path d="M{_num(x + 10)} {_num(ty)}h{_num(TICK)}" stroke="#000000" '
                   f'stroke-width="0.8"/>')
        out.append(_text(x + 10 + TICK + PAD, ty + 0.33 * 8.0, s, 8.0))
        wmax = max(wmax, text_width(s, 8.0) * 72)
    if mult:
        out.append(_text(x, y - 4.0, mult, 8.0))
    if label:
        lx = x + 10 + TICK + PAD + wmax + GAP + 0.9 * 9.0
        out.append(_text(lx, y + h / 2, label, 9.0, anchor="middle", rotate=-90))
    return "".join(out)
