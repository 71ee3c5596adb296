"""Orthographic 3D panels for the report's SVG figures: a box with its three back panes, grid
lines, ticks and axis labels (vector), line segments (vector) and a shaded triangle mesh over
them, drawn as a see-through surface (:func:`surface_image`, embedded as PNG).

The view is matplotlib's ``view_init(elev, azim)``: the viewer looks at the box centre from the
direction ``(cos e cos a, cos e sin a, sin e)``; screen right is ``(-sin a, cos a, 0)``, screen up
``(-sin e cos a, -sin e sin a, cos e)``. Every axis has the same scale (a cube looks a cube).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from workbench.reporting import svgplot
from workbench.reporting.svgplot import _num, _text, png_data_uri, tick_labels, ticks

PX_PER_PT = 2.0          # raster resolution of the mesh image
SUPERSAMPLE = 2          # samples per pixel side (antialiased edges)


def surface_image(xy, depth, triangles, face_rgb, width: int, height: int,
                  opacity: float = 0.55) -> np.ndarray:
    """The visible surface of a triangle mesh, see-through: RGBA uint8 (height, width, 4).

    Painter's algorithm (Pillow's polygon fill, the farthest triangle first, so each sample
    keeps the colour of the nearest triangle covering it) on a grid of ``SUPERSAMPLE`` x
    ``SUPERSAMPLE`` samples per pixel, averaged with premultiplied alpha; then the whole
    surface at ``opacity``: what lies behind it (the panes, the lines drawn first) shows
    through one layer, as through a tinted shell.

    Parameters
    ----------
    xy : ndarray (V, 2)
        Vertices in pixels of the output image (x right, y down).
    depth : ndarray (V,)
        Larger is farther from the viewer.
    triangles : ndarray (M, 3)
    face_rgb : ndarray (M, 3)
        In [0, 1].
    """
    from PIL import Image, ImageDraw

    if not (1 <= width <= 8192 and 1 <= height <= 8192):
        raise ValueError(f"surface image of {width} x {height} pixels: expected 1..8192 each")
    s = SUPERSAMPLE
    im = Image.new("RGBA", (width * s, height * s), (0, 0, 0, 0))
    draw = ImageDraw.Draw(im)
    tri = np.asarray(triangles, np.intp)
    pts = np.asarray(xy, float)[tri] * s                       # (M, 3, 2)
    d = np.asarray(depth, float)[tri].mean(1)
    rgb8 = np.round(np.clip(np.asarray(face_rgb, float), 0, 1) * 255).astype(int)
    ok = np.isfinite(pts).all((1, 2)) & np.isfinite(d)
    order = np.flatnonzero(ok)[np.argsort(-d[ok], kind="stable")]
    for poly, (r, g, b) in zip(pts[order].reshape(-1, 6).tolist(), rgb8[order].tolist()):
        draw.polygon(poly, fill=(r, g, b, 255))
    a = np.asarray(im, dtype=np.float32).reshape(height, s, width, s, 4)
    alpha = a[..., 3].sum((1, 3))
    rgb = (a[..., :3] * a[..., 3:4]).sum((1, 3)) / np.maximum(alpha, 1.0)[..., None]
    out = np.zeros((height, width, 4), np.uint8)
    out[..., :3] = np.round(rgb)
    out[..., 3] = np.round(alpha / (s * s) * opacity)
    out[out[..., 3] == 0] = 0
    return out


@dataclass
class Scene:
    """What one panel shows."""

    title: str = ""
    title_colour: str | None = None
    vertices: np.ndarray | None = None        # (V, 3) in the box's units
    triangles: np.ndarray | None = None       # (M, 3)
    face_rgb: np.ndarray | None = None        # (M, 3) in [0, 1]
    opacity: float = 0.55                     # of the drawn surface
    lines: list = field(default_factory=list)  # (p0, p1, colour, width pt)
    dots: list = field(default_factory=list)   # (p, colour, diameter pt)


@dataclass
class View:
    centre: np.ndarray
    half: float                  # half side of the (cubic) box
    elev: float = 22.0
    azim: float = -55.0
    labels: tuple = ("x", "y", "z")
    nticks: int = 4
    fontsize: float = 7.0

    def basis(self):
        e, a = math.radians(self.elev), math.radians(self.azim)
        d = np.array([math.cos(e) * math.cos(a), math.cos(e) * math.sin(a), math.sin(e)])
        right = np.array([-math.sin(a), math.cos(a), 0.0])
        up = np.array([-math.sin(e) * math.cos(a), -math.sin(e) * math.sin(a), math.cos(e)])
        return d, right, up


class _Screen:
    """Box coordinates to points on the page inside one panel."""

    def __init__(self, view: View, box):
        self.view = view
        self.d, self.right, self.up = view.basis()
        x0, y0, w, h = box
        corners = np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)], float)
        sx, sy = corners @ self.right, corners @ self.up
        self.scale = min(w / (sx.max() - sx.min()), h / (sy.max() - sy.min()))
        self.cx = x0 + w / 2 - 0.5 * (sx.max() + sx.min()) * self.scale
        self.cy = y0 + h / 2 + 0.5 * (sy.max() + sy.min()) * self.scale

    def unit(self, p):
        return (np.asarray(p, float) - self.view.centre) / self.view.half

    def xy(self, p):
        u = self.unit(p)
        return np.stack([self.cx + (u @ self.right) * self.scale,
                         self.cy - (u @ self.up) * self.scale], -1)

    def depth(self, p):
        return -(self.unit(p) @ self.d)


def _axis_edges(scr: _Screen):
    """For each axis k, the box edge (two corners in unit coordinates) that carries its ticks:
    of the four edges along k, the one lowest on the screen (z: the leftmost), among the edges
    of the back panes' outline."""
    out = []
    sgn = np.sign(scr.d)
    sgn[sgn == 0] = 1.0
    for k in range(3):
        o = [m for m in range(3) if m != k]
        best = None
        for s1 in (-1, 1):
            for s2 in (-1, 1):
                a = np.zeros(3)
                a[o[0]], a[o[1]] = s1, s2
                # an outline edge: one of its two faces is a back pane, the other a front one
                if (s1 == sgn[o[0]]) == (s2 == sgn[o[1]]):
                    continue
                p0, p1 = a.copy(), a.copy()
                p0[k], p1[k] = -1.0, 1.0
                mid = 0.5 * (p0 + p1)
                key = (mid @ scr.right) if k == 2 else (mid @ scr.up)
                if best is None or key < best[0]:
                    best = (key, p0, p1)
        out.append((best[1], best[2]))
    return out


