"""The same structure as a 3D frame model in PyNiteFEA, an independent check of the VJM
compliance (:mod:`workbench.analysis.stiffness`) at sample poses.

The frame model is built from each leg's declared chain at the pose (the walker's joint frames
and axes), not from the VJM's Jacobians: every distinct point of a body (the joint it hangs on,
its children's joints, closure and platform points) is a node; a link is one Euler-Bernoulli
beam member (PyNite's 12 x 12 member, the same beam theory as the VJM's springs) of its
material and section from its joint to its tip, the points of the tip's cross-section off its
axis (a Delta's two elbows either side of the upper arm's end) on rigid arms from the tip, as
the VJM has them; every other body is a star of members from the joint it hangs on, ``RIGID``
times stiffer than the stiffest link; the platform is a star from P to the legs' joints C.

A link member's section is oriented as the robot file declares it (:func:`link_member`): its
local y is turned onto the link's body axis ``b = (axis + 1) % 3`` and PyNite's ``Iy, Iz``
(second moments about the local y and z) are the section's ``I_b, I_c``, so that a box's
width lies along ``b`` and its height along ``c`` (:mod:`workbench.robots.elastic`), as in the
VJM's cantilever. (Before, a link member kept PyNite's default roll, or the roll of its first
joint release, with ``I_b, I_c`` as ``Iy, Iz``: right for the round sections only; the
Delta's 10 x 20 mm upper arms differ by 0.25 to 0.44 with PyNite's default roll, by 0.35 to
0.92 with the section turned by 90 degrees. tests/test_stiffness.py checks both models against
a cantilever's deflections by hand.)

Joints are member end releases in the member's local axes: a link member keeps its section's
roll (its joint axes are body axes of the link, hence local axes of the member), any other
member is turned about its axis so that its local z is the first joint axis released on it.
A revolute joint releases the moment about its axis on the one member of the child body that
starts at the joint or, when the child has several there, on the member of the parent side
that ends there; a point closure releases all three moments, and so does a spherical joint,
on the member of its child that starts there (a bar between two balls is then a two-force
member, released in torsion at one end only: it carries no torsion all the same, and PyNite
cannot condense both); a universal joint is its two revolute joints at one centre, each
released on the member on its side of the node (the moment about the third axis passes, as
through a Cardan joint). The actuated
joint is a member from a fixed node a metre behind the joint along its axis: for a prismatic
actuator (the rail) of axial stiffness ``E A / L = k_actuator`` (N/m), for a revolute one (a
Delta's motor and gearbox) of torsional stiffness ``G J / L = k_actuator`` (N m/rad) about the
actuator axis; rigid otherwise. Six unit loads at P give the 6 x 6 compliance.

What differs from the VJM, and by how much (:func:`agreement`: each block relative to the
largest entry of its kind), two shares pulling in opposite directions with ``RIGID``:

* the rigid bodies are ``RIGID = 1e4`` times stiffer than the stiffest link instead of rigid:
  their compliance adds a share falling tenfold per decade of RIGID (measured on the linear
  delta at RIGID = 1e3, 1e4, 1e5: 2.4e-3, 2.4e-4, 2.4e-5; the Orthoglide and the 3-PUU alike);
* the frame model's solve rounds with member stiffnesses that far apart (a stiffness matrix,
  where the VJM solves in compliance form), a share rising with RIGID: the Delta (a rotary
  actuator of 1e4 N m/rad behind rigid members) differs by 8e-5, 1.4e-4, 1.3e-3 at RIGID = 1e3,
  1e4, 1e5, as large as the frame model's own asymmetry (its compliance is symmetric in exact
  arithmetic: 1.9e-5, 8.5e-5, 1.5e-3 at a Delta pose), the 2PRRR+1PRPaR and 3PRRR likewise.

RIGID = 1e4 keeps both small: measured differences 7e-7 to 2.4e-4 over the seven bundled
robots at the five poses of the test (the Delta 5e-5 to 1.4e-4, the linear delta 1.9e-4 to
2.4e-4). The check's tolerance is 1e-3 (:data:`TOLERANCE`), four times the largest, a margin
for poses other than those five; a modelling error shows far above it (the Delta's box
section turned by 90 degrees: 0.35 to 0.92; a P-U-U leg for a P-S-U one, the ball passing
torsion: 0.01 to 0.2).
"""

