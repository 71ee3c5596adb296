"""A leg of four coordinates and one constraint (``legtypes/prrr_hinge.py``: the PRRR leg with
its platform hinge as a coordinate, ``phi2 + phi3 + phi4 = 0``) through the solvers, against the
same mechanism declared with three coordinates (the bundled 1PRRR+2PRPaR robot), finite
differences and Pinocchio."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

import workbench
from workbench.analysis.dynamics import (generalized_forces, generalized_forces_lagrange,
                                         inverse_dynamics, solve_multipliers,
                                         solve_multipliers_dense)

from tolerance import assert_rel_close

# compares numerical code paths: .ci/portable runs it again with another machine's rounding
pytestmark = pytest.mark.numerics

HINGE = str(Path(__file__).parent / "data" / "prrr-hinge.toml")


@pytest.fixture(scope="module")
def pair():
    return workbench.load_robot(HINGE), workbench.load_robot("1prrr-2prpar")


def _poses(robot, n, seed):
    rng = np.random.default_rng(seed)
    P = rng.uniform(-0.09, 0.07, (4 * n, 3))
    return P[robot.within_limits(P)["all"]][:n]


def test_declaration(pair):
    hinge, _ = pair
    leg = hinge.legs[0]
    assert leg.n_coordinates == 4 and leg.CHAIN.n_independent == 3
    np.testing.assert_array_equal(leg.CONSTRAINT_MATRIX, [[0, 1, 1, 1]])
    assert hinge.leg_slices[0] == slice(0, 4) and hinge.leg_slices[-1].stop == 10
    assert hinge.n_constraints == 7
    assert hinge.joint_names[:4] == ["q_a", "phi2a", "phi3a", "phi4a"]


def test_kinematics_equal_the_three_coordinate_leg(pair):
    hinge, base = pair
    P = _poses(base, 300, 1)
    th, ok = hinge.joint_coordinates(P)
    th0, ok0 = base.joint_coordinates(P)
    assert ok.all() and ok0.all()
    # the hinge leg's first three coordinates are the PRRR leg's inverse itself, on the same P
    np.testing.assert_array_equal(np.delete(th, 3, 1), th0)
    np.testing.assert_allclose(hinge.constraint_residual(th), 0.0, atol=1e-15)
    np.testing.assert_allclose(hinge.forward_kinematics(hinge.inverse_kinematics(P)), P,
                               rtol=0, atol=1e-12)
    # the hinge leg names no kernel (numpy formulas), the PRRR leg takes the fused kernel: two
    # compiled paths, 1e-12 relative as the kernels' own agreement check
    assert_rel_close(hinge.inverse_jacobian(P), base.inverse_jacobian(P))


def test_joint_rates_and_accelerations_vs_finite_differences(pair):
    hinge, base = pair
    P = _poses(base, 40, 2)
    rng = np.random.default_rng(3)
    v, a = rng.normal(0, 0.5, P.shape), rng.normal(0, 5.0, P.shape)
    th, dth, ddth, ok = hinge.motion(P, v, a)
    h = 1e-6
    fd = (hinge.joint_coordinates(P + h * v)[0] - hinge.joint_coordinates(P - h * v)[0]) / (2 * h)
    np.testing.assert_allclose(dth, fd, rtol=0, atol=1e-7)
    assert np.abs(dth[:, 1] + dth[:, 2] + dth[:, 3]).max() < 1e-13      # G thetadot = 0
    # thetaddot: d/dt of the rates along the motion P(t) = P + v t + a t^2 / 2
    def rates(t):
        return hinge.motion(P + v * t + 0.5 * a * t * t, v + a * t, a)[1]
    np.testing.assert_allclose(ddth, (rates(h) - rates(-h)) / (2 * h), rtol=0, atol=2e-5)
    _, dth0, ddth0, _ = base.motion(P, v, a)
    np.testing.assert_allclose(np.delete(dth, 3, 1), dth0, rtol=0, atol=1e-13)
    np.testing.assert_allclose(np.delete(ddth, 3, 1), ddth0, rtol=0, atol=1e-10)


def test_dynamics_equal_the_three_coordinate_leg(pair):
    """Actuator forces and the platform closures' multipliers are those of the bundled robot;
    the hinge constraint's multiplier is the generalised force of phi4, zero: the closed form
    moves the platform as a point mass (its orientation is held, not driven)."""
    hinge, base = pair
    P = _poses(base, 200, 4)
    rng = np.random.default_rng(5)
    v, a = rng.normal(0, 0.5, P.shape), rng.normal(0, 5.0, P.shape)
    th, dth, ddth, _ = hinge.motion(P, v, a)
    th0, dth0, ddth0, _ = base.motion(P, v, a)
    F, lam = inverse_dynamics(hinge, th, dth, ddth)
    F0, lam0 = inverse_dynamics(base, th0, dth0, ddth0)
    assert lam.shape == (len(P), 7)
    np.testing.assert_allclose(F, F0, rtol=0, atol=1e-12 * np.abs(F0).max())
    np.testing.assert_allclose(lam[:, :6], lam0, rtol=0, atol=1e-12 * np.abs(lam0).max())
    # the hinge constraint carries no force: zero to the rounding of the 10 x 10 solve
    np.testing.assert_allclose(lam[:, 6], 0.0, rtol=0, atol=1e-12 * np.abs(lam0).max())
    tau = generalized_forces_lagrange(hinge, th, dth, ddth)
    np.testing.assert_allclose(tau, generalized_forces(hinge, th, dth, ddth), rtol=0,
                               atol=1e-12 * np.abs(tau).max())
    Fd, lamd = solve_multipliers_dense(hinge, th, tau)      # the 10 x 10 system itself
    Fb, lamb = solve_multipliers(hinge, th, tau)
    np.testing.assert_allclose(Fb, Fd, rtol=0, atol=1e-12 * np.abs(Fd).max())
    np.testing.assert_allclose(lamb, lamd, rtol=0, atol=1e-12 * np.abs(lamd).max())


def test_pinocchio_agrees(pair):
    from workbench.verify.pinocchio_model import PinocchioModel

    hinge, base = pair
    model = PinocchioModel(hinge)
    # the URDF's platform joint is phi4a itself
    row = model.T[model.model.joints[model.joint_ids["psi_a"]].idx_q]
    np.testing.assert_array_equal(row, np.eye(10)[3])
    P = _poses(base, 12, 6)
    rng = np.random.default_rng(7)
    v, a = rng.normal(0, 0.5, P.shape), rng.normal(0, 5.0, P.shape)
    th, dth, ddth, _ = hinge.motion(P, v, a)
    F, _ = inverse_dynamics(hinge, th, dth, ddth)
    Fp, _ = model.inverse_dynamics(P, v, a)
    np.testing.assert_allclose(Fp, F, rtol=0, atol=1e-9 * np.abs(F).max())


def test_a_coordinate_beyond_three_needs_a_constraint():
    from workbench.robots.chain import Constraint
    from workbench.robots.legs import Leg
    from workbench.robots.legtypes.prrr_hinge import PRRRHingeLeg

    loose = dataclasses.replace(PRRRHingeLeg.CHAIN, constraints=())
    with pytest.raises(TypeError, match=r"Loose .*4 coordinates, 0 constraints.*Constraint"):
        type("Loose", (Leg,), {"CHAIN": loose, "type_name": "loose"})
    extra = dataclasses.replace(PRRRHingeLeg.CHAIN, constraints=(
        PRRRHingeLeg.CHAIN.constraints[0], Constraint("more", {"phi2": 1})))
    with pytest.raises(TypeError, match=r"2 constraints"):
        type("Over", (Leg,), {"CHAIN": extra, "type_name": "over"})