def _panel(scr: _Screen, box, scene: Scene, view: View) -> str:
    x0, y0, w, h = box
    c, r = view.centre, view.half
    lo = c - r
    fs = view.fontsize
    out = []
    sgn = np.sign(scr.d)
    sgn[sgn == 0] = 1.0
    tv = [ticks(lo[k], lo[k] + 2 * r, view.nticks) for k in range(3)]
    # back panes with their grid lines
    for k in range(3):
        u = np.zeros(3)
        u[k] = -sgn[k]
        o = [m for m in range(3) if m != k]
        quad = []
        for s1, s2 in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
            p = u.copy()
            p[o[0]], p[o[1]] = s1, s2
            quad.append(c + r * p)
        q = scr.xy(np.array(quad))
        pts = " ".join(f"{_num(a)},{_num(b)}" for a, b in q)
        out.append(f'<polygon points="{pts}" fill="#f0f0f0" stroke="#d0d0d0" stroke-width="0.5"/>')
        d = []
        for m in o:
            other = [n for n in o if n != m][0]
            for v in tv[m]:
                p0 = c + r * u
                p0 = p0.copy()
                p0[m] = v
                p1 = p0.copy()
                p0[other], p1[other] = c[other] - r, c[other] + r
                (a0, b0), (a1, b1) = scr.xy(np.array([p0, p1]))
                d.append(f"M{_num(a0)} {_num(b0)}L{_num(a1)} {_num(b1)}")
        if d:
            out.append(f'<path d="{"".join(d)}" stroke="#ffffff" stroke-width="0.8" fill="none"/>')
    # segments and dots, then the see-through surface over them
    for p0, p1, col, lw in scene.lines:
        (a0, b0), (a1, b1) = scr.xy(np.array([p0, p1]))
        out.append(f'<path d="M{_num(a0)} {_num(b0)}L{_num(a1)} {_num(b1)}" '
                   f'stroke="{svgplot.colour(col)}" stroke-width="{_num(lw)}" '
                   f'stroke-linecap="round" fill="none"/>')
    for p, col, size in scene.dots:
        a, b = scr.xy(np.asarray(p, float))
        out.append(f'<path d="M{_num(a)} {_num(b)}h0" stroke="{svgplot.colour(col)}" '
                   f'stroke-width="{_num(size)}" stroke-linecap="round"/>')
    if scene.triangles is not None and len(scene.triangles):
        W, H = max(1, int(math.ceil(w * PX_PER_PT))), max(1, int(math.ceil(h * PX_PER_PT)))
        xy = (scr.xy(scene.vertices) - np.array([x0, y0])) * PX_PER_PT
        img = surface_image(xy, scr.depth(scene.vertices), scene.triangles, scene.face_rgb,
                            W, H, scene.opacity)
        out.append(f'<image x="{_num(x0)}" y="{_num(y0)}" width="{_num(W / PX_PER_PT)}" '
                   f'height="{_num(H / PX_PER_PT)}" preserveAspectRatio="none" '
                   f'xlink:href="{png_data_uri(img)}"/>')
    # ticks, tick labels and axis labels along the outline edges
    centre_xy = scr.xy(c)
    for k, (e0, e1) in enumerate(_axis_edges(scr)):
        labels, mult = tick_labels(tv[k])
        mid = scr.xy(c + r * 0.5 * (e0 + e1))
        out_dir = mid - centre_xy
        nrm = np.linalg.norm(out_dir)
        out_dir = out_dir / nrm if nrm > 0 else np.array([0.0, 1.0])
        d = []
        far = 0.0
        for v, s in zip(tv[k], labels):
            p = c + r * e0
            p = p.copy()
            p[k] = v
            a, b = scr.xy(p)
            d.append(f"M{_num(a)} {_num(b)}l{_num(3 * out_dir[0])} {_num(3 * out_dir[1])}")
            tw = svgplot.text_width(s, fs) * 72
            lx = a + out_dir[0] * (6 + 0.5 * tw)
            ly = b + out_dir[1] * (6 + 0.5 * fs) + 0.33 * fs
            far = max(far, 6 + tw * abs(out_dir[0]) + fs * abs(out_dir[1]))
            out.append(_text(lx, ly, s, fs, anchor="middle"))
        if d:
            out.append(f'<path d="{"".join(d)}" stroke="#000000" stroke-width="0.6" fill="none"/>')
        lab = view.labels[k] + (f" {mult}" if mult else "")
        lw = svgplot.text_width(lab, fs + 1) * 72
        off = far + 4 + 0.5 * lw * abs(out_dir[0]) + 0.6 * (fs + 1) * abs(out_dir[1])
        lx = mid[0] + out_dir[0] * off
        ly = mid[1] + out_dir[1] * off + 0.33 * (fs + 1)
        out.append(_text(lx, ly, lab, fs + 1, anchor="middle"))
    if scene.title:
        n_extra = scene.title.count("\n")
        out.append(_text(x0 + w / 2, y0 - 4.0 - n_extra * 1.2 * 9.0, scene.title, 9.0,
                         scene.title_colour, "middle"))
    return "\n".join(out)


def draw_panels(grid_box, scenes, view: View) -> str:
    """The scenes side by side in the figure's panel area, same view and scale; SVG text."""
    gx, gy, gw, gh = grid_box
    n = max(len(scenes), 1)
    out = []
    title_h = max((1.3 * 9.0 * (s.title.count("\n") + 1) for s in scenes if s.title),
                  default=0.0) + 6.0
    cw = gw / n
    for i, scene in enumerate(scenes):
        cell = (gx + i * cw, gy, cw, gh)
        # room for the tick and axis labels around the box
        inner = (cell[0] + 44.0, cell[1] + title_h + 8.0, cell[2] - 80.0,
                 cell[3] - title_h - 44.0)
        out.append(_panel(_Screen(view, inner), inner, scene, view))
    return "\n".join(out)


__all__ = ["Scene", "View", "draw_panels"]
