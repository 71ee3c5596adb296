"""Interactive figures of the HTML report (plotly), drawn from the saved results only.

The report stays one self-contained file that works offline: plotly's JavaScript is inlined
once (:func:`plotly.offline.get_plotlyjs`), each figure's data sits in a
``<script type="application/json" id="wb-data-ID">`` block, and a small driver
(``reports/templates/interactive.js``) plots them and keeps the page's state in
``window.workbenchReport`` (what the headless browser test reads back).

Figures (each only when the analyses behind it were saved):

* ``robot-i``: robot i in 3D, its bodies as solids (actuator rails and sliders as boxes, bars,
  links and platform arms as hexagonal prisms, the platform as a triangular slab), built from the
  saved joint coordinates ``trajectory/theta`` through the robot's own ``body_frames`` and
  ``skeleton`` (the robot is rebuilt from the description stored in results.json). Animated along
  the study trajectory (play/pause, time slider), the actuator displacements and driving forces
  of the shown instant beside it (markers on the curves and a table under the plot).
* ``workspace``: per robot, the workspace surface (the saved reachable grid, lightly smoothed,
  the same surface as the static figure), the largest cube within the psi bounds and the
  parallel singularity surface det A = 0 (zero level of the saved ``maps/grid_detA``, linear
  interpolation, only the triangles on true sign changes), each a legend entry; the two scenes'
  cameras are linked.
* ``maps``: 1/kappa (or psi_min, psi_max, det A, det B, distance) on a slice of the saved 3D
  map grid, robots side by side on one colour scale, slice normal x/y/z and a slice slider; the
  hover shows the position and every field. The grid travels packed (see :func:`_packed`),
  the slices are cut in the page.
* ``dynamics``: driving force, power and work of both robots on one shared time axis (zoom one,
  all follow), one legend entry per robot and actuator.

Data are decimated so the paper study's page stays well under 15 MB: at most
:data:`MAX_FRAMES` animation frames, workspace surfaces coarsened to :data:`MAX_TRIANGLES`,
map grids strided to at most :data:`MAX_MAP_NODES` nodes per robot and packed (float32 with
16 mantissa bits, byte-shuffled, deflated: about a quarter of the raw size), coordinates rounded to
1e-7 mm on the robot scene (the test compares positions to 1e-9 m) and 1e-2 mm elsewhere.

All data are read through :func:`saved_data`, the one adapter between the results folder's
layout (``results.json`` + ``arrays.npz``) and these figures.
"""

from __future__ import annotations

import base64
import functools
import html
import json
import math
import zlib

import numpy as np

from workbench import bundled

#: Most animation frames per robot (the trajectory is sampled evenly, last sample included).
MAX_FRAMES = 121
#: Most triangles of one workspace surface (the grid is coarsened until it fits).
MAX_TRIANGLES = 12000
#: Most nodes of one robot's embedded map grid (strided in every direction until it fits).
MAX_MAP_NODES = 80000
#: Decimals of the robot scene's coordinates, mm (1e-7 mm = 1e-10 m).
ROBOT_DECIMALS = 7
#: Decimals of other coordinates, mm.
MM_DECIMALS = 2

_JS = bundled.folder("templates") / "interactive.js"
_ACT = ("q1", "q2", "q3")
_DASH = ("solid", "dash", "dot")


# --- the one adapter ---------------------------------------------------------------------------
def saved_data(results: dict, arrays: dict) -> list[dict]:
    """What the interactive figures need, read from a results folder's contents.

    Parameters
    ----------
    results : dict
        Parsed results.json.
    arrays : dict
        ``arrays[robot_key][analysis][name]`` (as :func:`workbench.reporting.report._interactive_inputs`
        returns them).

    Returns
    -------
    list of dict
        One per robot in study order: ``key``, ``name``, ``kind``, ``colour``, ``description``
        (the robot table), and, when saved, ``trajectory`` (``t`` (N,), ``x`` (N, 3) m,
        ``theta`` (N, 9) or None, ``q``, ``qd`` (N, 3) or None), ``dynamics`` (``t``, ``F``, ``power``,
        ``energy``), ``workspace`` (``axes``, ``reachable``, ``cube_centre``, ``cube_side``,
        ``psi``) and ``maps`` (``axes``, ``reachable``, ``fields`` name -> (nx, ny, nz)).
        Missing parts are None.
    """
    from workbench.reporting.palette import robot_colour

    out = []
    for i, r in enumerate(results.get("robots") or []):
        key = str(r.get("key", f"robot{i}"))
        desc = r.get("description") or {}
        an = r.get("analyses") or {}
        arr = arrays.get(key) or {}

        def get(analysis, name, arr=arr):
            a = (arr.get(analysis) or {}).get(name)
            return None if a is None else np.asarray(a)

        d = {"key": key, "name": str(r.get("name") or desc.get("name") or key),
             "kind": str(r.get("kind") or desc.get("kind") or ""),
             "colour": robot_colour(i), "description": desc,
             "trajectory": None, "dynamics": None, "workspace": None, "maps": None,
             "stiffness": None}
        sf = arr.get("stiffness") or {}
        if sf.get("slice_deflection") is not None and sf.get("slice_u") is not None:
            cube = (an.get("workspace") or {}).get("cube") or {}
            d["stiffness"] = {k: np.asarray(sf[k], float) for k in
                              ("slice_u", "slice_deflection", "slice_f1", "trajectory_t",
                               "trajectory_f") if sf.get(k) is not None}
            d["stiffness"]["centre"] = cube.get("centre")
            d["stiffness"]["load"] = ((an.get("stiffness") or {}).get("settings")
                                      or {}).get("load", 100.0)
        t, x, theta = get("trajectory", "t"), get("trajectory", "x"), get("trajectory", "theta")
        if t is not None and x is not None and len(t) == len(x) and (theta is None
                                                                   or len(theta) == len(t)):
            d["trajectory"] = {"t": t, "x": x, "theta": theta, "q": get("trajectory", "q"),
                               "qd": get("trajectory", "qd")}
        F = get("dynamics", "F")
        if F is not None:
            d["dynamics"] = {"t": get("dynamics", "t"), "F": F, "power": get("dynamics", "power"),
                             "energy": get("dynamics", "energy")}
        ws = an.get("workspace") or {}
        reach = get("workspace", "reachable")
        if reach is not None and all(get("workspace", a) is not None for a in "xyz"):
            cube = ws.get("cube") or {}
            st = ws.get("settings") or {}
            d["workspace"] = {"axes": [get("workspace", a) for a in "xyz"],
                              "reachable": reach.astype(bool),
                              "cube_centre": cube.get("centre"), "cube_side": cube.get("side"),
                              "psi": (st.get("psi_min"), st.get("psi_max"))}
        mp = arr.get("maps") or {}
        if mp:
            fields = {}
            for name, saved in (("inverse_condition", "grid_inverse_condition_igm"),
                                ("psi_min", "grid_psi_min"), ("psi_max", "grid_psi_max"),
                                ("detA", "grid_detA"), ("detB", "grid_detB"),
                                ("distance", "grid_distance")):
                a = mp.get(saved)
                if a is None and name == "inverse_condition":
                    a = mp.get("grid_inverse_condition")
                if a is not None and np.ndim(a) == 3:
                    fields[name] = np.asarray(a, float)
            if fields and all(f"grid_{a}" in mp for a in "xyz"):
                reach_m = mp.get("grid_reachable")
                d["maps"] = {"axes": [np.asarray(mp[f"grid_{a}"], float) for a in "xyz"],
                             "reachable": None if reach_m is None else np.asarray(reach_m, bool),
                             "fields": fields}
        out.append(d)
    return out


