"""PRRR: prismatic, then three revolute joints with axes along the rail (a planar 2R arm
carried by the slider; the decoupled leg of the 1PRRR+2PRPaR robot, eq. 2: ``q1 = x + l7a``).

Link l3 turns by ``phi2`` about ``e`` from ``f``, link l4 by ``phi2 + phi3``:
``C - B = l3 (cos phi2 f + sin phi2 g) + l4 (cos(phi2+phi3) f + sin(phi2+phi3) g)``; the
actuator alone puts P on the plane ``q = e . (P + c - o)``.

Body frames: slider at B, rotation E; link3 at B, ``E R_x(phi2)``, local y along the link;
link4 at ``B + l3 (c2 f + s2 g)``, ``E R_x(phi2 + phi3)``, local y along the link.
"""

from __future__ import annotations

import numpy as np

from workbench.robots.chain import Body, Chain, End, Joint
from workbench.robots.legs import Leg


class PRRRLeg(Leg):
    """Prismatic - revolute - revolute - revolute leg with revolute axes along the actuator."""

    type_name = "PRRR"
    serial_singularity = "elbow of leg {L} (sin phi3{L} = 0)"
    KERNEL = "planar2r"
    CONSTRAINT = "plane"
    #: three revolute axes along the rail, links along their local y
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
