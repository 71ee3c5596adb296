"""Orthoglide, 3PRPaR: three orthogonal actuated prismatic joints, three parallelogram legs.

Leg a is driven along x, leg b along y, leg c along z; the leg frames are the cyclic
permutations (x, y, z), (y, z, x), (z, x, y), so the model is symmetric under cyclic
permutation of the coordinates when the legs are equal. At P = 0 the legs are along their
actuator axes and J_h = I (the isotropic point).
"""

from __future__ import annotations

import numpy as np

from workbench.robots.base import ParallelRobot
from workbench.robots.legs import PRPaRLeg

X, Y, Z = np.eye(3)
PA_GEOMETRY = {
    "platform_radius": {"kind": "nonneg", "default": 0.04,
                        "doc": "distance from P to each leg's platform-side joint centre, m"},
    "parallelogram_width": {"kind": "length", "default": 0.08,
                            "doc": "distance between the two bars of a parallelogram, m"},
}


def _pa_bodies(L):
    return (f"slider_{L}", f"proximal_{L}", f"bar1_{L}", f"bar2_{L}", f"distal_{L}")


class Orthoglide(ParallelRobot):
    """3PRPaR Orthoglide (eq. 3 and 6 of the reference paper)."""

    KIND = "orthoglide-3prpar"
    TITLE = "Orthoglide (3PRPaR, three coupled motions)"
    GEOMETRY = {
        **{f"l4{L}": {"kind": "length", "doc": f"parallelogram bar length of leg {L}, m"} for L in "abc"},
        **{f"l7{L}": {"kind": "number", "doc": f"actuator offset of leg {L}: q = x + S + l7, m"} for L in "abc"},
        **PA_GEOMETRY,
    }
    PASSIVE_JOINTS = tuple(f"phi{j}{L}" for L in "abc" for j in (2, 3))
    LEG_TYPES = (PRPaRLeg, PRPaRLeg, PRPaRLeg)
    BODIES = _pa_bodies("a") + _pa_bodies("b") + _pa_bodies("c") + ("platform", "payload")

    def _build_legs(self, g):
        return (PRPaRLeg("a", np.column_stack([X, Y, Z]), g),
                PRPaRLeg("b", np.column_stack([Y, Z, X]), g),
                PRPaRLeg("c", np.column_stack([Z, X, Y]), g))

    def _forward(self, q):
        """Intersection of three spheres centred at c_i e_i (c_i = q_i - l7_i), radii l4_i.

        Of the two intersections (mirror images through the plane of the centres) the one
        on the origin side of that plane is the reference assembly mode (det A > 0).
        """
        c = q - np.array([leg.l7 for leg in self.legs])
        l2 = np.array([leg.l4 for leg in self.legs]) ** 2
        centres = c[:, :, None] * np.eye(3)[None]          # (N, 3 spheres, 3)
        p1, p2, p3 = centres[:, 0], centres[:, 1], centres[:, 2]
        ex = p2 - p1
        d = np.linalg.norm(ex, axis=1)
        with np.errstate(divide="ignore", invalid="ignore"):
            ex = ex / d[:, None]
            t = p3 - p1
            i = np.einsum("ij,ij->i", ex, t)
            ey = t - i[:, None] * ex
            jn = np.linalg.norm(ey, axis=1)
            ey = ey / jn[:, None]
            ez = np.cross(ex, ey)
            x = (l2[0] - l2[1] + d * d) / (2 * d)
            y = (l2[0] - l2[2] + i * i + jn * jn - 2 * i * x) / (2 * jn)
            h2 = l2[0] - x * x - y * y
            ok = (h2 >= 0) & (d > 0) & (jn > 0)
            h = np.sqrt(np.where(ok, h2, 0.0))
            base = p1 + x[:, None] * ex + y[:, None] * ey
            # choose the root on the origin side of the plane through the centres
            side = np.einsum("ij,ij->i", -p1, ez)
            sgn = np.where(side >= 0, 1.0, -1.0)
            P = base + (sgn * h)[:, None] * ez
        ok &= np.all(np.isfinite(P), axis=1)
        return np.where(ok[:, None], P, 0.0), ok