from __future__ import annotations

import math

import numpy as np

from workbench.robots.chain import vector

#: stiffness ratio of the members of rigid bodies over the stiffest link
RIGID = 1e4
#: relative agreement of the VJM and the frame model's compliance (see the module docstring)
TOLERANCE = 1e-3
_GROUND = 1.0                      # m: length of the actuator member behind the slider


class NotModelled(ValueError):
    """The frame model has no element for a part of this robot (one line: which and why)."""


def check_modelled(model_vjm) -> None:
    """Raise :class:`NotModelled` unless every leg's actuated joint is on the rail, prismatic
    or revolute, and its passive joints are revolute, universal or spherical (what the frame
    model's actuator member and end releases represent)."""
    for lm in model_vjm.legs:
        for j in lm.base_chain.joints:
            if j.name == lm.actuated_joint:
                if j.type not in ("prismatic", "revolute") or j.parent != "rail":
                    raise NotModelled(f"leg {lm.leg.label}: the frame model drives a prismatic "
                                      f"or revolute joint on the rail only, not a {j.type} "
                                      f"actuator on {j.parent} ({j.name})")
            elif j.type not in ("revolute", "universal", "spherical"):
                raise NotModelled(f"leg {lm.leg.label}: the frame model has revolute, "
                                  f"universal and spherical passive joints only, not the "
                                  f"{j.type} joint {j.name}")


def _dircos(model, name):
    return np.array(model.members[name].T()[:3, :3])


def roll_member(fe, name, axis, local):
    """Turn the member ``name`` of the PyNite model ``fe`` about its own axis so that its local
    axis ``local`` (1: y, 2: z) is the part of ``axis`` (3,) across the member (nothing when
    ``axis`` is along it). PyNite's rotation is measured from its default local axes."""
    fe.members[name].rotation = 0.0
    D = _dircos(fe, name)
    x = D[0]
    a = np.asarray(axis, dtype=float)
    aperp = a - (a @ x) * x
    if np.linalg.norm(aperp) <= 1e-9 * np.linalg.norm(a):
        return
    aperp /= np.linalg.norm(aperp)
    fe.members[name].rotation = math.degrees(math.atan2(np.cross(D[local], aperp) @ x,
                                                        D[local] @ aperp))


def link_member(fe, name, i, j, el, R):
    """Add the link member ``name`` from node i to node j of the PyNite model ``fe``, of the
    material and section of its :class:`~workbench.robots.elastic.LinkElastic` ``el``, with
    R (3, 3) the link's body-to-world rotation (its columns the body axes). The member's local
    y is turned onto the link's body axis ``b = (axis + 1) % 3`` and the section's ``Iy, Iz``
    are ``I_b, I_c`` (PyNite's ``Iy`` is the second moment about the local y axis, the one a
    deflection along the local z bends), so that a box's width lies along ``b`` and its height
    along ``c`` in both models (:mod:`workbench.robots.elastic`). Returns the local y axis
    (world)."""
    b, c = (el.axis + 1) % 3, (el.axis + 2) % 3
    mat = el.material
    fe.add_material(f"mat_{name}", mat.E, mat.G, mat.E / (2 * mat.G) - 1, 0.0)
    fe.add_section(f"sec_{name}", el.A, float(el.I[b]), float(el.I[c]), el.J)
    fe.add_member(name, i, j, f"mat_{name}", f"sec_{name}")
    y = np.asarray(R, dtype=float)[:, b]
    roll_member(fe, name, y, 1)
    return y


