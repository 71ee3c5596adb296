"""PRPaR: prismatic, revolute, parallelogram, revolute (the Orthoglide leg, eq. 3, 6).

The first revolute joint turns about ``f`` by ``phi2``; the parallelogram turns its two bars
about ``R_f(phi2) g`` by ``phi3``; the bar direction from platform to slider is
``u = cos(phi3) cos(phi2) e + sin(phi3) f - cos(phi3) sin(phi2) g`` and ``B - C = l4 u``; the
IGM takes the branch ``u . e > 0`` (the slider ahead of the platform joint along its rail).
The two bars are offset by ``+-w/2`` along ``f`` (``w`` = ``parallelogram_width``). For the
forward model the actuator value puts P on the sphere ``|P - (B - c)| = l4``.

Body frames: slider at B, rotation E; proximal at B, ``E R_y(phi2)``; bar1/bar2 at
``C +- (w/2) f``, ``E R_y(phi2) R_z(phi3)`` (local x = u); distal at C, ``E R_y(phi2)``
(angles about the leg-frame axes e, f, g).
"""

from __future__ import annotations

import numpy as np

from workbench.robots.chain import Body, Chain, Closure, End, Joint
from workbench.robots.legs import Leg


class PRPaRLeg(Leg):
    """Prismatic - revolute - parallelogram - revolute leg (Orthoglide leg, eq. 3 rows)."""

    type_name = "PRPaR"
    serial_singularity = "serial, leg {L} (type 1, det B = 0)"
    KERNEL = "sphere"
    CONSTRAINT = "sphere"
    #: the bars hang on the proximal link at +-w/2 along f, their body frames at the platform
    #: end; the distal link turns back by phi3 on bar 1, and bar 2 closes the parallelogram on it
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
