"""The declared kinematic chains (workbench/robots/chain.py) against the closed-form legs.

Every body frame, the platform joint C, every closure point and the platform's orientation
computed by composing the declared joints must equal the hand-derived frames of
workbench/robots/legs.py, on every bundled robot, at random reachable poses.
"""

from __future__ import annotations

import numpy as np
import pytest

from workbench.robots import chain as ch
from workbench.robots import load_robot

ROBOTS = ["orthoglide", "1prrr-2prpar", "2prrr-1prpar", "3prrr", "linear-delta"]


@pytest.mark.parametrize("name", ROBOTS)
def test_chain_frames_equal_the_closed_form_frames(name):
    robot = load_robot(name)
    rng = np.random.default_rng(7)
    P = rng.uniform(-0.08, 0.08, (200, 3))
    for leg in robot.legs:
        theta, _, ok = leg.inverse(P)
        theta = theta[ok]
        assert len(theta) > 50
        bodies, _ = ch.frames(leg.CHAIN, leg.params, leg.E, leg.o, theta)
        ref = leg.body_frames(theta)
        assert sorted(f"{r}_{leg.label}" for r in bodies) == sorted(ref)
        for role, (R, o) in bodies.items():
            R0, o0 = ref[f"{role}_{leg.label}"]
            np.testing.assert_allclose(R, R0, rtol=0, atol=1e-14)
            np.testing.assert_allclose(o, o0, rtol=0, atol=1e-14)
        end = leg.CHAIN.end
        Rb, ob = bodies[end.body]
        C = ob + Rb @ ch.vector(end.point, leg.params)
        np.testing.assert_allclose(C, leg.point(theta) + leg.c, rtol=0, atol=1e-14)
        for cl in leg.CHAIN.closures:          # the closure point is the parent's body origin
            Rc, oc = bodies[cl.child]
            np.testing.assert_allclose(oc + Rc @ ch.vector(cl.point, leg.params),
                                       bodies[cl.parent][1], rtol=0, atol=1e-14)
        psi = theta @ leg.CHAIN.coefficients(end.value)
        Rp = Rb @ ch._axis_rotation(np.array(end.hinge, float), psi)
        np.testing.assert_allclose(Rp, np.broadcast_to(leg.E, Rp.shape), rtol=0, atol=1e-14)