def frame_compliance(model_vjm, P):
    """The 6 x 6 compliance ``[dx; dphi] = C [F; M]`` at one pose P (3,) from a PyNite frame
    model of the robot (see the module docstring)."""
    from Pynite import FEModel3D

    robot = model_vjm.robot
    check_modelled(model_vjm)
    P = np.asarray(P, dtype=float).reshape(1, 3)
    theta, ok = robot.joint_coordinates(P)
    if not ok[0]:
        raise ValueError(f"pose {P[0].tolist()} is not reachable")
    fe = FEModel3D()
    emax = max([el.material.E for lm in model_vjm.legs for _, el in lm.links.values()]
               or [2e11])
    fe.add_material("rigid", emax * RIGID, emax * RIGID / 2.6, 0.3, 0.0)
    fe.add_section("rigid", 1e-2, 1e-5, 1e-5, 2e-5)
    nodes = {}

    def node(x):
        for name, y in nodes.items():
            if np.linalg.norm(y - x) <= 1e-12:
                return name
        name = f"n{len(nodes)}"
        nodes[name] = np.array(x, dtype=float)
        fe.add_node(name, *map(float, x))
        return name

    members = {}                   # name -> (i, j, body key)
    releases = {}                  # member -> {"i": set, "j": set}
    section_y = {}                 # link member -> its local y (the section's b axis), world
    g_rigid = emax * RIGID / 2.6

    def member(name, i, j, mat, sec, body, el=None, R=None):
        if el is None:
            fe.add_member(name, i, j, mat, sec)
        else:
            section_y[name] = link_member(fe, name, i, j, el, R)
        members[name] = (i, j, body)
        releases[name] = {"i": [], "j": []}
        return name

    pnode = node(P[0])
    for li, (sl, lm) in enumerate(zip(robot.leg_slices, model_vjm.legs)):
        # the chain with a universal joint as its two revolute joints at one centre (the
        # cross between them has no member: both releases sit at one node, on the members
        # either side, and the moment about the third axis passes)
        leg, chain = lm.leg, lm.base_chain.elementary()
        from workbench.robots.walker import Walker

        k = Walker(chain, leg.params, leg.E, leg.o).walk(theta[:, sl])
        prm = leg.params
        jf = {j.name: k.joint_frame(j.name) for j in chain.joints}
        hub = {}                                    # body role -> node of the joint it hangs on
        enter = {}                                  # node -> member entering it from the parent
        for j in chain.joints:
            x = jf[j.name][1][0]
            hub[j.child] = node(x)

        def world(role, p):
            R, o = k.frame(role)
            return o[0] + R[0] @ vector(p, prm)

        pts = {r: [] for r in chain.roles}
        for j in chain.joints:
            if j.parent in pts:
                pts[j.parent].append(node(jf[j.name][1][0]))
        for cl in chain.closures:
            pts[cl.child].append(node(world(cl.child, cl.point)))
            pts[cl.parent].append(node(world(cl.parent, cl.parent_point)))
        cnode = node(world(chain.end.body, chain.end.point))
        pts[chain.end.body].append(cnode)
        links = chain.links()
        # the actuated joint: a member from the ground along its axis (the rail, or the
        # rotary actuator's axis), of the actuator's stiffness axially (prismatic) or in
        # torsion (revolute), rigid otherwise
        jq = next(j for j in chain.joints if j.name == lm.actuated_joint)
        if jq.parent != "rail" or jq.type not in ("prismatic", "revolute"):
            raise ValueError(f"leg {leg.label}: the frame model drives a prismatic or "
                             "revolute joint on the rail only")
        u = k.joint_axis(jq.name)[0]
        g = node(nodes[hub[jq.child]] - _GROUND * u)
        fe.def_support(g, True, True, True, True, True, True)
        ka = float(model_vjm.k_actuator[li])
        if jq.type == "prismatic":                  # E A / L = k (N/m)
            fe.add_section(f"act{li}", ka * _GROUND / (emax * RIGID), 1e-5, 1e-5, 2e-5)
        else:                                       # G J / L = k (N m/rad)
            fe.add_section(f"act{li}", 1e-2, 1e-5, 1e-5, ka * _GROUND / g_rigid)
        m = member(f"act{li}", g, hub[jq.child], "rigid", f"act{li}", (leg.label, "rail"))
        enter[hub[jq.child]] = m
        for j in chain.joints:                      # bodies in tree order
            role, h = j.child, hub[j.child]
            if role in links:
                body = f"{role}_{leg.label}"
                L, el = lm.links[body]
                # the beam from the joint to the link's tip; the points in the tip's
                # cross-section off its axis (a Delta's elbows either side of the upper arm's
                # end) on rigid arms from the tip, as the VJM has them
                tip = node(world(role, lm.links_tip[role][0]))
                m = member(body, h, tip, None, None, (leg.label, role), el, k.frame(role)[0][0])
                enter[tip] = m
                for p in dict.fromkeys(pts[role]):
                    if p not in (h, tip):
                        enter[p] = member(f"{body}_arm_{p}", tip, p, "rigid", "rigid",
                                          (leg.label, role))
            else:
                for p in dict.fromkeys(pts[role]):
                    if p == h:
                        continue
                    m = member(f"{role}_{leg.label}_{p}", h, p, "rigid", "rigid", (leg.label, role))
                    enter[p] = m
            for p in pts[role]:
                if p == h:
                    enter.setdefault(p, enter.get(h))
        # platform member P -> C, its last piece perpendicular to the hinge (a member end
        # releases moments about its local axes only)
        R, _ = k.frame(chain.end.body)
        hinge = R[0] @ np.array(chain.end.hinge, dtype=float)
        if cnode != pnode:
            cvec = nodes[cnode] - nodes[pnode]
            perp = cvec - (cvec @ hinge) * hinge
            a = pnode
            if np.linalg.norm(perp) > 1e-9 and abs(cvec @ hinge) > 1e-9 * np.linalg.norm(cvec):
                a = node(nodes[cnode] - perp)
                member(f"platform0_{leg.label}", pnode, a, "rigid", "rigid", "platform")
            m = member(f"platform_{leg.label}", a, cnode, "rigid", "rigid", "platform")
        # joints: releases
        def release(parent_role, child_role, at, axis, all_moments=False):
            starts = [n for n, (i, j, b) in members.items() if b == child_role and i == at]
            if len(starts) == 1:
                releases[starts[0]]["i"].append(("all" if all_moments else axis))
            else:
                releases[enter[at]]["j"].append(("all" if all_moments else axis))

        # a spherical joint's elementary revolute joints: all three moments released at its
        # first (the node is its centre), on the member of the joint's own child that starts
        # there (a bar between two balls is then a two-force member whose nodes the other
        # members hold: released on the parent side, the node would turn freely about the
        # bar with it), the others skipped
        ball = {f"{j.name}_{n + 1}": (n, j.child) for j in lm.base_chain.joints
                if j.type == "spherical" for n in range(j.n_axes)}
        for j in chain.joints:
            if j.name == lm.actuated_joint or ball.get(j.name, (0,))[0] > 0:
                continue
            if j.type != "revolute":
                raise ValueError(f"joint {j.name}: the frame model has revolute joints only")
            child = ball[j.name][1] if j.name in ball else j.child
            release(j.parent, (leg.label, child), hub[j.child], k.joint_axis(j.name)[0],
                    all_moments=j.name in ball)
        pm = f"platform_{leg.label}"
        if pm in members:
            releases[pm]["j"].append(hinge)
        else:
            releases[enter[cnode]]["j"].append(hinge)
        for cl in chain.closures:
            at = node(world(cl.parent, cl.parent_point))
            cand = [n for n, (i, jn, b) in members.items()
                    if b == (leg.label, cl.parent) and at in (i, jn)]
            if len(cand) != 1:
                raise ValueError(f"closure {cl.name}: expected one member of {cl.parent}")
            releases[cand[0]]["i" if members[cand[0]][0] == at else "j"].append("all")
    # apply releases: a link member keeps its section's orientation (its joint axes are body
    # axes of the link, hence local axes of the member); any other member is turned so that
    # its local z is the first joint axis released on it
    for name, rel in releases.items():
        flags = {f"{d}{e}": False for d in ("Dx", "Dy", "Dz", "Rx", "Ry", "Rz") for e in "ij"}
        axes = [a for e in "ij" for a in rel[e] if not isinstance(a, str)]
        if axes and name not in section_y:
            roll_member(fe, name, axes[0], 2)
        D = _dircos(fe, name)
        for e in "ij":
            for a in rel[e]:
                if isinstance(a, str):
                    flags[f"Rx{e}"] = flags[f"Ry{e}"] = flags[f"Rz{e}"] = True
                    continue
                a = np.asarray(a, dtype=float)
                c = np.abs(D @ a)
                if c[0] > 1 - 1e-9:
                    flags[f"Rx{e}"] = True
                elif c[2] > 1 - 1e-9:
                    flags[f"Rz{e}"] = True
                elif c[1] > 1 - 1e-9:
                    flags[f"Ry{e}"] = True
                else:
                    raise ValueError(f"member {name}: a joint axis oblique to it")
        if flags["Rxi"] and flags["Rxj"]:
            # torsion released at both ends (a bar between two balls): released at one, the
            # member carries no torsion all the same, and PyNite's condensation of both is
            # singular (the member's spin follows its j node)
            flags["Rxj"] = False
        if any(flags.values()):
            fe.def_releases(name, **flags)
    loads = [("FX", 0), ("FY", 1), ("FZ", 2), ("MX", 3), ("MY", 4), ("MZ", 5)]
    for d, kk in loads:
        fe.add_node_load(pnode, d, 1.0, case=d)
        fe.add_load_combo(d, {d: 1.0})
    fe.analyze_linear(log=False, check_stability=False, check_statics=False)
    n = fe.nodes[pnode]
    C = np.empty((6, 6))
    for d, kk in loads:
        C[:, kk] = [n.DX[d], n.DY[d], n.DZ[d], n.RX[d], n.RY[d], n.RZ[d]]
    return 0.5 * (C + C.T)