# --- solids ------------------------------------------------------------------------------------
def _prism(a, b, radius, sides=6):
    """Vertices (N, 2*sides, 3) and triangles (T, 3) of a prism of ``sides`` faces from a to b."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    axis = b - a
    length = np.linalg.norm(axis, axis=1, keepdims=True)
    u = axis / np.maximum(length, 1e-12)
    ref = np.where(np.abs(u[:, [0]]) < 0.9, np.array([[1.0, 0, 0]]), np.array([[0, 1.0, 0]]))
    n1 = np.cross(u, ref)
    n1 /= np.linalg.norm(n1, axis=1, keepdims=True)
    n2 = np.cross(u, n1)
    ang = 2 * np.pi * np.arange(sides) / sides
    ring = radius * (np.cos(ang)[None, :, None] * n1[:, None] + np.sin(ang)[None, :, None]
                     * n2[:, None])
    V = np.concatenate([a[:, None] + ring, b[:, None] + ring], 1)
    T = []
    for k in range(sides):
        k2 = (k + 1) % sides
        T += [[k, k2, sides + k2], [k, sides + k2, sides + k]]
    for k in range(1, sides - 1):
        T += [[0, k + 1, k], [sides, sides + k, sides + k + 1]]
    return V, np.array(T)


_BOX_T = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                   [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]])


def _box(R, c, size):
    """Vertices (N, 8, 3) and triangles (12, 3) of boxes: rotation R (N, 3, 3), centre c (N, 3)."""
    s = 0.5 * np.asarray(size, float)
    corners = np.array([[x, y, z] for x in (-s[0], s[0]) for y in (-s[1], s[1])
                        for z in (-s[2], s[2])])
    return np.einsum("nij,kj->nki", R, corners) + np.asarray(c)[:, None], _BOX_T


def _slab(C, thickness):
    """Triangular slab through the three points C (N, 3, 3): vertices (N, 6, 3), triangles."""
    n = np.cross(C[:, 1] - C[:, 0], C[:, 2] - C[:, 0])
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
    h = 0.5 * thickness * n[:, None]
    V = np.concatenate([C - h, C + h], 1)
    T = np.array([[0, 2, 1], [3, 4, 5], [0, 1, 4], [0, 4, 3], [1, 2, 5], [1, 5, 4],
                  [2, 0, 3], [2, 3, 5]])
    return V, T


def _mix(hex_colour: str, f: float) -> str:
    """``hex_colour`` mixed with white (f > 0) or black (f < 0)."""
    c = np.array([int(hex_colour[k:k + 2], 16) for k in (1, 3, 5)], float)
    c = c + (255 - c) * f if f > 0 else c * (1 + f)
    return "#" + "".join(f"{int(round(v)):02x}" for v in np.clip(c, 0, 255))


def robot_solids(robot, theta: np.ndarray, colour: str) -> dict:
    """The moving bodies of a robot as one triangle mesh per pose.

    Parameters
    ----------
    robot : ParallelRobot
    theta : ndarray, shape (N, 9)
        Leg coordinates ``q, phi2, phi3`` of each leg.
    colour : str
        ``#rrggbb`` of the robot.

    Returns
    -------
    dict
        ``vertices`` (N, V, 3) m, ``triangles`` (T, 3), ``facecolor`` (T,) str, ``P`` (N, 3)
        the platform point, ``C`` (N, 3, 3) each leg's joint centre on the platform,
        ``sliders`` (N, 3, 3) the slider joint centres, ``parts`` a list of
        ``(body, first vertex, end vertex)`` (``"slider_a"``, ``"link 0 of leg a"``, ...,
        ``"platform"``).
    """
    theta = np.asarray(theta, float)
    frames = robot.body_frames(theta)
    P = frames["platform"][1]
    parts = []     # (label, V (N, k, 3), T, colour)
    Cs, Bs = [], []
    for sl, leg in zip(robot.leg_slices, robot.legs):
        th = theta[:, sl]
        R, B = frames[leg.body_names[0]]
        Bs.append(B)
        V, T = _box(R, B, (0.06, 0.045, 0.045))
        parts.append((leg.body_names[0], V, T, _mix(colour, 0.45)))
        segs, _joints, C = leg.skeleton(th)
        Cs.append(C)
        for s in range(segs.shape[1]):
            a, b = segs[:, s, 0], segs[:, s, 1]
            V, T = _prism(a, b, 0.006)
            parts.append((f"link {s} of leg {leg.label}", V, T, colour))
        V, T = _prism(P, C, 0.005)          # platform arm to this leg's joint
        parts.append((f"platform arm {leg.label}", V, T, "#555555"))
    C = np.stack(Cs, 1)
    V, T = _slab(C, 0.008)
    parts.append(("platform", V, T, "#444444"))
    verts, tris, cols, spans, off = [], [], [], [], 0
    for label, V, T, c in parts:
        verts.append(V)
        tris.append(T + off)
        cols += [c] * len(T)
        spans.append((label, off, off + V.shape[1]))
        off += V.shape[1]
    return {"vertices": np.concatenate(verts, 1), "triangles": np.concatenate(tris),
            "facecolor": cols, "P": P, "C": C, "sliders": np.stack(Bs, 1), "parts": spans}


def _rails(robot, margin=0.03):
    """Static actuator rails: vertices (V, 3) m, triangles."""
    verts, tris, off = [], [], 0
    for i, leg in enumerate(robot.legs):
        lo, hi = robot.strokes[i]
        a, b = leg.actuator_segment(lo, hi, margin)    # a rail, or a rotary actuator's axis
        d = (b - a) / np.linalg.norm(b - a)
        E = np.asarray(leg.E, float)
        side = E[:, 1] if abs(d @ E[:, 1]) < 0.9 else E[:, 2]
        y = np.cross(d, side) / np.linalg.norm(np.cross(d, side))
        R = np.column_stack([d, y, np.cross(d, y)])[None]
        V, T = _box(R, 0.5 * (a + b)[None], (float(np.linalg.norm(b - a)), 0.016, 0.016))
        verts.append(V[0])
        tris.append(T + off)
        off += 8
    return np.concatenate(verts), np.concatenate(tris)


# --- helpers -----------------------------------------------------------------------------------
def _r(a, decimals=MM_DECIMALS):
    """Rounded plain list (NaN and inf become None), for JSON."""
    a = np.round(np.asarray(a, float), decimals)
    out = a.tolist()
    return out if np.all(np.isfinite(a)) else _nan_to_none(out)


def _nan_to_none(x):
    if isinstance(x, list):
        return [_nan_to_none(v) for v in x]
    return None if isinstance(x, float) and not math.isfinite(x) else x


def _text(s: str) -> str:
    """A user string for plotly's text rendering (it understands entities and a few tags)."""
    return html.escape(str(s), quote=True)


