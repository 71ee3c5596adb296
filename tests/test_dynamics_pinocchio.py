"""Closed-form Lagrange inverse dynamics vs Pinocchio constrained dynamics (issue 4, item 3).

Pinocchio's model is built independently from the same robot description
(:mod:`workbench.verify.pinocchio_model`): its own tree, loop closures, RNEA and
``constraintDynamics``; it shares only the platform trajectory and the geometry.
"""

from __future__ import annotations

import numpy as np
import pytest

import workbench

from workbench.analysis.dynamics import (GRAVITY, DynamicsSettings,  # noqa: E402
                                         inverse_dynamics_cartesian, run_dynamics)
from workbench.analysis.trajectory import TrajectorySettings, run_trajectory  # noqa: E402
from workbench.verify.pinocchio_model import (PinocchioModel, PinocchioSettings,  # noqa: E402
                                              run_pinocchio)

# compares numerical code paths: .ci/portable runs it again with another machine's rounding
pytestmark = pytest.mark.numerics

ROBOTS = ["orthoglide", "1prrr-2prpar"]
from unequal_legs import UNEQUAL  # noqa: E402  (tests/unequal_legs.py)


@pytest.fixture(scope="module", params=ROBOTS)
def paper_case(request):
    """Robot, the paper-like trajectory (default quintic), closed-form and Pinocchio results."""
    robot = workbench.load_robot(request.param)
    tr = run_trajectory(robot, TrajectorySettings())
    dyn = run_dynamics(robot, tr, DynamicsSettings())
    res = run_pinocchio(robot, PinocchioSettings(gravity=GRAVITY, stride=2), tr, closed_form=dyn)
    return robot, tr, dyn, res


def test_closed_form_matches_pinocchio_along_paper_trajectory(paper_case):
    robot, tr, dyn, res = paper_case
    sc = res.scalars()
    assert sc["samples_ok"] == sc["samples"] == len(tr.t[::2])
    F_cf = dyn.F[::2]
    peak = np.abs(F_cf).max(axis=0)
    assert np.all(peak > 1.0)                                  # not a trivially small case
    np.testing.assert_allclose(res.F, F_cf, rtol=0, atol=1e-6 * peak.max())
    for i in range(3):
        assert np.abs(res.F[:, i] - F_cf[:, i]).max() <= 1e-6 * peak[i], f"F_q{i + 1}"
    assert max(sc["max_rel_diff_per_actuator"]) < 1e-6


def test_closed_form_forces_drive_pinocchio_to_planned_accelerations(paper_case):
    robot, tr, dyn, res = paper_case
    sc = res.scalars()
    a = tr.a[::2]
    np.testing.assert_allclose(res.a_round_trip_closed_form, a, rtol=0,
                               atol=1e-6 * np.abs(a).max())
    assert sc["round_trip_error_closed_form"] < 1e-6
    assert sc["round_trip_error"] < 1e-9


@pytest.mark.parametrize("name", ROBOTS)
def test_static_equilibrium_both_engines(name):
    robot = workbench.load_robot(name)
    rng = np.random.default_rng(3)
    P = rng.uniform(-0.09, 0.09, (40, 3))
    P = P[robot.within_limits(P)["all"]][:15]
    zero = np.zeros_like(P)
    F_cf, _, ok = inverse_dynamics_cartesian(robot, P, zero, zero)
    F_pin, _ = PinocchioModel(robot, gravity=GRAVITY).inverse_dynamics(P, zero, zero)
    np.testing.assert_allclose(F_pin, F_cf, rtol=0, atol=1e-9 * np.abs(F_cf).max())


@pytest.mark.parametrize("name", ROBOTS)
def test_unequal_legs_random_motion(name):
    robot = workbench.load_robot(name, overrides=UNEQUAL[name])
    rng = np.random.default_rng(4)
    P = rng.uniform(-0.08, 0.08, (60, 3))
    P = P[robot.within_limits(P)["passive"]][:20]
    v = rng.normal(0, 0.5, P.shape)
    a = rng.normal(0, 5.0, P.shape)
    F_cf, _, ok = inverse_dynamics_cartesian(robot, P, v, a)
    assert ok.all()
    model = PinocchioModel(robot, gravity=GRAVITY)
    F_pin, _ = model.inverse_dynamics(P, v, a)
    np.testing.assert_allclose(F_pin, F_cf, rtol=0, atol=1e-9 * np.abs(F_cf).max())
    np.testing.assert_allclose(model.forward_dynamics(P, v, F_cf), a, rtol=0,
                               atol=1e-8 * np.abs(a).max())


@pytest.mark.parametrize("name", ROBOTS)
def test_waypoint_trajectory(name):
    robot = workbench.load_robot(name)
    st = TrajectorySettings(law="waypoints", duration=0.8, time_step=4e-3,
                            waypoints=((-0.05, -0.04, 0.0), (0.03, 0.05, -0.04),
                                       (0.06, -0.02, 0.05)))
    tr = run_trajectory(robot, st)
    dyn = run_dynamics(robot, tr)
    res = run_pinocchio(robot, PinocchioSettings(gravity=GRAVITY), tr, closed_form=dyn.F)
    assert max(res.scalars()["max_rel_diff_per_actuator"]) < 1e-6
    assert res.scalars()["round_trip_error_closed_form"] < 1e-6
