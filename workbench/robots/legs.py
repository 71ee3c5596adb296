"""Leg types, vectorised over N poses: closed-form inverse geometry, leg Jacobians, body frames.

Conventions (SI units, radians)
-------------------------------
Each leg ``i`` sits on a rail of origin ``o`` and unit direction ``e`` (world coordinates; rails
need not be orthogonal nor pass through the origin) with a right-handed leg frame
``E = [e, f, g]`` (columns; ``f`` the file's ``first_axis``, ``g = e x f``). The platform keeps
its orientation; ``P`` is the platform reference point (tool centre point). Leg ``i`` meets the
platform at ``C = P + c`` (``c``: the attachment point) and its slider joint centre is at
``B = o + q e``. Points are handled in leg coordinates of ``C - o = P + c - o``; the paper's
offset is ``l7 = (c - o) . e`` (eq. 2, 3: ``q = P.e + sqrt(l4^2 - (P.f)^2 - (P.g)^2) + l7`` on
the Orthoglide, where ``o`` and ``c`` lie on the rail).

Leg coordinates ``theta = (q, phi2, phi3)``.

PRPaR (prismatic, revolute, parallelogram, revolute): the first revolute joint turns about ``f``
by ``phi2``; the parallelogram turns its two bars about ``R_f(phi2) g`` by ``phi3``; the bar
direction from platform to slider is
``u = cos(phi3) cos(phi2) e + sin(phi3) f - cos(phi3) sin(phi2) g`` and ``B - C = l4 u``; the
IGM takes the branch ``u . e > 0`` (the slider ahead of the platform joint along its rail).
The two bars are offset by ``+-w/2`` along ``f`` (``w`` = ``parallelogram_width``). For the
forward model the actuator value puts P on the sphere ``|P - (B - c)| = l4``.

PRRR: three revolute joints with axes along ``e``; link l3 turns by ``phi2`` about ``e`` from
``f``, link l4 by ``phi2 + phi3``: ``C - B = l3 (cos phi2 f + sin phi2 g) +
l4 (cos(phi2+phi3) f + sin(phi2+phi3) g)``; decoupled: ``q = e . (P + c - o)`` (a plane).

Body frames (origin, rotation from body to world), used for drawing, dynamics, Pinocchio, PyBullet:

========== =================================== =========================================
body        origin                              rotation
========== =================================== =========================================
slider      B                                   E
proximal    B                                   E R_y(phi2)        (PRPaR)
bar1/bar2   C +- (w/2) f                         E R_y(phi2) R_z(phi3); local x = u (PRPaR)
distal      C                                   E R_y(phi2)        (PRPaR)
link3       B                                   E R_x(phi2); local y along the link (PRRR)
link4       B + l3 (c2 f + s2 g)                E R_x(phi2+phi3); local y along the link
========== =================================== =========================================

Angles in ``R_x, R_y, R_z`` are about the leg-frame axes (e, f, g).
"""

from __future__ import annotations

import numpy as np

from workbench.robots.chain import Body, Chain, Closure, End, Joint


def rot_x(t):
    """Rotation matrices about x, shape (N, 3, 3) for ``t`` of shape (N,)."""
    c, s = np.cos(t), np.sin(t)
    o, z = np.ones_like(t), np.zeros_like(t)
    return np.stack([np.stack([o, z, z], -1), np.stack([z, c, -s], -1),
                     np.stack([z, s, c], -1)], -2)


def rot_y(t):
    """Rotation matrices about y, shape (N, 3, 3)."""
    c, s = np.cos(t), np.sin(t)
    o, z = np.ones_like(t), np.zeros_like(t)
    return np.stack([np.stack([c, z, s], -1), np.stack([z, o, z], -1),
                     np.stack([-s, z, c], -1)], -2)


def rot_z(t):
    """Rotation matrices about z, shape (N, 3, 3)."""
    c, s = np.cos(t), np.sin(t)
    o, z = np.ones_like(t), np.zeros_like(t)
    return np.stack([np.stack([c, -s, z], -1), np.stack([s, c, z], -1),
                     np.stack([z, z, o], -1)], -2)