def _packed(a, dtype="<f4", keep_bits: int = 16) -> str:
    """An array for the page: float32 with ``keep_bits`` of the 23 mantissa bits (relative
    precision 2^-keep_bits), bytes shuffled (all first bytes, then all second bytes, ...),
    zlib-deflated, base64. ``interactive.js`` (``unpack``) reverses it with the browser's
    DecompressionStream. ``dtype="u1"``: bytes as they are, deflated.

    Deflate level 1: on the paper study's 14 map arrays (3.4 MB shuffled) it takes a third of
    level 6's time (0.04 s against 0.13 s) for 11 % more bytes (1.08 MB against 0.96 MB, 1.7 %
    of the page)."""
    a = np.ascontiguousarray(a, dtype=dtype)
    if a.dtype.kind == "f":
        u = a.view("<u4") & np.uint32((0xFFFFFFFF << (23 - keep_bits)) & 0xFFFFFFFF)
        raw = u.view("u1").reshape(-1, 4).T.tobytes()
    else:
        raw = a.tobytes()
    return base64.b64encode(zlib.compress(raw, 1)).decode("ascii")


def _frame_indices(n: int, max_frames: int = MAX_FRAMES) -> np.ndarray:
    """Evenly spaced sample indices, first and last included, at most ``max_frames``."""
    if n <= max_frames:
        return np.arange(n)
    step = math.ceil((n - 1) / (max_frames - 1))
    idx = np.arange(0, n, step)
    if idx[-1] != n - 1:
        idx = np.append(idx, n - 1)
    return idx


# --- the figures (plain plotly JSON: validating thousands of numbers with graph_objects is slow)
def _mesh(V, T, decimals=MM_DECIMALS, **kw) -> dict:
    return dict(type="mesh3d", x=_r(V[:, 0], decimals), y=_r(V[:, 1], decimals),
                z=_r(V[:, 2], decimals), i=T[:, 0].tolist(), j=T[:, 1].tolist(),
                k=T[:, 2].tolist(), **kw)


def _xyz(V, decimals=MM_DECIMALS) -> dict:
    V = np.asarray(V, float).reshape(-1, 3)
    return {"x": _r(V[:, 0], decimals), "y": _r(V[:, 1], decimals), "z": _r(V[:, 2], decimals)}


_NOW = {"size": 8, "color": "#ffd400", "line": {"color": "#000000", "width": 1}}