def relative_difference(C, ref):
    """Largest relative difference of compliances C and ref (..., 6, 6), each block relative
    to the largest entry of ref's translational and rotational block at that pose (the blocks
    have different units; the coupling blocks to their geometric mean), shape (...)."""
    C, ref = np.asarray(C, dtype=float), np.asarray(ref, dtype=float)
    t = np.abs(ref[..., :3, :3]).max((-2, -1))
    r = np.abs(ref[..., 3:, 3:]).max((-2, -1))
    sc = np.empty(ref.shape)
    sc[..., :3, :3] = t[..., None, None]
    sc[..., 3:, 3:] = r[..., None, None]
    sc[..., :3, 3:] = sc[..., 3:, :3] = np.sqrt(t * r)[..., None, None]
    return (np.abs(C - ref) / sc).max((-2, -1))


def agreement(model_vjm, P):
    """Largest relative difference between the VJM and the frame model's compliance at poses
    P (M, 3), each relative to the largest entry of that pose's translational block and
    rotational block of the frame model (:func:`relative_difference`), and the compliances
    (frame model, VJM)."""
    C_vjm, ok = model_vjm.compliance(P)
    Cs = np.array([frame_compliance(model_vjm, p)
                   for p in np.asarray(P, dtype=float).reshape(-1, 3)])
    return relative_difference(C_vjm, Cs), Cs, C_vjm
