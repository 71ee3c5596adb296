"""URDF model of a parallel robot: the kinematic tree, exact inertias, loop closures in a side file.

URDF describes trees only, so the model is split in two files:

* ``<name>.urdf``: the tree. From a fixed ``base`` link, each leg's actuated prismatic joint
  ``q_L`` carries ``slider_L``; a PRPaR leg continues with ``proximal_L`` (joint ``phi2L`` about f),
  both parallelogram bars ``bar1_L`` / ``bar2_L`` (joints ``phi3L`` / ``phi3L_bar2``) and
  ``distal_L`` (carried by ``bar1_L``); a PRRR leg with ``link3_L`` and ``link4_L``. The platform
  hangs on the last link of leg ``robot.PLATFORM_LEG`` by that leg's last revolute joint (``psi_L``)
  and the payload is fixed to the platform. Every link has exactly the mass, centre of mass and
  inertia of ``robot.bodies`` (the body frames of :mod:`workbench.robots.legs`), plus simple
  boxes and cylinders as visual and collision shapes (one colour per leg).
* ``<name>.closures.json``: what URDF cannot hold. Point-to-point constraints closing each
  parallelogram (end of ``bar2_L`` on ``distal_L``) and, for every leg that does not carry the
  platform, two point-to-point constraints at ``C_L +- d h_L`` on the leg's last revolute axis
  ``h_L`` (f for PRPaR, e for PRRR), i.e. that revolute joint. One point per leg would leave the
  platform free to turn about the carrying leg's last axis. It also holds the map from leg
  coordinates to URDF joint values and the reference pose.

URDF zero configuration = the reference pose (default P = 0), so a URDF viewer shows the robot
assembled. Joint values are ``M (theta - theta0)`` with the 0/+-1 matrix ``M`` of the side file.

Link frames equal body frames except where the joint axis does not pass through the body frame
origin: the bars (link frame at the slider-side pivot, ``+l4`` along the bar from the body frame)
and the platform (link frame at ``C_a`` with the leg frame's axes). The URDF inertials are the
body data expressed in link frames; :func:`link_from_body` gives those constant transforms.

Massless bodies: PyBullet needs a positive mass and inertia on every moving link, and its
iterative constraint solver converges badly when the loops are made of nearly massless links
(measured on the Orthoglide with massless legs: at 1e-5 kg the loop gaps reach 1 cm; at 1e-3 kg
with 1000 solver iterations they stay below 5e-6 m). So bodies with ``mass < MIN_MASS`` get
``MIN_MASS`` = 1e-3 kg and principal inertias below ``MIN_INERTIA`` = 1e-8 kg m^2 are raised to
it. For the massless-leg Orthoglide (12 such bodies) that changes the closed-form forces by about
0.5 % of the peak force, which ``tests/test_pybullet.py`` measures and reports; the bundled
robots have no massless body, so nothing is changed for them.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from xml.sax.saxutils import escape

import numpy as np

from workbench.fileio import write_atomic

#: mass given to a massless body in the simulator, kg
MIN_MASS = 1e-3
#: smallest principal inertia given to a body in the simulator, kg m^2
MIN_INERTIA = 1e-8

LEG_COLOURS = {"a": (0.85, 0.25, 0.20, 1.0), "b": (0.20, 0.65, 0.25, 1.0),
               "c": (0.20, 0.40, 0.85, 1.0)}
GREY = (0.55, 0.55, 0.58, 1.0)
DARK = (0.25, 0.25, 0.28, 1.0)
GOLD = (0.90, 0.70, 0.15, 1.0)


# --- small rigid-transform helpers (R (3, 3), p (3,)) -------------------------------------
def _compose(A, B):
    return A[0] @ B[0], A[0] @ B[1] + A[1]


def _inverse(A):
    return A[0].T, -A[0].T @ A[1]


def _rpy(R):
    """URDF roll-pitch-yaw (fixed axes x, y, z: R = Rz(yaw) Ry(pitch) Rx(roll))."""
    pitch = math.asin(max(-1.0, min(1.0, -R[2, 0])))
    if abs(math.cos(pitch)) > 1e-9:
        roll = math.atan2(R[2, 1], R[2, 2])
        yaw = math.atan2(R[1, 0], R[0, 0])
    else:  # gimbal lock: put everything in yaw
        roll = 0.0
        yaw = math.atan2(-R[0, 1], R[1, 1])
    return roll, pitch, yaw


def _fmt(v):
    return " ".join(repr(float(x)) for x in v)


def _origin(X):
    return f'<origin xyz="{_fmt(X[1])}" rpy="{_fmt(_rpy(X[0]))}"/>'


_ALONG_X = np.array([[0.0, 0, 1], [0, 1, 0], [-1, 0, 0]])   # cylinder z -> x
_ALONG_Y = np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])   # cylinder z -> y


def _segment_rotation(d):
    """Rotation taking z to the unit vector d."""
    d = d / np.linalg.norm(d)
    z = np.array([0.0, 0, 1])
    v = np.cross(z, d)
    c = float(z @ d)
    if np.linalg.norm(v) < 1e-12:
        return np.eye(3) if c > 0 else np.diag([1.0, -1, -1])
    K = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    return np.eye(3) + K + K @ K / (1 + c)


# --- the model ------------------------------------------------------------------------------
def reference_theta(robot, P_ref=None):
    """Leg coordinates at the reference pose (the URDF zero configuration).

    Parameters
    ----------
    robot : ParallelRobot
    P_ref : array-like, shape (3,), optional
        Platform position, m (default the origin).

    Returns
    -------
    theta0 : ndarray, shape (9,)
    """
    P = np.zeros((1, 3)) if P_ref is None else np.asarray(P_ref, float).reshape(1, 3)
    theta, ok = robot.joint_coordinates(P)
    if not ok[0]:
        raise ValueError(f"reference pose {P[0].tolist()} m is not reachable")
    return theta[0]


def link_from_body(robot, body):
    """Constant transform from a body frame to its URDF link frame, ``X_body_link``.

    Returns
    -------
    R : ndarray, shape (3, 3)
    p : ndarray, shape (3,)
        Link frame axes and origin in body-frame coordinates.
    """
    if body.startswith("bar"):
        leg = robot.legs["abc".index(body[-1])]
        return np.eye(3), np.array([leg.l4, 0.0, 0.0])
    if body.startswith("distal"):
        leg = robot.legs["abc".index(body[-1])]
        return np.eye(3), np.array([0.0, 0.5 * leg.w, 0.0])
    if body == "platform":
        leg = robot.legs[robot.PLATFORM_LEG]
        return leg.E.copy(), leg.c
    return np.eye(3), np.zeros(3)


def link_frames(robot, theta):
    """World poses of every URDF link frame.

    Parameters
    ----------
    theta : ndarray, shape (N, 9)

    Returns
    -------
    dict of str to (R (N, 3, 3), origin (N, 3))
    """
    out = {}
    for name, (R, o) in robot.body_frames(theta).items():
        Rl, pl = link_from_body(robot, name)
        out[name] = (R @ Rl, o + R @ pl)
    return out


def model_spec(robot, P_ref=None, hinge_half_length=None):
    """Everything the URDF and the simulator need, as plain data.

    Returns
    -------
    dict
        ``links`` (name -> dict with ``body``, ``leg``, world pose at the reference), ``joints``
        (list, tree order: name, type, parent, child, origin (R, p), axis, ``row`` (9,) so that
        value = row . (theta - theta0)), ``closures`` (list of dict: name, kind, parent link,
        child link, pivots in each link frame), ``theta0`` (9,).
    """
    theta0 = reference_theta(robot, P_ref)
    frames = link_frames(robot, theta0[None])
    X0 = {k: (R[0], o[0]) for k, (R, o) in frames.items()}
    X0["base"] = (np.eye(3), np.zeros(3))
    joints, closures = [], []

    def joint(name, jtype, parent, child, axis, coeffs=None):
        row = np.zeros(9)
        for idx, c in (coeffs or {}).items():
            row[idx] = c
        origin = _compose(_inverse(X0[parent]), X0[child])
        joints.append({"name": name, "type": jtype, "parent": parent, "child": child,
                       "origin": origin, "axis": np.asarray(axis, float), "row": row})

    def local_point(link, p_world):
        R, o = X0[link]
        return R.T @ (p_world - o)

    pl = robot.PLATFORM_LEG
    if hinge_half_length is None:
        hinge_half_length = 0.5 * float(robot.geometry.get("parallelogram_width", 0.05))
    for i, leg in enumerate(robot.legs):
        L = leg.label
        k = 3 * i
        joint(f"q_{L}", "prismatic", "base", f"slider_{L}", (1, 0, 0), {k: 1})
        if leg.type_name == "PRPaR":
            joint(f"phi2{L}", "revolute", f"slider_{L}", f"proximal_{L}", (0, 1, 0), {k + 1: 1})
            joint(f"phi3{L}", "revolute", f"proximal_{L}", f"bar1_{L}", (0, 0, 1), {k + 2: 1})
            joint(f"phi3{L}_bar2", "revolute", f"proximal_{L}", f"bar2_{L}", (0, 0, 1), {k + 2: 1})
            joint(f"phi3{L}_distal", "revolute", f"bar1_{L}", f"distal_{L}", (0, 0, -1), {k + 2: 1})
            end, axis_local, end_coeffs = f"distal_{L}", (0, -1, 0), {k + 1: 1}
            # parallelogram closure: far end of bar 2 (C - w/2 f) on the distal link
            C = leg.point(theta0[None, k:k + 3])[0] + leg.c
            pw = C - 0.5 * leg.w * leg.f
            closures.append({"name": f"parallelogram_{L}", "kind": "point2point",
                             "parent": f"bar2_{L}", "child": f"distal_{L}",
                             "parent_pivot": local_point(f"bar2_{L}", pw),
                             "child_pivot": local_point(f"distal_{L}", pw),
                             "why": "closes the parallelogram: bar 2 meets the distal link"})
            hinge = leg.f
        elif leg.type_name == "PRRR":
            joint(f"phi2{L}", "revolute", f"slider_{L}", f"link3_{L}", (1, 0, 0), {k + 1: 1})
            joint(f"phi3{L}", "revolute", f"link3_{L}", f"link4_{L}", (1, 0, 0), {k + 2: 1})
            end, axis_local, end_coeffs = f"link4_{L}", (-1, 0, 0), {k + 1: 1, k + 2: 1}
            hinge = leg.e
        else:  # pragma: no cover - new leg types must add their tree here
            raise NotImplementedError(f"no URDF tree for leg type {leg.type_name!r}")
        if i == pl:
            joint(f"psi_{L}", "revolute", end, "platform", axis_local, end_coeffs)
        else:
            Cw = robot.legs[pl].point(theta0[None, 3 * pl:3 * pl + 3])[0] + leg.c
            for sgn, tag in ((1.0, "p"), (-1.0, "m")):
                pw = Cw + sgn * hinge_half_length * hinge
                closures.append({"name": f"platform_{L}_{tag}", "kind": "point2point",
                                 "parent": end, "child": "platform",
                                 "parent_pivot": local_point(end, pw),
                                 "child_pivot": local_point("platform", pw),
                                 "why": (f"leg {L} meets the platform: with its twin at the other "
                                         f"end of the hinge axis it is the last revolute joint")})
    joint("payload_fixed", "fixed", "platform", "payload", (1, 0, 0))
    return {"joints": joints, "closures": closures, "theta0": theta0, "X0": X0,
            "hinge_half_length": hinge_half_length}


def joint_map(spec):
    """Matrix M (n_joints, 9) and names of the non-fixed URDF joints: value = M (theta - theta0)."""
    js = [j for j in spec["joints"] if j["type"] != "fixed"]
    return [j["name"] for j in js], np.array([j["row"] for j in js])


def simulated_inertia(body_inertia):
    """(mass, com, inertia) given to the simulator: the description, floored for massless parts.

    Returns
    -------
    mass : float
    com : ndarray, shape (3,)
    inertia : ndarray, shape (3, 3)
        Body frame, about the centre of mass.
    """
    m = max(float(body_inertia.mass), MIN_MASS)
    I = np.array(body_inertia.inertia, float)
    w, V = np.linalg.eigh(0.5 * (I + I.T))
    if np.any(w < MIN_INERTIA):
        I = V @ np.diag(np.maximum(w, MIN_INERTIA)) @ V.T
    return m, np.array(body_inertia.com, float), I


def link_inertial(robot, body):
    """URDF inertial of a link: mass, com and inertia in link-frame coordinates."""
    m, com, I = simulated_inertia(robot.bodies[body])
    Rl, pl = link_from_body(robot, body)
    return m, Rl.T @ (com - pl), Rl.T @ I @ Rl


# --- shapes -----------------------------------------------------------------------------------
def _shapes(robot, spec):
    """Visual shapes per link: list of (kind, size, X_link_shape, rgba). Cylinders along z.

    Shapes are laid out in body frames (see :mod:`workbench.robots.legs`), then moved to the
    link frames.
    """
    body = {name: [] for name in list(spec["X0"])}
    for i, leg in enumerate(robot.legs):
        L, col = leg.label, LEG_COLOURS.get(leg.label, GREY)
        # the rail (fixed, on the base): along e over the stroke, through the slider axis
        lo, hi = robot.strokes[i]
        B_lo = leg.slider_position(np.array([lo]))[0]
        B_hi = leg.slider_position(np.array([hi]))[0]
        mid, length = 0.5 * (B_lo + B_hi), float(np.linalg.norm(B_hi - B_lo)) + 0.12
        body["base"].append(("box", (length, 0.016, 0.016), (leg.E, mid), DARK))
        body[f"slider_{L}"].append(("box", (0.09, 0.05, 0.05), (np.eye(3), np.zeros(3)), col))
        if leg.type_name == "PRPaR":
            w, l4 = leg.w, leg.l4
            for b in ("proximal", "distal"):
                body[f"{b}_{L}"].append(("cylinder", (0.007, w + 0.014),
                                         (_ALONG_Y, np.zeros(3)), GREY))
            for b in ("bar1", "bar2"):
                body[f"{b}_{L}"].append(("cylinder", (0.006, l4),
                                         (_ALONG_X, np.array([0.5 * l4, 0, 0])), col))
        else:
            for b, ln in (("link3", leg.l3), ("link4", leg.l4)):
                body[f"{b}_{L}"].append(("box", (0.02, ln, 0.014),
                                         (np.eye(3), np.array([0.0, 0.5 * ln, 0.0])), col))
                body[f"{b}_{L}"].append(("cylinder", (0.014, 0.03), (_ALONG_X, np.zeros(3)), GREY))
    # platform (body frame at P, world axes): a block plus a rod to each attachment C_L = P + r e_L
    body["platform"].append(("box", (0.05, 0.05, 0.05), (np.eye(3), np.zeros(3)), GOLD))
    for leg in robot.legs:
        r = float(np.linalg.norm(leg.c))
        if r > 1e-6:
            body["platform"].append(("cylinder", (0.008, r),
                                     (_segment_rotation(leg.c / r), 0.5 * leg.c), GOLD))
    body["payload"].append(("cylinder", (0.01, 0.06), (np.eye(3), np.array([0, 0, -0.05])), DARK))
    out = {}
    for name, items in body.items():
        X_lb = _inverse(link_from_body(robot, name)) if name != "base" else (np.eye(3), np.zeros(3))
        out[name] = [(k, size, _compose(X_lb, X), rgba) for k, size, X, rgba in items]
    return out


def _shape_xml(kind, size, X, rgba, tag, name):
    geom = (f'<box size="{_fmt(size)}"/>' if kind == "box"
            else f'<cylinder radius="{size[0]:.6g}" length="{size[1]:.6g}"/>')
    mat = (f'<material name="{name}"><color rgba="{_fmt(rgba)}"/></material>'
           if tag == "visual" else "")
    return f"    <{tag}>{_origin(X)}<geometry>{geom}</geometry>{mat}</{tag}>"


def urdf_string(robot, P_ref=None, collisions=True):
    """The URDF text of the robot's kinematic tree (see the module docstring).

    Parameters
    ----------
    robot : ParallelRobot
    P_ref : array-like, shape (3,), optional
        Reference pose = URDF zero configuration (default the origin).
    collisions : bool
        Also write collision shapes (same boxes and cylinders as the visuals).

    Returns
    -------
    str
    """
    spec = model_spec(robot, P_ref)
    shapes = _shapes(robot, spec)
    name = escape(robot.name, {'"': "&quot;"})
    lines = ['<?xml version="1.0"?>',
             f'<!-- {escape(robot.name)} ({escape(robot.kind)}) written by workbench export-urdf.',
             '     URDF holds the kinematic tree only: the loop closures (parallelograms, the legs',
             '     that meet the platform) are in the .closures.json side file next to this one.',
             '     Zero joint values = the reference pose of the side file. SI units. -->',
             f'<robot name="{name}">']
    order = ["base"] + [j["child"] for j in spec["joints"]]
    for link in order:
        lines.append(f'  <link name="{link}">')
        if link == "base":
            lines.append('    <inertial><mass value="0"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" '
                         'iyz="0" izz="0"/></inertial>')
        else:
            m, c, I = link_inertial(robot, link)
            lines.append(f'    <inertial><origin xyz="{_fmt(c)}" rpy="0 0 0"/><mass value="{m:.12g}"/>'
                         f'<inertia ixx="{I[0, 0]:.12g}" ixy="{I[0, 1]:.12g}" ixz="{I[0, 2]:.12g}" '
                         f'iyy="{I[1, 1]:.12g}" iyz="{I[1, 2]:.12g}" izz="{I[2, 2]:.12g}"/></inertial>')
        for k, (kind, size, X, rgba) in enumerate(shapes.get(link, [])):
            lines.append(_shape_xml(kind, size, X, rgba, "visual", f"{link}_{k}"))
            if collisions:
                lines.append(_shape_xml(kind, size, X, rgba, "collision", f"{link}_{k}"))
        lines.append("  </link>")
    strokes = {f"q_{leg.label}": robot.strokes[i] for i, leg in enumerate(robot.legs)}
    theta0 = spec["theta0"]
    for j in spec["joints"]:
        jt = "continuous" if j["type"] == "revolute" else j["type"]
        lines.append(f'  <joint name="{j["name"]}" type="{jt}">')
        lines.append(f'    <parent link="{j["parent"]}"/><child link="{j["child"]}"/>{_origin(j["origin"])}')
        if j["type"] != "fixed":
            lines.append(f'    <axis xyz="{_fmt(j["axis"])}"/>')
        if j["type"] == "prismatic":
            q0 = float(j["row"] @ theta0)
            lo, hi = strokes[j["name"]]
            lines.append(f'    <limit lower="{lo - q0 - 0.05:.12g}" upper="{hi - q0 + 0.05:.12g}" '
                         f'effort="10000" velocity="10"/>')
        lines.append('    <dynamics damping="0" friction="0"/>')
        lines.append("  </joint>")
    lines.append("</robot>")
    return "\n".join(lines) + "\n"


def closures_dict(robot, P_ref=None):
    """The loop-closure side file's content (JSON-serialisable)."""
    spec = model_spec(robot, P_ref)
    names, M = joint_map(spec)
    return {
        "schema_version": 1,
        "robot": robot.name,
        "kind": robot.kind,
        "note": ("URDF cannot describe closed kinematic loops. Add these constraints in the "
                 "simulator (PyBullet: createConstraint(body, parent_link, body, child_link, "
                 "JOINT_POINT2POINT, [0, 0, 0], pivot_parent, pivot_child) with pivots converted "
                 "from link frames to centre-of-mass frames) after putting the joints at the "
                 "values of a closed configuration: joint = M (theta - theta0)."),
        "units": "m, rad",
        "reference_pose": {"P": robot.legs[robot.PLATFORM_LEG].point(
            spec["theta0"][None, 3 * robot.PLATFORM_LEG:3 * robot.PLATFORM_LEG + 3])[0].tolist(),
            "theta0": spec["theta0"].tolist(), "theta_names": list(robot.joint_names)},
        "joint_map": {n: {tn: float(c) for tn, c in zip(robot.joint_names, row) if c != 0}
                      for n, row in zip(names, M)},
        "joint_map_note": "URDF joint value = sum of coefficient * (theta - theta0) over the listed leg coordinates",
        "hinge_half_length": spec["hinge_half_length"],
        "constraints": [{"name": c["name"], "type": c["kind"], "parent_link": c["parent"],
                         "child_link": c["child"],
                         "parent_pivot": [float(x) for x in c["parent_pivot"]],
                         "child_pivot": [float(x) for x in c["child_pivot"]],
                         "frame": "link frame (URDF), not the centre-of-mass frame",
                         "why": c["why"]} for c in spec["closures"]],
    }


def _slug(name):
    s = "".join(ch if ch.isalnum() or ch in "-_" else "-" for ch in name.lower()).strip("-")
    return s or "robot"


def write_urdf(robot, out_dir, P_ref=None):
    """Write ``<slug>.urdf`` and ``<slug>.closures.json`` into ``out_dir``.

    Parameters
    ----------
    robot : ParallelRobot
    out_dir : str or Path
        Created if missing.
    P_ref : array-like, shape (3,), optional
        Reference pose (URDF zero), m.

    Returns
    -------
    urdf_path, closures_path : Path
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    slug = _slug(robot.name)
    urdf_path = out / f"{slug}.urdf"
    closures_path = out / f"{slug}.closures.json"
    write_atomic(urdf_path, urdf_string(robot, P_ref))
    write_atomic(closures_path, json.dumps(closures_dict(robot, P_ref), indent=2) + "\n")
    return urdf_path, closures_path