def robot_figure(rd: dict, index: int, max_frames: int = MAX_FRAMES) -> dict | None:
    """The animated robot of :func:`saved_data` entry ``rd`` (None without a trajectory)."""
    from workbench.robots import build_robot, parse_robot

    tr = rd["trajectory"]
    if tr is None or not rd["description"]:
        return None
    robot = build_robot(parse_robot(rd["description"], source="<results.json>"))
    idx = _frame_indices(len(tr["t"]), max_frames)
    t = np.asarray(tr["t"], float)
    theta = tr["theta"]
    if theta is None:     # older results: the leg coordinates from the saved positions
        theta, ok = robot.joint_coordinates(np.asarray(tr["x"], float))
        if not ok.all():
            return None
    theta = np.asarray(theta, float)
    q = np.asarray(tr["q"] if tr["q"] is not None else theta[:, robot.actuator_indices], float)
    sol = robot_solids(robot, theta[idx], rd["colour"])
    mm = 1000.0
    dyn = rd["dynamics"]
    F = None
    if dyn is not None and dyn["F"] is not None and len(dyn["F"]) == len(t):
        F = np.asarray(dyn["F"], float)
    name = _text(rd["name"])
    rv, rt = _rails(robot)
    path = np.asarray(tr["x"], float) * mm
    V, T = sol["vertices"] * mm, sol["triangles"]
    P, C = sol["P"] * mm, sol["C"] * mm
    D = ROBOT_DECIMALS
    data = [
        _mesh(rv * mm, rt, color="#9a9a9a", flatshading=True, name="actuator rails",
              hoverinfo="name", showlegend=False, scene="scene"),
        dict(type="scatter3d", mode="lines", line={"color": "#222222", "width": 3},
             name="platform path", hoverinfo="skip", showlegend=False, scene="scene",
             **_xyz(path)),
        _mesh(V[0], T, 3, facecolor=sol["facecolor"], flatshading=True, name=name,
              hoverinfo="name", showlegend=False, scene="scene",
              lighting={"ambient": 0.55, "diffuse": 0.7, "specular": 0.15}),
        dict(type="scatter3d", mode="markers", name="platform point P", showlegend=False,
             marker={"size": 5, "color": "#ffd400", "line": {"color": "#000000", "width": 1}},
             hovertemplate="P = (%{x:.2f}, %{y:.2f}, %{z:.2f}) mm<extra></extra>",
             scene="scene", **_xyz(P[0], D)),
        dict(type="scatter3d", mode="markers", name="platform joints", showlegend=False,
             marker={"size": 2.5, "color": "#111111"}, hoverinfo="skip", scene="scene",
             **_xyz(C[0], D)),
    ]
    i_body, i_P, i_C = 2, 3, 4
    # each actuator in its own units: a linear one in mm, a rotary one in degrees (its
    # effort a torque, N·m)
    rot = [k == "revolute" for k in robot.actuator_kinds]
    qs = np.array([180.0 / np.pi if r else mm for r in rot])
    qu = ["°" if r else "mm" for r in rot]
    fu = ["N·m" if r else "N" for r in rot]
    dq = (q - q[0]) * qs
    tt = _r(t, 6)
    for a in range(3):
        data.append(dict(type="scatter", mode="lines", x=tt, y=_r(dq[:, a], 4),
                         line={"color": rd["colour"], "dash": _DASH[a], "width": 1.6},
                         name=f"q{a + 1}", legendgroup=f"q{a + 1}", xaxis="x", yaxis="y",
                         hovertemplate=f"q{a + 1} − q{a + 1}(0) = %{{y:.2f}} {qu[a]}<extra>t = "
                                       f"%{{x:.3f}} s</extra>"))
    k0 = int(idx[0])
    i_qm = len(data)
    data.append(dict(type="scatter", mode="markers", x=[float(t[k0])] * 3, y=_r(dq[k0], 4),
                     marker=_NOW, hoverinfo="skip", showlegend=False, name="now",
                     xaxis="x", yaxis="y"))
    i_Fm = None
    if F is not None:
        for a in range(3):
            data.append(dict(type="scatter", mode="lines", x=tt, y=_r(F[:, a], 4),
                             line={"color": rd["colour"], "dash": _DASH[a], "width": 1.6},
                             name=f"F_q{a + 1}", legendgroup=f"q{a + 1}", showlegend=False,
                             xaxis="x2", yaxis="y2",
                             hovertemplate=f"F_q{a + 1} = %{{y:.2f}} {fu[a]}<extra>t = "
                                           "%{x:.3f} s</extra>"))
        i_Fm = len(data)
        data.append(dict(type="scatter", mode="markers", x=[float(t[k0])] * 3, y=_r(F[k0], 4),
                         marker=_NOW, hoverinfo="skip", showlegend=False, name="now",
                         xaxis="x2", yaxis="y2"))
    # frames: bodies, P, joints, the markers of the instant
    frames, steps = [], []
    for f, k in enumerate(idx):
        fd = [dict(type="mesh3d", **_xyz(V[f], 3)), dict(type="scatter3d", **_xyz(P[f], D)),
              dict(type="scatter3d", **_xyz(C[f], D)),
              dict(type="scatter", x=[float(t[k])] * 3, y=_r(dq[k], 4))]
        traces = [i_body, i_P, i_C, i_qm]
        if F is not None:
            fd.append(dict(type="scatter", x=[float(t[k])] * 3, y=_r(F[k], 4)))
            traces.append(i_Fm)
        frames.append({"name": str(f), "data": fd, "traces": traces})
        steps.append({"label": f"{t[k]:.3f}", "method": "animate",
                      "args": [[str(f)], {"mode": "immediate", "frame": {"duration": 0,
                                                                          "redraw": True},
                                          "transition": {"duration": 0}}]})
    # a fixed scene box (the robot must not rescale from frame to frame)
    allv = np.concatenate([V.reshape(-1, 3), rv * mm, path])
    lo, hi = allv.min(0) - 15, allv.max(0) + 15
    span = hi - lo
    duration_ms = max(40, int(round(5000 / max(1, len(idx)))))
    real_ms = 1000 * float(t[idx[1]] - t[idx[0]]) if len(idx) > 1 else duration_ms
    slow = duration_ms / real_ms if real_ms > 0 else 1.0
    ax3 = {a: {"title": {"text": f"{a} (mm)"}, "range": [float(lo[i]), float(hi[i])]}
           for i, a in enumerate("xyz")}
    layout = {
        "height": 580, "margin": {"l": 10, "r": 10, "t": 40, "b": 10},
        "title": {"text": f"{name}: {len(idx)} frames over {t[-1]:.3g} s", "x": 0.01,
                  "font": {"size": 14}},
        "showlegend": True, "legend": {"orientation": "h", "x": 0.64, "y": 1.06},
        "scene": {"domain": {"x": [0.0, 0.56], "y": [0.08, 1.0]},
                  "xaxis": ax3["x"], "yaxis": ax3["y"], "zaxis": ax3["z"],
                  "aspectmode": "manual",
                  "aspectratio": dict(zip("xyz", (span / span.max()).tolist())),
                  "camera": {"eye": {"x": -1.3, "y": -1.3, "z": 0.8}}},
        "xaxis": {"anchor": "y", "domain": [0.66, 1.0],
                  "title": {"text": "" if F is not None else "time t (s)"}},
        "yaxis": {"anchor": "x", "domain": [0.6, 1.0] if F is not None else [0.2, 1.0],
                  "title": {"text": f"q − q(0) ({' or '.join(dict.fromkeys(qu))})"}},
        "updatemenus": [{"type": "buttons", "direction": "left", "x": 0.0, "y": 0.0,
                         "xanchor": "left", "yanchor": "top", "showactive": False,
                         "pad": {"t": 0, "r": 8},
                         # interactive.js plays and pauses (and catches the promise of an
                         # interrupted animation, which plotly's own "animate" buttons leave
                         # unhandled)
                         "buttons": [{"label": "▶ play", "method": "skip", "args": ["play"]},
                                     {"label": "❚❚ pause", "method": "skip",
                                      "args": ["pause"]}]}],
        "sliders": [{"active": 0, "steps": steps, "x": 0.16, "len": 0.84, "y": 0.0,
                     "yanchor": "top", "pad": {"t": 0},
                     "currentvalue": {"prefix": "t = ", "suffix": " s", "font": {"size": 12}},
                     "transition": {"duration": 0}}],
    }
    if F is not None:
        layout["xaxis2"] = {"anchor": "y2", "domain": [0.66, 1.0], "matches": "x",
                            "title": {"text": "time t (s)"}}
        what = ("driving force F (N)" if not any(rot) else "driving torque τ (N·m)"
                if all(rot) else "driving force F (N) or torque τ (N·m)")
        layout["yaxis2"] = {"anchor": "x2", "domain": [0.2, 0.52], "title": {"text": what}}
    qd = tr["qd"]
    extra = {"t": _r(t[idx], 6), "sample": idx.tolist(), "q": _r(q[idx] * qs, 4),
             "qd": _r(np.asarray(qd, float)[idx], 4) if qd is not None else None,
             "F": _r(F[idx], 3) if F is not None else None,
             "traces": {"bodies": i_body, "platform_point": i_P, "platform_joints": i_C},
             "units": "mm", "q_units": qu, "qd_units": ["rad/s" if r else "m/s" for r in rot],
             "F_units": fu, "frame_ms": duration_ms}
    caption = (f"{rd['name']} in 3D along the study's trajectory: actuator rails (grey), sliders, "
               f"bars and links as solids, the platform as a dark slab with the platform point P "
               f"(yellow) on its path. Press play or drag the time slider; drag to turn, scroll "
               f"to zoom. Right: actuator displacements"
               + (" and driving forces" if F is not None else "")
               + f" with the instant shown (yellow), their values in the table below. Played "
               f"{slow:.0f}× slower than real time; {len(idx)} of the {len(t)} saved samples.")
    return {"id": f"robot-{index}", "kind": "robot", "title": f"{rd['name']}: the robot in motion",
            "caption": caption, "figure": {"data": data, "layout": layout, "frames": frames},
            "extra": extra, "robot": rd["name"]}