class Leg:
    """Common interface of a leg. Subclasses implement the closed forms.

    Parameters
    ----------
    label : str
        ``"a"``, ``"b"`` or ``"c"``.
    frame : array-like, shape (3, 3)
        Columns e, f, g of the leg frame in world coordinates.
    geometry : dict
        The robot's geometry table.
    """

    type_name = "leg"
    #: link bodies of this leg type: role -> (length parameter, body-frame axis of the link)
    LINKS: dict = {}
    #: number of leg coordinates and which of them is driven
    n_coordinates = 3
    actuated_coordinates = (0,)
    #: name of this leg's own singularity (``{L}``: the leg label), for maps and reports
    serial_singularity = "leg {L}"
    body_names: tuple[str, ...] = ()

    #: geometry parameters: name -> spec (``key``: the [geometry] key, ``{L}`` the leg label;
    #: ``kind``: length, number or sign; optional ``default``; ``doc``)
    PARAMS: dict = {}

    def __init__(self, label: str, frame, params: dict, origin=(0.0, 0.0, 0.0),
                 attachment=(0.0, 0.0, 0.0)):
        self.label = label
        self.E = np.asarray(frame, dtype=float)
        self.e, self.f, self.g = self.E[:, 0], self.E[:, 1], self.E[:, 2]
        #: rail origin o (world, m): the slider joint centre at q = 0 is ``B = o + q e``
        self.o = np.asarray(origin, dtype=float)
        #: attachment point c (platform frame = world axes, m): the leg meets the platform at
        #: ``C = P + c``
        self.c = np.asarray(attachment, dtype=float)
        self.params = dict(params)
        for k, v in self.params.items():
            setattr(self, k, float(v))
        L = label
        self.joint_names = (f"q_{L}", f"phi2{L}", f"phi3{L}")
        self.body_names = tuple(f"{role}_{L}" for role in self.BODY_ROLES)

    @property
    def l7(self) -> float:
        """The paper's actuator offset: ``q = P.e + l7 + ...`` (eq. 2, 3), ``(c - o).e``, m."""
        return float((self.c - self.o) @ self.e)

    #: the bodies of this leg type (roles; body names are ``role_label``)
    BODY_ROLES: tuple[str, ...] = ()

    # --- helpers -------------------------------------------------------------------------
    def local(self, P):
        """Platform positions (N, 3) -> leg-frame components of ``C - o = P + c - o``."""
        return (P + (self.c - self.o)) @ self.E

    def world(self, p_local):
        """Leg-frame components (..., 3) -> world vectors."""
        return p_local @ self.E.T

    def slider_position(self, q):
        """Slider joint centre ``B = o + q e``, shape (N, 3), for actuator coordinates q (N,)."""
        return q[:, None] * self.e + self.o

    def fk_constraint(self, q):
        """What the actuator value alone says about P, for the forward model.

        Returns
        -------
        ("sphere", centre (N, 3), radius) or ("plane", normal (3,), offset (N,)) or None
            ``|P - centre| = radius`` or ``normal . P = offset``; None: no closed form (the
            robot solves by Newton).
        """
        return None

    def passive_in_limits(self, theta, limits):
        """Whether the passive joints ``phi2``, ``phi3`` of this leg are within their limits.

        Parameters
        ----------
        theta : ndarray, shape (N, 3)
            Leg coordinates ``[q, phi2, phi3]``.
        limits : dict
            ``{"phi2a": (lo, hi), ...}`` in rad; a joint without an entry is limited to
            ``[-pi, pi]``.

        Returns
        -------
        ndarray of bool, shape (N,)
        """
        L = self.label
        ok = np.ones(len(theta), bool)
        for j, key in ((1, f"phi2{L}"), (2, f"phi3{L}")):
            lo, hi = limits.get(key, (-np.pi, np.pi))
            ok &= (theta[:, j] >= lo) & (theta[:, j] <= hi)
        return ok

    def skeleton(self, theta):
        """Line drawing of the leg, for views and report pictures.

        Parameters
        ----------
        theta : ndarray, shape (N, 3)

        Returns
        -------
        segments : ndarray, shape (N, S, 2, 3)
            Every link as a segment (bars, short sides, links), slider to platform.
        joints : ndarray, shape (N, J, 3)
            Joint centres.
        C : ndarray, shape (N, 3)
            The leg's joint centre on the platform.
        """
        raise NotImplementedError


