"""Figures of the workspace, conditioning and singularity analyses (SVG, :mod:`svgplot`).

Every function takes result objects keyed by robot name (in study order: the first robot gets
the first colour of :data:`ROBOT_COLOURS`) and returns a :class:`svgplot.Figure`;
:func:`save_figure` writes its SVG, :func:`workspace_figure_set` writes the whole set.

* :func:`fig_workspace_3d`: the workspace surface (marching tetrahedra) and the largest cube
  within the psi bounds, robots side by side;
* :func:`fig_workspace_sections`: three orthogonal sections through the cube centre;
* :func:`fig_conditioning_maps`: heat maps of 1/kappa (or any map field) on every slice, robots
  side by side on one colour scale (one shared colour bar), singular loci drawn over them;
* :func:`fig_transmission_maps`: per-actuator transmission (coupling) on one slice.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from workbench.reporting.figures_dynamics import save_figure
from workbench.reporting.palette import ROBOT_COLOURS, robot_colour  # one palette
from workbench.reporting.svgplot import Figure, colour, rgb

__all__ = ["ROBOT_COLOURS", "save_figure", "fig_workspace_3d", "fig_workspace_sections",
           "fig_conditioning_maps", "fig_transmission_maps", "workspace_figure_set"]

#: colours of the singularity kinds (code 0 parallel, 1 + i leg i)
KIND_COLOURS = ("#ff00ff", "#ff7f0e", "#17becf", "#bcbd22", "#8c564b", "#000000")
FIELD_LABELS = {
    "inverse_condition": ("1/κ(J_h)", (0.0, 1.0)),
    "psi_min": ("smallest transmission factor ψ_min", None),
    "psi_max": ("largest transmission factor ψ_max", None),
    "manipulability": ("manipulability |det J_h|", None),
    "distance": ("distance to singularity (mm)", None),
}
_AX = "xyz"


def _colour(i: int, colours=None, name=None) -> str:
    """Colour of the i-th robot: ``colours[name]`` when given (the report's robot colours),
    else the i-th robot colour (:func:`palette.robot_colour`)."""
    if colours and name in colours:
        return colours[name]
    return robot_colour(i)


def _cube_edges(centre, side):
    c = np.asarray(centre)
    h = 0.5 * side
    corners = np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)]) * h + c
    edges = []
    for a in range(8):
        for b in range(a + 1, 8):
            if np.sum(np.abs(corners[a] - corners[b]) > 1e-12) == 1:
                edges.append((corners[a], corners[b]))
    return edges


def gaussian_smooth(F, sigma: float = 0.7, truncate: float = 4.0) -> np.ndarray:
    """``scipy.ndimage.gaussian_filter(F, sigma, mode="constant", truncate=truncate)`` of a 3D
    array: the same normalised kernel of radius ``int(truncate sigma + 0.5)``, zeros outside,
    one axis after the other (numpy only; equal to ndimage's to rounding, tested)."""
    r = int(truncate * sigma + 0.5)
    x = np.arange(-r, r + 1, dtype=float)
    w = np.exp(-0.5 * (x / sigma) ** 2)
    w /= w.sum()
    out = np.asarray(F, dtype=float)
    for axis in range(out.ndim):
        n = out.shape[axis]
        pad = [(0, 0)] * out.ndim
        pad[axis] = (r, r)
        padded = np.pad(out, pad)
        acc = np.zeros_like(out)
        for k, wk in enumerate(w):
            acc += wk * np.take(padded, np.arange(k, k + n), axis=axis)
        out = acc
    return out


def _surface(ws, max_triangles):
    """Vertices (mm) and triangles of a workspace's drawn surface: a lightly smoothed indicator
    cut at 1/2 (no staircase of voxels), the grid coarsened (every other node) until the mesh
    has at most ``max_triangles`` triangles."""
    from workbench.analysis.geometry3d import marching_tetrahedra

    F, axes = ws.reachable, ws.axes
    while True:
        vals = gaussian_smooth(F)
        V, T = marching_tetrahedra(vals > 0.5, axes, values=vals)
        if len(T) <= max_triangles or min(F.shape) <= 8:
            return V * 1000.0, T
        F = F[::2, ::2, ::2]
        axes = [a[::2] for a in axes]


def fig_workspace_3d(workspaces: dict, max_triangles: int = 20000, colours=None) -> Figure:
    """The workspace surfaces (mm) with the largest cube within the psi bounds, robots side by
    side in one orthographic view on the same scale.

    Parameters
    ----------
    workspaces : dict of str to WorkspaceResult
    max_triangles : int
        The grid is coarsened (every other node) until the mesh has at most this many triangles.
    colours : dict of str to colour, optional
        Per robot name (default: :data:`ROBOT_COLOURS` in order).
    """
    from workbench.reporting import view3d

    n = len(workspaces)
    fig = Figure(4.8 * n, 4.8)
    light = np.array([0.35, -0.5, 0.8])
    light /= np.linalg.norm(light)
    scenes, lims = [], []
    for i, (name, ws) in enumerate(workspaces.items()):
        V, T = _surface(ws, max_triangles)
        tri = V[T]
        nrm = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        nrm /= np.maximum(np.linalg.norm(nrm, axis=1), 1e-300)[:, None]
        shade = 0.35 + 0.65 * np.clip(nrm @ light, 0, 1)
        col = _colour(i, colours, name)
        fc = np.clip(rgb(col)[None] * shade[:, None] + 0.25 * (1 - shade[:, None]), 0, 1)
        lines = []
        if ws.cube_side > 0:
            lines = [(a, b) for a, b in _cube_edges(ws.cube_centre * 1000, ws.cube_side * 1000)]
        scenes.append(view3d.Scene(
            title=f"{name}\nV = {ws.volume * 1e3:.2f} dm³, cube side {ws.cube_side * 1000:.1f} mm",
            title_colour=colour(col), vertices=V, triangles=T,
            face_rgb=fc, opacity=0.55,
            lines=[(a, b, "#000000", 1.2) for a, b in lines]))
        lims.append(np.stack([V.min(0), V.max(0)], -1) if len(V) else np.zeros((3, 2)))
    if lims:
        lo = np.min([l[:, 0] for l in lims], axis=0)
        hi = np.max([l[:, 1] for l in lims], axis=0)
        c, r = 0.5 * (lo + hi), 0.5 * float(np.max(hi - lo))
    else:
        c, r = np.zeros(3), 1.0
    view = view3d.View(centre=c, half=r or 1.0, elev=22.0, azim=-55.0,
                       labels=("x (mm)", "y (mm)", "z (mm)"))
    fig.overlays.append(lambda box: view3d.draw_panels(box, scenes, view))
    fig.legend_below([{"kind": "line", "color": "#000000", "lw": 1.2,
                       "label": "largest cube within [ψ_min, ψ_max]"}], ncol=1, fontsize=8)
    return fig


def fig_workspace_sections(workspaces: dict, through=None, colours=None) -> Figure:
    """Sections x = c, y = c, z = c of the workspace (rows: robots), through the cube centre.

    Light: reachable; dark: also within the psi bounds; black square: the cube's section.
    """
    n = len(workspaces)
    fig = Figure(10.0, 3.3 * n)
    axs = fig.grid(n, 3, grid=False)
    for i, (name, ws) in enumerate(workspaces.items()):
        c = np.asarray(through if through is not None else ws.cube_centre, float)
        if not np.all(np.isfinite(c)):
            c = np.array([0.5 * (a[0] + a[-1]) for a in ws.axes])
        col = _colour(i, colours, name)
        base = rgb(col)
        for j, normal in enumerate((2, 0, 1)):          # z = c, x = c, y = c (cyclic axes)
            u, v = [(0, 1), (1, 2), (2, 0)][j]
            k = int(np.argmin(np.abs(ws.axes[normal] - c[normal])))
            R = np.take(ws.reachable, k, axis=normal)
            G = np.take(ws.psi_ok, k, axis=normal)
            if u > v:
                R, G = R.T, G.T
            img = np.full(R.shape + (4,), 255, np.uint8)
            img[R, :3] = np.round(255 * (1 - 0.35 * (1 - base))).astype(np.uint8)
            img[G, :3] = np.round(255 * base).astype(np.uint8)
            au, av = ws.axes[u] * 1000, ws.axes[v] * 1000
            ax = axs[i][j]
            ax.image(np.swapaxes(img, 0, 1), (au[0], au[-1], av[0], av[-1]))
            if ws.cube_side > 0:
                h = ws.cube_side * 500
                cu, cv = ws.cube_centre[u] * 1000, ws.cube_centre[v] * 1000
                ax.rect(cu - h, cv - h, 2 * h, 2 * h, color="k", lw=1.0)
            ax.set_xlabel(f"{_AX[u]} (mm)")
            ax.set_ylabel(f"{_AX[v]} (mm)")
            ax.set_aspect_equal()
            ax.set_title(f"{name}: {_AX[normal]} = {ws.axes[normal][k] * 1000:.1f} mm", color=col)
    fig.legend_below([{"kind": "patch", "color": "#cccccc", "label": "reachable (lighter)"},
                      {"kind": "patch", "color": "#666666",
                       "label": "within [ψ_min, ψ_max] (darker)"},
                      {"kind": "line", "color": "#000000", "lw": 1.0, "label": "largest cube"}],
                     ncol=3, fontsize=9)
    return fig


def _kind_colours(maps: dict) -> dict:
    """One colour per singularity name over all robots (the codes differ between
    architectures: the same code may name different loci), in order of first appearance."""
    out = {}
    for m in maps.values():
        for name in m.kind_names:
            if name not in out:
                out[name] = KIND_COLOURS[len(out) % len(KIND_COLOURS)]
    return out


def _draw_loci(ax, sm, kind_names, seen, kind_colours):
    if not len(sm.loci):
        return
    u, v = sm.uv
    for k in np.unique(sm.loci_kind):
        p = sm.loci[sm.loci_kind == k] * 1000
        label = kind_names[k] if k < len(kind_names) else f"kind {k}"
        ax.scatter(p[:, u], p[:, v], size=1.4, color=kind_colours.get(label, "k"))
        seen.add(label)


def fig_conditioning_maps(maps: dict, field: str = "inverse_condition", slices=None,
                          colours=None, psi_outline: bool = True) -> Figure:
    """Heat maps of a map field on every slice; columns are robots, one colour scale and one
    colour bar for all panels; singular loci drawn over them; the reachable outline in the
    robot's colour.

    Parameters
    ----------
    maps : dict of str to MapsResult
    field : str
        ``inverse_condition`` (default), ``psi_min``, ``psi_max``, ``manipulability``,
        ``distance``.
    slices : list of int, optional
        Slice indices (default: all).
    colours : dict of str to colour, optional
        Per robot name (default: :data:`ROBOT_COLOURS` in order).
    psi_outline : bool
        Draw the limit of the psi bounds (white dashed; inside: all velocity transmission
        factors within ``[psi_min, psi_max]``).
    """
    names = list(maps)
    first = maps[names[0]]
    idx = list(range(len(first.slices))) if slices is None else list(slices)
    label, rng = FIELD_LABELS.get(field, (field, None))
    scale = 1000.0 if field == "distance" else 1.0
    if rng is None:
        vals = [m.slices[s].fields[field] * scale for m in maps.values() for s in idx
                if s < len(m.slices)]
        vals = np.concatenate([v[np.isfinite(v) & ~np.isnan(v)].ravel() for v in vals]) \
            if vals else np.zeros(1)
        rng = (float(np.nanmin(vals)), float(np.nanpercentile(vals, 99))) if vals.size else (0, 1)
    fig = Figure(4.0 * len(names) + 1.4, 3.3 * len(idx) + 0.6)
    axs = fig.grid(len(idx), len(names), grid=False)
    seen = set()
    kind_colours = _kind_colours(maps)
    drawn = False
    has_psi = False
    for j, name in enumerate(names):
        m = maps[name]
        col = _colour(j, colours, name)
        for r, s in enumerate(idx):
            ax = axs[r][j]
            if s >= len(m.slices):
                ax.visible = False
                continue
            sm = m.slices[s]
            f = sm.fields[field] * scale
            U, V = sm.u * 1000, sm.v * 1000
            ctx = sm.fields.get(field + "_igm")   # beyond the limits (IGM real), faded
            ax.heat(U, V, f.T, *rng, under=None if ctx is None else (ctx * scale).T)
            drawn = True
            reach = sm.fields["reachable"].astype(float)
            if reach.any() and not reach.all():
                ax.contour(U, V, reach.T, 0.5, color=col, lw=1.2)
            psi_ok = sm.fields.get("psi_ok")
            if psi_outline and psi_ok is not None:
                g = (psi_ok & sm.fields["reachable"]).astype(float)
                if g.any() and (g != reach).any():
                    ax.contour(U, V, g.T, 0.5, color="white", lw=1.0, ls="--")
                    has_psi = True
            _draw_loci(ax, sm, m.kind_names, seen, kind_colours)
            ax.set_xlim(U[0], U[-1])
            ax.set_ylim(V[0], V[-1])
            ax.set_aspect_equal()
            ax.set_xlabel(f"{_AX[sm.uv[0]]} (mm)")
            ax.set_ylabel(f"{_AX[sm.uv[1]]} (mm)")
            ax.set_title(f"{name}: {sm.axis} = {sm.value * 1000:g} mm", color=col)
    if drawn:
        fig.colorbar(*rng, "viridis", label)
    handles = [{"kind": "line", "color": _colour(j, colours, n), "lw": 1.2,
                "label": f"{n}: workspace boundary"} for j, n in enumerate(names)]
    if has_psi:
        handles.append({"kind": "line", "color": "#8c8c8c", "lw": 1.0, "ls": "--",
                        "label": "limit of [ψ_min, ψ_max] (white dashed)"})
    for lab in sorted(seen):
        handles.append({"kind": "dot", "color": colour(kind_colours.get(lab, "k")),
                        "label": lab})
    fig.legend_below(handles, ncol=2, fontsize=8)
    return fig


def fig_transmission_maps(maps: dict, slice_index: int = 0, colours=None) -> Figure:
    """Per-actuator transmission |row i of J_h^-1| (actuator speed per unit platform speed) on
    one slice; rows are robots, columns actuators q1, q2, q3, one colour scale."""
    names = list(maps)
    vals = []
    for m in maps.values():
        t = m.slices[slice_index].fields["transmission"]
        vals.append(t[np.isfinite(t)])
    allv = np.concatenate(vals) if vals else np.ones(1)
    rng = (1.0, float(np.percentile(allv, 99)) if allv.size else 2.0)
    fig = Figure(10.0, 3.2 * len(names) + 0.6)
    axs = fig.grid(len(names), 3, grid=False)
    for i, name in enumerate(names):
        sm = maps[name].slices[slice_index]
        U, V = sm.u * 1000, sm.v * 1000
        for a in range(3):
            ax = axs[i][a]
            ax.heat(U, V, sm.fields["transmission"][..., a].T, *rng, cmap="magma_r")
            ax.set_aspect_equal()
            ax.set_xlabel(f"{_AX[sm.uv[0]]} (mm)")
            ax.set_ylabel(f"{_AX[sm.uv[1]]} (mm)")
            ax.set_title(f"{name}: q{a + 1}, {sm.axis} = {sm.value * 1000:g} mm",
                         color=_colour(i, colours, name))
    if names:
        fig.colorbar(*rng, "magma_r", "|∂q_i/∂P| (actuator speed per unit platform speed)")
    return fig


def workspace_figure_set(results, out_dir) -> dict:
    """Write every workspace/maps figure for several robots.

    Parameters
    ----------
    results : dict of str to (WorkspaceResult or None, MapsResult or None)
        In study order.
    out_dir : path

    Returns
    -------
    dict of str to {"svg": Path, "png": Path}
    """
    out_dir = Path(out_dir)
    ws = {k: v[0] for k, v in results.items() if v[0] is not None}
    mp = {k: v[1] for k, v in results.items() if v[1] is not None}
    files = {}
    if ws:
        files["workspace_3d"] = save_figure(fig_workspace_3d(ws), out_dir / "workspace_3d")
        files["workspace_sections"] = save_figure(fig_workspace_sections(ws),
                                                  out_dir / "workspace_sections")
    if mp:
        files["conditioning_maps"] = save_figure(fig_conditioning_maps(mp),
                                                 out_dir / "conditioning_maps")
        files["psi_max_maps"] = save_figure(fig_conditioning_maps(mp, "psi_max"),
                                            out_dir / "psi_max_maps")
        files["distance_maps"] = save_figure(fig_conditioning_maps(mp, "distance", slices=[0]),
                                             out_dir / "distance_maps")
        files["transmission_maps"] = save_figure(fig_transmission_maps(mp),
                                                 out_dir / "transmission_maps")
    return files