def _workspace_surface(ws: dict, max_triangles: int = MAX_TRIANGLES):
    """The smoothed workspace surface of the saved grid (the static figure's surface, with its
    smoothing: :func:`workbench.reporting.figures_workspace.gaussian_smooth`), m."""
    from workbench.analysis.geometry3d import marching_tetrahedra
    from workbench.reporting.figures_workspace import gaussian_smooth

    F, axes = ws["reachable"], [np.asarray(a, float) for a in ws["axes"]]
    while True:
        vals = gaussian_smooth(F)
        V, T = marching_tetrahedra(vals > 0.5, axes, values=vals)
        if len(T) <= max_triangles or min(F.shape) <= 8:
            return V, T
        F = F[::2, ::2, ::2]
        axes = [a[::2] for a in axes]


def _singularity_surface(maps: dict, rel_tol: float = 0.03):
    """Zero level set of the saved det A grid where the IGM is real, m (open surface)."""
    from workbench.analysis.geometry3d import marching_tetrahedra

    dA = maps["fields"].get("detA")
    if dA is None:
        return np.zeros((0, 3)), np.zeros((0, 3), int)
    fin = np.isfinite(dA)
    if not fin.any():
        return np.zeros((0, 3)), np.zeros((0, 3), int)
    scale = float(np.max(np.abs(dA[fin])))
    vals = np.where(fin, dA, -scale)
    V, T = marching_tetrahedra(vals > 0, maps["axes"], values=vals, level=0.0)
    if not len(T):
        return V, T
    near = np.abs(trilinear(maps["axes"], dA, V)) < rel_tol * scale  # NaN (no IGM) -> False
    T = T[near[T].all(axis=1)]
    used = np.unique(T)
    remap = np.full(len(V), -1)
    remap[used] = np.arange(len(used))
    return V[used], remap[T]


def trilinear(axes, F, X) -> np.ndarray:
    """Trilinear interpolation of the grid values ``F`` (nx, ny, nz) on ``axes`` at the points
    ``X`` (N, 3): what ``scipy.interpolate.RegularGridInterpolator(axes, F,
    bounds_error=False, fill_value=nan)`` returns (a NaN corner gives NaN, outside the grid
    NaN), without its import (0.7 s, a quarter of the interactive report's time; tested
    against it).
    """
    X = np.asarray(X, float).reshape(-1, 3)
    idx, t, inside = [], [], np.ones(len(X), bool)
    for k, ax in enumerate(axes):
        ax = np.asarray(ax, float)
        x = X[:, k]
        i = np.clip(np.searchsorted(ax, x, side="right") - 1, 0, len(ax) - 2)
        inside &= (x >= ax[0]) & (x <= ax[-1])
        idx.append(i)
        t.append((x - ax[i]) / (ax[i + 1] - ax[i]))
    out = np.zeros(len(X))
    for c in range(8):
        b = [(c >> k) & 1 for k in range(3)]
        w = np.prod([t[k] if b[k] else 1.0 - t[k] for k in range(3)], axis=0)
        out += w * F[idx[0] + b[0], idx[1] + b[1], idx[2] + b[2]]
    return np.where(inside, out, np.nan)


def _cube_mesh(centre, side):
    c = np.asarray(centre, float)
    V, T = _box(np.eye(3)[None], c[None], (side, side, side))
    V = V[0]
    edges = [(a, b) for a in range(8) for b in range(a + 1, 8)
             if np.count_nonzero(np.abs(V[a] - V[b]) > 1e-12) == 1]
    line = []
    for a, b in edges:
        line += [V[a].tolist(), V[b].tolist(), [None, None, None]]
    return V, T, line


