"""1PRRR+2PRPaR: one decoupled motion (x, by a PRRR leg) and two coupled ones (y, z).

Leg a: actuated along x, three revolute joints with axes along x (a planar 2R chain l3a, l4a in
the y-z plane carried by the slider, base offset (y0a, z0a)), so ``q1 = x + l7a`` (eq. 2).
Legs b and c: parallelogram legs as on the Orthoglide, driven along y and z.
"""

from __future__ import annotations

import numpy as np

from workbench.robots.base import ParallelRobot
from workbench.robots.legs import PRPaRLeg, PRRRLeg
from workbench.robots.orthoglide import PA_GEOMETRY, X, Y, Z, _pa_bodies


class PRRR2PRPaR(ParallelRobot):
    """1PRRR+2PRPaR robot (eq. 2 and 5 of the reference paper)."""

    KIND = "1prrr-2prpar"
    TITLE = "1PRRR+2PRPaR (one decoupled motion)"
    GEOMETRY = {
        "l3a": {"kind": "length", "doc": "first link of the PRRR leg, m"},
        "l4a": {"kind": "length", "doc": "second link of the PRRR leg, m"},
        "y0a": {"kind": "number", "doc": "y of the PRRR leg's actuator axis (relative to P's frame), m"},
        "z0a": {"kind": "number", "doc": "z of the PRRR leg's actuator axis, m"},
        "elbow": {"kind": "sign", "default": 1, "doc": "PRRR working mode: sign of phi3a"},
        "l4b": {"kind": "length", "doc": "parallelogram bar length of leg b, m"},
        "l4c": {"kind": "length", "doc": "parallelogram bar length of leg c, m"},
        **{f"l7{L}": {"kind": "number", "doc": f"actuator offset of leg {L}, m"} for L in "abc"},
        **PA_GEOMETRY,
    }
    PASSIVE_JOINTS = tuple(f"phi{j}{L}" for L in "abc" for j in (2, 3))
    LEG_TYPES = (PRRRLeg, PRPaRLeg, PRPaRLeg)
    BODIES = (("slider_a", "link3_a", "link4_a") + _pa_bodies("b") + _pa_bodies("c")
              + ("platform", "payload"))

    @classmethod
    def check_geometry(cls, g):
        return []

    def _build_legs(self, g):
        return (PRRRLeg("a", np.column_stack([X, Y, Z]), g),
                PRPaRLeg("b", np.column_stack([Y, Z, X]), g),
                PRPaRLeg("c", np.column_stack([Z, X, Y]), g))

    def _forward(self, q):
        """x from leg a; (y, z) from the intersection of the two circles that legs b and c
        leave in the plane x = const; the root with det A > 0 is the reference mode."""
        la, lb, lc = self.legs
        x = q[:, 0] - la.l7
        cb = q[:, 1] - lb.l7
        cc = q[:, 2] - lc.l7
        Rb2 = lb.l4 ** 2 - x * x
        Rc2 = lc.l4 ** 2 - x * x
        # circle b: centre (cb, 0), circle c: centre (0, cc) in the (y, z) plane
        dy, dz = -cb, cc
        d2 = dy * dy + dz * dz
        with np.errstate(divide="ignore", invalid="ignore"):
            d = np.sqrt(d2)
            aa = (Rb2 - Rc2 + d2) / (2 * d)
            h2 = Rb2 - aa * aa
            ok = (h2 >= 0) & (d > 0) & (Rb2 > 0) & (Rc2 > 0)
            h = np.sqrt(np.where(ok, h2, 0.0))
            my, mz = cb + aa * dy / d, aa * dz / d
            # perpendicular (-dz, dy)/d: choose the root with det A > 0
            cand = []
            for s in (1.0, -1.0):
                y = my - s * h * dz / d
                z = mz + s * h * dy / d
                cand.append(np.stack([x, y, z], -1))
            A0, _, _ = self.velocity_matrices(np.where(ok[:, None], cand[0], 0.0))
            pick0 = np.linalg.det(A0) > 0
            P = np.where(pick0[:, None], cand[0], cand[1])
        ok &= np.all(np.isfinite(P), axis=1)
        return np.where(ok[:, None], P, 0.0), ok