class PRPaRLeg(Leg):
    """Prismatic - revolute - parallelogram - revolute leg (Orthoglide leg, eq. 3 rows)."""

    type_name = "PRPaR"
    serial_singularity = "serial, leg {L} (type 1, det B = 0)"
    #: link bodies: role -> (length parameter, body-frame axis along the link); the link runs
    #: from the body origin (platform side) along that axis
    LINKS = {"bar1": ("l4", 0), "bar2": ("l4", 0)}

    BODY_ROLES = ("slider", "proximal", "bar1", "bar2", "distal")
    #: the kinematic chain (see :mod:`workbench.robots.chain`): the bars hang on the proximal
    #: link at +-w/2 along f, their body frames at the platform end; the distal link turns back
    #: by phi3 on bar 1, and bar 2 closes the parallelogram on it
    CHAIN = Chain(
        coordinates=("q", "phi2", "phi3"), actuated=(0,),
        bodies=(Body("slider"), Body("proximal"), Body("bar1", ("l4", 0)),
                Body("bar2", ("l4", 0)), Body("distal")),
        joints=(
            Joint("q", "prismatic", "rail", "slider", (1, 0, 0), {"q": 1}),
            Joint("phi2", "revolute", "slider", "proximal", (0, 1, 0), {"phi2": 1}),
            Joint("phi3", "revolute", "proximal", "bar1", (0, 0, 1), {"phi3": 1},
                  origin=(0, ((0.5, "w"),), 0), child_offset=(((-1, "l4"),), 0, 0)),
            Joint("phi3_bar2", "revolute", "proximal", "bar2", (0, 0, 1), {"phi3": 1},
                  origin=(0, ((-0.5, "w"),), 0), child_offset=(((-1, "l4"),), 0, 0)),
            Joint("phi3_distal", "revolute", "bar1", "distal", (0, 0, -1), {"phi3": 1},
                  child_offset=(0, ((-0.5, "w"),), 0)),
        ),
        closures=(Closure("parallelogram", "bar2", "distal", (0, ((-0.5, "w"),), 0),
                          "closes the parallelogram: bar 2 meets the distal link"),),
        end=End("distal", (0, 0, 0), (0, 1, 0), {"phi2": -1}),
    )
    PARAMS = {
        "l4": {"key": "l4{L}", "kind": "length", "doc": "parallelogram bar length of leg {L}, m"},
        "w": {"key": "parallelogram_width", "kind": "length", "default": 0.08,
              "doc": "distance between the two bars of a parallelogram, m"},
    }

    def fk_constraint(self, q):
        """The platform point lies on the sphere of radius l4 about ``B - c``."""
        return "sphere", self.slider_position(q) - self.c, self.l4

    def inverse(self, P):
        """Leg coordinates from platform positions.

        Parameters
        ----------
        P : ndarray, shape (N, 3)

        Returns
        -------
        theta : ndarray, shape (N, 3)
            (q, phi2, phi3); NaN where unreachable.
        S : ndarray, shape (N,)
            ``sqrt(l4^2 - Pf^2 - Pg^2)``, the bar length projected on the actuator axis.
        ok : ndarray of bool, shape (N,)
        """
        pl = self.local(P)
        pe, pf, pg = pl[:, 0], pl[:, 1], pl[:, 2]
        rad = self.l4 ** 2 - pf ** 2 - pg ** 2
        ok = rad > 0.0
        with np.errstate(invalid="ignore"):
            S = np.sqrt(np.where(ok, rad, np.nan))
        q = pe + S
        phi3 = np.arcsin(np.clip(-pf / self.l4, -1.0, 1.0))
        phi2 = np.arctan2(pg, S)
        return np.stack([q, phi2, phi3], -1), S, ok

    def ik_row(self, P):
        """Actuator coordinate and row of J_h^-1 (eq. 6): dq/dP = e - (Pf f + Pg g)/S.

        Returns
        -------
        q : ndarray, shape (N,)
        row : ndarray, shape (N, 3)
        S : ndarray, shape (N,)
        ok : ndarray of bool, shape (N,)
        """
        pl = self.local(P)
        pf, pg = pl[:, 1], pl[:, 2]
        rad = self.l4 * self.l4 - pf * pf - pg * pg
        ok = rad > 0.0
        S = np.sqrt(np.abs(rad))
        q = pl[:, 0] + S
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = 1.0 / S
        a, b = -pf * inv, -pg * inv
        row = np.empty_like(P)
        for j in range(3):  # row = e + a f + b g, column by column (no (N, 3) temporaries)
            row[:, j] = self.e[j] + a * self.f[j] + b * self.g[j]
        return q, row, S, ok

    def ik_row_dot(self, P, v):
        """``d/dt(dq/dP) . v`` (the J_h^-1-dot v term of the acceleration map), shape (N,)."""
        pl, vl = self.local(P), v @ self.E
        pf, pg, vf, vg = pl[:, 1], pl[:, 2], vl[:, 1], vl[:, 2]
        S = np.sqrt(self.l4 ** 2 - pf ** 2 - pg ** 2)
        pv = pf * vf + pg * vg
        return -(vf * vf + vg * vg) / S - pv * pv / S ** 3

    def velocity_row(self, P):
        """Row of ``A v = B qdot``: ``u . v = (u . e) qdot`` with u the unit bar direction.

        Returns
        -------
        a : ndarray, shape (N, 3)
            ``u``.
        b : ndarray, shape (N,)
            ``u . e = S / l4`` (zero at the leg's serial singularity).
        ok : ndarray of bool, shape (N,)
        """
        _, row, S, ok = self.ik_row(P)
        b = S / self.l4
        return row * b[:, None], b, ok

    def bar_direction(self, phi2, phi3):
        """Unit vector u from platform to slider along the bars, shape (N, 3)."""
        c2, s2, c3, s3 = np.cos(phi2), np.sin(phi2), np.cos(phi3), np.sin(phi3)
        return self.world(np.stack([c3 * c2, s3, -c3 * s2], -1))

    def point(self, theta):
        """Platform point P from leg coordinates, shape (N, 3)."""
        q, phi2, phi3 = theta[:, 0], theta[:, 1], theta[:, 2]
        return self.slider_position(q) - self.c - self.l4 * self.bar_direction(phi2, phi3)

    def jacobian(self, theta):
        """Leg Jacobian dP/dtheta, shape (N, 3, 3) (columns: q, phi2, phi3)."""
        phi2, phi3 = theta[:, 1], theta[:, 2]
        c2, s2, c3, s3 = np.cos(phi2), np.sin(phi2), np.cos(phi3), np.sin(phi3)
        n = len(theta)
        du2 = self.world(np.stack([-c3 * s2, np.zeros(n), -c3 * c2], -1))
        du3 = self.world(np.stack([-s3 * c2, c3, s3 * s2], -1))
        return np.stack([np.broadcast_to(self.e, (n, 3)), -self.l4 * du2, -self.l4 * du3], -1)

    def jacobian_dot_rate(self, theta, dtheta):
        """``Jdot(theta, dtheta) @ dtheta``, shape (N, 3)."""
        phi2, phi3 = theta[:, 1], theta[:, 2]
        d2, d3 = dtheta[:, 1], dtheta[:, 2]
        c2, s2, c3, s3 = np.cos(phi2), np.sin(phi2), np.cos(phi3), np.sin(phi3)
        u22 = np.stack([-c3 * c2, np.zeros_like(c2), c3 * s2], -1)
        u23 = np.stack([s3 * s2, np.zeros_like(c2), s3 * c2], -1)
        u33 = np.stack([-c3 * c2, -s3, c3 * s2], -1)
        acc = u22 * (d2 * d2)[:, None] + 2 * u23 * (d2 * d3)[:, None] + u33 * (d3 * d3)[:, None]
        return -self.l4 * self.world(acc)

    def body_frames(self, theta):
        """Body frames of this leg.

        Returns
        -------
        dict of str to (R, origin)
            ``R`` shape (N, 3, 3) body-to-world rotation, ``origin`` shape (N, 3).
        """
        q, phi2, phi3 = theta[:, 0], theta[:, 1], theta[:, 2]
        B = self.slider_position(q)
        C = self.point(theta) + self.c
        Ry = self.E @ rot_y(phi2)
        Rbar = Ry @ rot_z(phi3)
        n = len(theta)
        E = np.broadcast_to(self.E, (n, 3, 3))
        half = 0.5 * self.w * self.f
        L = self.label
        return {
            f"slider_{L}": (E, B),
            f"proximal_{L}": (Ry, B),
            f"bar1_{L}": (Rbar, C + half),
            f"bar2_{L}": (Rbar, C - half),
            f"distal_{L}": (Ry, C),
        }

    def skeleton(self, theta):
        B = self.slider_position(theta[:, 0])
        C = self.point(theta) + self.c
        hw = 0.5 * self.w * self.f
        segs = np.stack([np.stack([C + hw, B + hw], 1), np.stack([C - hw, B - hw], 1),
                         np.stack([C - hw, C + hw], 1), np.stack([B - hw, B + hw], 1)], 1)
        joints = np.stack([C - hw, C + hw, B - hw, B + hw], 1)
        return segs, joints, C