def workspace_figure(rds: list[dict]) -> dict | None:
    """Workspace surfaces, psi cubes and det A = 0 surfaces, one scene per robot."""
    have = [rd for rd in rds if rd["workspace"] is not None or rd["maps"] is not None]
    if not have:
        return None
    mm = 1000.0
    data = []
    n = len(have)
    lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
    psi = None
    for s, rd in enumerate(have):
        scene = "scene" if s == 0 else f"scene{s + 1}"
        name = _text(rd["name"])
        ws = rd["workspace"]
        if ws is not None:
            V, T = _workspace_surface(ws)
            V = V * mm
            if len(T):
                lo, hi = np.minimum(lo, V.min(0)), np.maximum(hi, V.max(0))
                data.append(_mesh(V, T, color=rd["colour"], opacity=0.35,
                                  name=f"{name}: workspace", legendgroup=f"{rd['key']}-ws",
                                  showlegend=True, hoverinfo="name", scene=scene))
            if ws["cube_side"] and ws["cube_centre"] is not None:
                psi = ws["psi"]
                CV, CT, line = _cube_mesh(np.asarray(ws["cube_centre"]) * mm,
                                          float(ws["cube_side"]) * mm)
                data.append(_mesh(CV, CT, color="#222222", opacity=0.18, flatshading=True,
                                  name=f"{name}: ψ cube, side {float(ws['cube_side']) * mm:.1f} mm",
                                  legendgroup=f"{rd['key']}-cube", showlegend=True,
                                  hoverinfo="name", scene=scene))
                L = np.array([[np.nan if v is None else v for v in p] for p in line], float)
                data.append(dict(type="scatter3d", mode="lines",
                                 line={"color": "#000000", "width": 3},
                                 legendgroup=f"{rd['key']}-cube", showlegend=False,
                                 hoverinfo="skip", name="cube edges", scene=scene, **_xyz(L)))
        if rd["maps"] is not None:
            V, T = _singularity_surface(rd["maps"])
            label = f"{name}: parallel singularity det A = 0"
            if len(T):
                data.append(_mesh(V * mm, T, color="#e0221a", opacity=0.6, name=label,
                                  legendgroup=f"{rd['key']}-sing", showlegend=True,
                                  hoverinfo="name", scene=scene))
            else:
                # an empty legend entry says the surface was looked for and not found
                data.append(dict(type="scatter3d", x=[None], y=[None], z=[None],
                                 mode="markers", marker={"color": "#e0221a"},
                                 name=label + " (none on the map grid)", showlegend=True,
                                 scene=scene))
    if not np.all(np.isfinite(lo)):
        return None
    c, h = 0.5 * (lo + hi), 0.55 * float(np.max(hi - lo))
    layout = {"height": 580, "margin": {"l": 0, "r": 0, "t": 30, "b": 0},
              "legend": {"orientation": "h", "y": 0.0, "yanchor": "top", "x": 0},
              "annotations": []}
    for s, rd in enumerate(have):
        key = "scene" if s == 0 else f"scene{s + 1}"
        layout[key] = {"domain": {"x": [s / n, (s + 1) / n - 0.01], "y": [0, 1]},
                       "aspectmode": "cube",
                       "camera": {"eye": {"x": -1.55, "y": -1.35, "z": 0.9}}}
        for i, a in enumerate("xyz"):
            layout[key][f"{a}axis"] = {"title": {"text": f"{a} (mm)"},
                                       "range": [float(c[i] - h), float(c[i] + h)]}
        layout["annotations"].append({"text": f"<b>{_text(rd['name'])}</b>", "showarrow": False,
                                      "x": (s + 0.5) / n, "y": 1.04, "xref": "paper",
                                      "yref": "paper", "font": {"color": rd["colour"]}})
    lo_psi, hi_psi = psi if psi else (None, None)
    psi_txt = (f"[ψ_min, ψ_max] = [{lo_psi:g}, {hi_psi:g}]" if lo_psi is not None
               and hi_psi is not None else "the ψ bounds")
    caption = ("Workspace of each robot (surface of the saved reachable grid, lightly smoothed, "
               f"as in the static figure), the largest cube whose every point has its velocity "
               f"transmission factors within {psi_txt}, and the parallel singularity surface "
               "det A = 0 (zero level of the saved map grid where the inverse geometric model "
               "is real). Click a legend entry to hide or show it; drag to turn (both views "
               "turn together), scroll to zoom.")
    return {"id": "workspace", "kind": "workspace", "title": "Workspace and singularity surfaces",
            "caption": caption, "figure": {"data": data, "layout": layout},
            "extra": {"scenes": n}}


_MAP_FIELDS = (("inverse_condition", "1/κ(J_h)"), ("psi_min", "ψ_min"), ("psi_max", "ψ_max"),
               ("detA", "det A"), ("detB", "det B"), ("distance", "distance (mm)"))


def maps_figure(rds: list[dict], max_nodes: int = MAX_MAP_NODES) -> dict | None:
    """The saved 3D map grids, cut into slices in the page (see ``interactive.js``)."""
    have = [rd for rd in rds if rd["maps"] is not None]
    if not have:
        return None
    robots = []
    for rd in have:
        m = rd["maps"]
        axes = [np.asarray(a, float) for a in m["axes"]]
        shape = tuple(len(a) for a in axes)
        stride = 1
        while np.prod([math.ceil(s / stride) for s in shape]) > max_nodes:
            stride += 1
        sl = (slice(None, None, stride),) * 3
        fields = {}
        for key, _label in _MAP_FIELDS:
            a = m["fields"].get(key)
            if a is None:
                continue
            a = a[sl]
            if key == "distance":
                a = a * 1000.0
            fields[key] = _packed(a)
        reach = m["reachable"][sl] if m["reachable"] is not None else None
        robots.append({"name": _text(rd["name"]), "colour": rd["colour"],
                       "axes": [_r(a[::stride] * 1000.0, 3) for a in axes],
                       "shape": [len(a[::stride]) for a in axes], "fields": fields,
                       "reachable": _packed(reach, "u1") if reach is not None else None,
                       "stride": stride})
    fields = [(k, lab) for k, lab in _MAP_FIELDS if all(k in r["fields"] for r in robots)]
    # colour ranges of each field over every robot (one scale for all)
    ranges = {}
    for k, _lab in fields:
        vals = np.concatenate([np.asarray(rd["maps"]["fields"][k], float).ravel()
                               for rd in have])
        vals = vals[np.isfinite(vals)] * (1000.0 if k == "distance" else 1.0)
        if k == "inverse_condition":
            ranges[k] = [0.0, 1.0]
        elif k in ("detA", "detB"):
            v = float(np.max(np.abs(vals))) if len(vals) else 1.0
            ranges[k] = [-v, v]
        elif k == "psi_max" and len(vals):
            ranges[k] = [float(np.min(vals)), float(np.percentile(vals, 98))]
        else:
            ranges[k] = [float(np.min(vals)), float(np.max(vals))] if len(vals) else [0, 1]
    caption = ("Maps on slices of the saved 3D grid, robots side by side on one colour scale: "
               "choose the quantity and the slice normal with the buttons, move the slice with "
               "the slider; hover a cell for its position, 1/κ, ψ_min, ψ_max, det A, det B and "
               "the distance to the nearest singular point. Cells where the inverse geometric "
               "model is not real are blank; \"not reachable\" in the hover: a stroke or joint "
               "limit is exceeded there. Drag to zoom, double-click to reset.")
    return {"id": "maps", "kind": "maps", "title": "Conditioning and singularity maps",
            "caption": caption, "figure": None,
            "extra": {"robots": robots, "fields": [list(f) for f in fields], "ranges": ranges}}