class PRRRLeg(Leg):
    """Prismatic - revolute - revolute - revolute leg with revolute axes along the actuator.

    The decoupled leg of the 1PRRR+2PRPaR robot: ``q1 = x + l7a`` (eq. 2).
    """

    type_name = "PRRR"
    serial_singularity = "elbow of leg {L} (sin phi3{L} = 0)"
    LINKS = {"link3": ("l3", 1), "link4": ("l4", 1)}

    BODY_ROLES = ("slider", "link3", "link4")
    #: the kinematic chain: three revolute axes along the rail, links along their local y
    CHAIN = Chain(
        coordinates=("q", "phi2", "phi3"), actuated=(0,),
        bodies=(Body("slider"), Body("link3", ("l3", 1)), Body("link4", ("l4", 1))),
        joints=(
            Joint("q", "prismatic", "rail", "slider", (1, 0, 0), {"q": 1}),
            Joint("phi2", "revolute", "slider", "link3", (1, 0, 0), {"phi2": 1}),
            Joint("phi3", "revolute", "link3", "link4", (1, 0, 0), {"phi3": 1},
                  origin=(0, ((1, "l3"),), 0)),
        ),
        end=End("link4", (0, ((1, "l4"),), 0), (1, 0, 0), {"phi2": -1, "phi3": -1}),
    )
    PARAMS = {
        "l3": {"key": "l3{L}", "kind": "length", "doc": "first link of the PRRR leg {L}, m"},
        "l4": {"key": "l4{L}", "kind": "length", "doc": "second link of the PRRR leg {L}, m"},
        "elbow": {"key": "elbow{L}", "kind": "sign", "default": 1,
                  "doc": "working mode of the PRRR leg {L}: sign of phi3{L}"},
    }

    def fk_constraint(self, q):
        """Decoupled: ``e . (P + c - o) = q``."""
        return "plane", self.e, q + (self.o - self.c) @ self.e

    def inverse(self, P):
        """Leg coordinates (q, phi2, phi3) with the elbow branch of the description.

        Returns
        -------
        theta : ndarray, shape (N, 3)
        S : ndarray, shape (N,)
            ``l3 l4 sin(phi3)`` (determinant of the planar 2R Jacobian).
        ok : ndarray of bool, shape (N,)
        """
        pl = self.local(P)
        dy, dz = pl[:, 1], pl[:, 2]
        d2 = dy * dy + dz * dz
        c3 = (d2 - self.l3 ** 2 - self.l4 ** 2) / (2 * self.l3 * self.l4)
        ok = np.abs(c3) < 1.0
        phi3 = self.elbow * np.arccos(np.where(ok, c3, np.nan))
        phi2 = np.arctan2(dz, dy) - np.arctan2(self.l4 * np.sin(phi3),
                                               self.l3 + self.l4 * np.cos(phi3))
        phi2 = (phi2 + np.pi) % (2 * np.pi) - np.pi
        q = pl[:, 0]
        return np.stack([q, phi2, phi3], -1), self.l3 * self.l4 * np.sin(phi3), ok

    def ik_row(self, P):
        """q = P.e + l7 and the constant row e of J_h^-1 (eq. 5). ``ok`` also checks the reach."""
        pl = self.local(P)
        dy, dz = pl[:, 1], pl[:, 2]
        d2 = dy * dy + dz * dz
        ok = (d2 < (self.l3 + self.l4) ** 2) & (d2 > (self.l3 - self.l4) ** 2)
        q = pl[:, 0]
        row = np.broadcast_to(self.e, P.shape)
        return q, row, np.ones(len(P)), ok

    def ik_row_dot(self, P, v):
        return np.zeros(len(P))

    def velocity_row(self, P):
        """Row of ``A v = B qdot`` for the decoupled leg: ``e . v = qdot`` (b = 1)."""
        _, row, _, ok = self.ik_row(P)
        return row, np.ones(len(P)), ok

    def point(self, theta):
        q, phi2, phi3 = theta[:, 0], theta[:, 1], theta[:, 2]
        p12 = phi2 + phi3
        fy = self.l3 * np.cos(phi2) + self.l4 * np.cos(p12)
        fz = self.l3 * np.sin(phi2) + self.l4 * np.sin(p12)
        return self.world(np.stack([q, fy, fz], -1)) + (self.o - self.c)

    def jacobian(self, theta):
        phi2, phi3 = theta[:, 1], theta[:, 2]
        p12 = phi2 + phi3
        s2, c2, s23, c23 = np.sin(phi2), np.cos(phi2), np.sin(p12), np.cos(p12)
        z = np.zeros_like(phi2)
        o = np.ones_like(phi2)
        Jl = np.stack([np.stack([o, z, z], -1),
                       np.stack([z, -self.l3 * s2 - self.l4 * s23, -self.l4 * s23], -1),
                       np.stack([z, self.l3 * c2 + self.l4 * c23, self.l4 * c23], -1)], -2)
        return self.E @ Jl

    def jacobian_dot_rate(self, theta, dtheta):
        phi2, phi3 = theta[:, 1], theta[:, 2]
        d2, d23 = dtheta[:, 1], dtheta[:, 1] + dtheta[:, 2]
        p12 = phi2 + phi3
        ay = -self.l3 * np.cos(phi2) * d2 ** 2 - self.l4 * np.cos(p12) * d23 ** 2
        az = -self.l3 * np.sin(phi2) * d2 ** 2 - self.l4 * np.sin(p12) * d23 ** 2
        return self.world(np.stack([np.zeros_like(ay), ay, az], -1))

    def body_frames(self, theta):
        q, phi2, phi3 = theta[:, 0], theta[:, 1], theta[:, 2]
        B = self.slider_position(q)
        n = len(theta)
        E = np.broadcast_to(self.E, (n, 3, 3))
        R3 = self.E @ rot_x(phi2)
        R4 = self.E @ rot_x(phi2 + phi3)
        K = B + self.l3 * (np.cos(phi2)[:, None] * self.f + np.sin(phi2)[:, None] * self.g)
        L = self.label
        return {f"slider_{L}": (E, B), f"link3_{L}": (R3, B), f"link4_{L}": (R4, K)}

    def skeleton(self, theta):
        q, phi2, phi3 = theta[:, 0], theta[:, 1], theta[:, 2]
        B = self.slider_position(q)
        K = B + self.l3 * (np.cos(phi2)[:, None] * self.f + np.sin(phi2)[:, None] * self.g)
        C = self.point(theta) + self.c
        return np.stack([np.stack([B, K], 1), np.stack([K, C], 1)], 1), np.stack([B, K, C], 1), C