def actuator_kinds_of(description):
    """The actuator kinds of a saved robot description (:func:`workbench.reporting.report.
    actuator_kinds_of`: prismatic for a leg type not registered here)."""
    from workbench.robots.registry import leg_type

    out = []
    for t in (description or {}).get("kind") or ():
        try:
            out.append(leg_type(t).actuator_kind)
        except KeyError:
            out.append("prismatic")
    return tuple(out) or ("prismatic",) * 3


def dynamics_figure(rds: list[dict]) -> dict | None:
    """Driving force, power and work of every robot on one shared time axis."""
    have = [rd for rd in rds if rd["dynamics"] is not None and rd["dynamics"]["F"] is not None]
    if not have:
        return None
    rot = [any(k == "revolute" for k in actuator_kinds_of(rd.get("description"))) for rd in have]
    rows = [("F", "driving force F (N)" if not any(rot) else "driving torque τ (N·m)"
             if all(rot) else "driving force F (N), torque τ (N·m)")]
    if all(rd["dynamics"]["power"] is not None for rd in have):
        rows.append(("power", "power F q̇ (W)"))
    if all(rd["dynamics"]["energy"] is not None for rd in have):
        rows.append(("energy", "work ∫ F q̇ dt (J)"))
    nr = len(rows)
    data = []
    for rd in have:
        d = rd["dynamics"]
        t = d["t"] if d["t"] is not None else (rd["trajectory"] or {}).get("t")
        if t is None or len(t) != len(d["F"]):
            t = np.arange(len(d["F"]), dtype=float)
        tt = _r(t, 6)
        for r, (key, _lab) in enumerate(rows):
            Y = np.asarray(d[key], float)
            kinds = actuator_kinds_of(rd.get("description"))
            for a in range(3):
                unit = ("N·m" if kinds[a] == "revolute" else "N") if key == "F" else ""
                data.append(dict(type="scatter", mode="lines", x=tt, y=_r(Y[:, a], 4),
                                 line={"color": rd["colour"], "dash": _DASH[a], "width": 1.5},
                                 name=f"{_text(rd['name'])} · q{a + 1}"
                                      + (f" ({unit})" if unit and any(rot) else ""),
                                 legendgroup=f"{rd['key']}-q{a + 1}", showlegend=(r == 0),
                                 hovertemplate="%{y:.4g}", xaxis=f"x{r + 1 if r else ''}",
                                 yaxis=f"y{r + 1 if r else ''}"))
    gap = 0.04
    hrow = (1.0 - gap * (nr - 1)) / nr
    layout = {"height": 220 + 190 * nr, "hovermode": "x unified",
              "margin": {"l": 60, "r": 10, "t": 20, "b": 40},
              "legend": {"orientation": "h", "y": 1.02, "yanchor": "bottom", "x": 0}}
    for r, (_key, lab) in enumerate(rows):
        sfx = str(r + 1) if r else ""
        top = 1.0 - r * (hrow + gap)
        last = r == nr - 1
        layout[f"xaxis{sfx}"] = {"anchor": f"y{sfx}", "domain": [0.0, 1.0],
                                 "showticklabels": last,
                                 "title": {"text": "time t (s)" if last else ""}}
        if r:
            layout[f"xaxis{sfx}"]["matches"] = "x"
        layout[f"yaxis{sfx}"] = {"anchor": f"x{sfx}", "domain": [max(0.0, top - hrow), top],
                                 "title": {"text": lab}}
    caption = ("Driving force, power and work of each actuator (solid q1, dashed q2, dotted q3; "
               "one colour per robot) on one time axis: drag to zoom (every row follows), "
               "double-click to reset, click a legend entry to hide a curve.")
    return {"id": "dynamics", "kind": "dynamics", "title": "Driving forces, power and work",
            "caption": caption, "figure": {"data": data, "layout": layout},
            "extra": {"rows": [k for k, _ in rows]}}


def stiffness_figure(rds: list[dict]) -> dict | None:
    """The stiffness analysis' slices: deflection under the load and lowest natural frequency
    (log10, one colour scale per quantity), a row per robot and a column per slice, and the
    lowest frequency along the trajectory."""
    have = [rd for rd in rds if rd.get("stiffness") is not None]
    if not have:
        return None
    qty = (("slice_deflection", 1000.0, "log10 deflection (mm)", "dcol"),
           ("slice_f1", 1.0, "log10 f1 (Hz)", "fcol"))
    nr = len(have)
    data, layout = [], {"height": 260 * nr * 2 + 300, "margin": {"l": 60, "r": 10, "t": 30,
                                                                  "b": 40},
                        "showlegend": True, "legend": {"orientation": "h", "y": -0.03}}
    rows = 2 * nr + 1
    gap = 0.1 / nr
    notes = []
    h = (1.0 - gap * (rows - 1)) / rows
    ranges = {}
    for name, scale, _lab, cax in qty:
        vals = np.concatenate([np.asarray(rd["stiffness"][name], float).ravel() * scale
                               for rd in have if name in rd["stiffness"]])
        vals = np.log10(vals[np.isfinite(vals) & (vals > 0)]) if len(vals) else vals
        ranges[cax] = [float(vals.min()), float(vals.max())] if len(vals) else [0.0, 1.0]
    ax = 0
    for qi, (name, scale, lab, cax) in enumerate(qty):
        for ri, rd in enumerate(have):
            s = rd["stiffness"]
            if name not in s:
                continue
            row = qi * nr + ri
            top = 1.0 - row * (h + gap)
            c = s.get("centre")
            u = s["slice_u"]
            for a in range(3):
                ax += 1
                sfx = str(ax) if ax > 1 else ""
                i, k = (a + 1) % 3, (a + 2) % 3
                U = (u + (c[i] if c else 0.0)) * 1000.0
                V = (u + (c[k] if c else 0.0)) * 1000.0
                with np.errstate(divide="ignore", invalid="ignore"):
                    Z = np.log10(np.where(s[name][a] > 0, s[name][a] * scale, np.nan)).T
                data.append(dict(type="heatmap", x=_r(U, 2), y=_r(V, 2), z=_r(Z, 4),
                                 coloraxis="coloraxis" if cax == "dcol" else "coloraxis2",
                                 xaxis=f"x{sfx}", yaxis=f"y{sfx}",
                                 name=_text(rd["name"]),
                                 hovertemplate=(f"{_text(rd['name'])}<br>{'xyz'[i]} %{{x}} mm, "
                                                f"{'xyz'[k]} %{{y}} mm<br>{lab} %{{z}}"
                                                "<extra></extra>")))
                layout[f"xaxis{sfx}"] = {"anchor": f"y{sfx}",
                                         "domain": [a / 3 + 0.02, (a + 1) / 3 - 0.04],
                                         # a column's axis is the same on every row
                                         "title": {"text": f"{'xyz'[i]} (mm)"
                                                   if row == 2 * nr - 1 else ""}}
                at = f"{'xyz'[a]} = {c[a] * 1000:.1f} mm" if c else f"{'xyz'[a]}: centre"
                layout[f"yaxis{sfx}"] = {"anchor": f"x{sfx}", "domain": [top - h, top],
                                         "title": {"text": f"{'xyz'[k]} (mm)"}}
                notes.append({"text": f"{_text(rd['name'])}: {at}", "showarrow": False,
                              "xref": f"x{sfx} domain", "yref": f"y{sfx} domain", "x": 0.5,
                              "y": 1.0, "xanchor": "center", "yanchor": "bottom",
                              "font": {"color": rd["colour"], "size": 12}})
    for cax, (lo, hi), (_n, _s, lab, _c), y in zip(("coloraxis", "coloraxis2"),
                                                    (ranges["dcol"], ranges["fcol"]), qty,
                                                    (1.0 - nr * (h + gap) / 2,
                                                     1.0 - nr * (h + gap) * 1.5)):
        layout[cax] = {"cmin": lo, "cmax": hi, "colorscale": "Viridis",
                       "colorbar": {"title": {"text": lab}, "len": 0.9 * nr * h, "y": y}}
    ax += 1
    sfx = str(ax)
    for rd in have:
        s = rd["stiffness"]
        if "trajectory_f" in s and "trajectory_t" in s:
            data.append(dict(type="scatter", mode="lines", x=_r(s["trajectory_t"], 6),
                             y=_r(s["trajectory_f"][:, 0], 3), name=_text(rd["name"]),
                             line={"color": rd["colour"], "width": 1.8}, xaxis=f"x{sfx}",
                             yaxis=f"y{sfx}", hovertemplate="f1 %{y:.4g} Hz<extra></extra>"))
    layout[f"xaxis{sfx}"] = {"anchor": f"y{sfx}", "domain": [0.0, 1.0],
                             "title": {"text": "time t (s)"}}
    layout[f"yaxis{sfx}"] = {"anchor": f"x{sfx}", "domain": [0.0, h], "type": "log",
                             "title": {"text": "f1 along the trajectory (Hz)"}}
    layout["annotations"] = notes
    load = have[0]["stiffness"].get("load", 100.0)
    caption = (f"Deflection of the platform point under {load:g} N in the worst direction and "
               "the lowest natural frequency on the three slices through each robot's ψ-cube "
               "centre (log10 of mm and of Hz, one colour scale per quantity for every robot; "
               "hover a cell for its value), and the lowest frequency along the trajectory "
               "(log axis). Drag to zoom, double-click to reset.")
    return {"id": "stiffness", "kind": "plain", "title": "Stiffness and natural frequencies",
            "caption": caption, "figure": {"data": data, "layout": layout}, "extra": {}}


# --- the template's context --------------------------------------------------------------------
def _json_for_script(obj) -> str:
    """JSON safe inside ``<script type="application/json">`` (no ``<``, ``>``, ``&`` left)."""
    s = json.dumps(_nan_to_none(obj) if isinstance(obj, list) else obj,
                   separators=(",", ":"), ensure_ascii=False, allow_nan=False,
                   default=_json_default)
    return s.replace("<", "\\u003c").replace(">", "\\u003e").replace("&", "\\u0026")


def _json_default(o):
    if isinstance(o, np.ndarray):
        return _nan_to_none(o.tolist())
    if isinstance(o, np.generic):
        return o.item()
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def interactive_figures(results: dict, arrays: dict) -> list[dict]:
    """Every interactive figure of a results folder's contents (see the module doc)."""
    rds = saved_data(results, arrays)
    figs = []
    for i, rd in enumerate(rds):
        f = robot_figure(rd, i)
        if f is not None:
            figs.append(f)
    for fn in (workspace_figure, maps_figure, dynamics_figure, stiffness_figure):
        f = fn(rds)
        if f is not None:
            figs.append(f)
    return figs


@functools.lru_cache(maxsize=1)
def _plotly_js() -> str:
    """plotly.js (4.8 MB), read and checked once per process."""
    import plotly.offline

    js = plotly.offline.get_plotlyjs()
    if "</script" in js.lower():   # never seen; it would end the script element early
        js = js.replace("</script", "<\\/script").replace("</SCRIPT", "<\\/SCRIPT")
    return js


def context(results: dict, arrays: dict) -> dict:
    """The ``interactive`` variable of the report template (``interactive.html.j2``).

    Returns
    -------
    dict
        ``figures``: list of ``{"id", "kind", "title", "caption", "data"}`` (``data``: the
        figure and its extras as script-safe JSON), ``plotly_js``, ``driver_js`` (Markup),
        ``warnings``.
    """
    from markupsafe import Markup
    import plotly
    import plotly.offline

    warnings: list[str] = []
    try:
        figs = interactive_figures(results, arrays)
    except Exception as exc:  # the static report must survive a failing interactive figure
        figs = []
        warnings.append(f"interactive figures skipped ({type(exc).__name__}: {exc})")
    out = []
    for f in figs:
        payload = {"kind": f["kind"], "figure": f["figure"], "extra": f["extra"]}
        out.append({"id": f["id"], "kind": f["kind"], "title": f["title"],
                    "caption": f["caption"], "data": Markup(_json_for_script(payload))})
    return {"figures": out, "plotly_js": Markup(_plotly_js()), "plotly_version": plotly.__version__,
            "driver_js": Markup(_JS.read_text(encoding="utf-8")), "warnings": warnings}
