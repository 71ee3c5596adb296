"""Closed-form kinematics of both architectures (issue 2, "must show").

Every check compares the model with something independent: its own inverse (FK o IK), central
finite differences, the paper's eq. 2, 3, 5, 6 written out again here, and special points.
"""

from __future__ import annotations

import numpy as np
import pytest

import workbench

ROBOTS = ["orthoglide", "1prrr-2prpar"]

from tolerance import assert_rel_close  # noqa: E402
from unequal_legs import UNEQUAL  # noqa: E402  (tests/unequal_legs.py)

# compares numerical code paths: .ci/portable runs it again with another machine's rounding
pytestmark = pytest.mark.numerics


def reachable_poses(robot, n, seed, half=0.12, mask="all"):
    """``n`` seeded random poses in the cube [-half, half]^3 that pass ``within_limits``."""
    rng = np.random.default_rng(seed)
    out = []
    count = 0
    while count < n:
        P = rng.uniform(-half, half, (2 * n, 3))
        P = P[robot.within_limits(P)[mask]]
        out.append(P)
        count += len(P)
    return np.concatenate(out)[:n]


def smooth_path(t):
    """A smooth platform path inside the workspace with its exact velocity and acceleration."""
    A = np.array([0.06, 0.05, 0.065])
    w = np.array([1.3, 2.1, 0.7])
    ph = np.array([0.2, 1.0, -0.5])
    c = np.array([0.01, -0.02, 0.0])
    arg = w * t[:, None] + ph
    P = c + A * np.sin(arg)
    v = A * w * np.cos(arg)
    a = -A * w * w * np.sin(arg)
    return P, v, a


@pytest.fixture(params=ROBOTS)
def robot(request):
    return workbench.load_robot(request.param)


@pytest.fixture(params=ROBOTS)
def unequal_robot(request):
    return workbench.load_robot(request.param, overrides=UNEQUAL[request.param])


# --- paper's formulas, written out independently of workbench/robots ------------------------
def paper_igm(kind, g, P):
    """eq. 2 (1PRRR+2PRPaR) and eq. 3 (Orthoglide)."""
    x, y, z = P.T
    q2 = np.sqrt(g["l4b"] ** 2 - z ** 2 - x ** 2) + g["l7b"] + y
    q3 = np.sqrt(g["l4c"] ** 2 - x ** 2 - y ** 2) + g["l7c"] + z
    if kind == "1prrr-2prpar":
        q1 = x + g["l7a"]
    else:
        q1 = np.sqrt(g["l4a"] ** 2 - y ** 2 - z ** 2) + g["l7a"] + x
    return np.stack([q1, q2, q3], -1)


def paper_inverse_jacobian(kind, g, P):
    """eq. 5 (1PRRR+2PRPaR) and eq. 6 (Orthoglide), entry by entry."""
    x, y, z = P.T
    n = len(P)
    Sb = np.sqrt(g["l4b"] ** 2 - z ** 2 - x ** 2)
    Sc = np.sqrt(g["l4c"] ** 2 - x ** 2 - y ** 2)
    J = np.zeros((n, 3, 3))
    if kind == "1prrr-2prpar":
        J[:, 0, 0], J[:, 0, 1], J[:, 0, 2] = 1.0, 0.0, 0.0
    else:
        Sa = np.sqrt(g["l4a"] ** 2 - y ** 2 - z ** 2)
        J[:, 0, 0], J[:, 0, 1], J[:, 0, 2] = 1.0, -y / Sa, -z / Sa
    J[:, 1, 0], J[:, 1, 1], J[:, 1, 2] = -x / Sb, 1.0, -z / Sb
    J[:, 2, 0], J[:, 2, 1], J[:, 2, 2] = -x / Sc, -y / Sc, 1.0
    return J


def kind_of(robot):
    return "1prrr-2prpar" if robot.kind == "1PRRR+2PRPaR" else "orthoglide"


def paper_geometry(robot):
    """The paper's parameters of a robot on the world axes: l4, l3 and l7 = (c - o) . e."""
    g = dict(robot.geometry)
    for leg in robot.legs:
        g[f"l7{leg.label}"] = float((leg.c - leg.o) @ leg.e)
    return g


# --- geometry round trips --------------------------------------------------------------------
def test_fk_of_ik_10000_poses(robot):
    P = reachable_poses(robot, 10_000, seed=1)
    assert len(P) == 10_000
    q, _, ok = robot.solve_ik(P)
    assert ok.all()
    Pf, okf = robot.forward_arrays(q)
    assert okf.all()
    np.testing.assert_allclose(Pf, P, rtol=0, atol=1e-12)
    # the public API agrees and masks nothing here
    qm = robot.inverse_kinematics(P)
    assert not np.ma.is_masked(qm)
    Pm = robot.forward_kinematics(qm.data)
    assert not np.ma.is_masked(Pm)
    np.testing.assert_allclose(Pm.data, P, rtol=0, atol=1e-12)


def test_ik_of_fk(robot):
    """The other way round: random actuator positions from reachable poses, perturbed."""
    P = reachable_poses(robot, 2000, seed=2)
    q, _, _ = robot.solve_ik(P)
    q = q + np.random.default_rng(3).uniform(-2e-3, 2e-3, q.shape)
    Pf, ok = robot.forward_arrays(q)
    assert ok.mean() > 0.99
    qb, _, okb = robot.solve_ik(Pf[ok])
    assert okb.all()
    np.testing.assert_allclose(qb, q[ok], rtol=0, atol=1e-12)


def test_igm_matches_paper_eq2_eq3(robot):
    P = reachable_poses(robot, 1000, seed=4)
    q, _, _ = robot.solve_ik(P)
    np.testing.assert_allclose(q, paper_igm(kind_of(robot), paper_geometry(robot), P), rtol=0, atol=1e-14)


def test_q1_equals_x_plus_l7a_for_1prrr():
    robot = workbench.load_robot("1prrr-2prpar")
    P = reachable_poses(robot, 1000, seed=5)
    q, Jinv, _ = robot.solve_ik(P)
    np.testing.assert_allclose(q[:, 0], P[:, 0] + paper_geometry(robot)["l7a"], rtol=0, atol=1e-15)
    # q1 is decoupled: its row of J_h^-1 is (1, 0, 0) everywhere
    np.testing.assert_array_equal(Jinv[:, 0, :], np.broadcast_to([1.0, 0.0, 0.0], (1000, 3)))


# --- Jacobians -------------------------------------------------------------------------------
def test_inverse_jacobian_matches_paper_eq5_eq6(robot):
    P = reachable_poses(robot, 1000, seed=6)
    _, Jinv, _ = robot.solve_ik(P)
    ref = paper_inverse_jacobian(kind_of(robot), paper_geometry(robot), P)
    for i in range(3):
        for j in range(3):
            np.testing.assert_allclose(Jinv[:, i, j], ref[:, i, j], rtol=1e-13, atol=1e-15,
                                       err_msg=f"J_h^-1[{i},{j}]")
    np.testing.assert_allclose(robot.inverse_jacobian(P).data, ref, rtol=1e-13, atol=1e-15)


def test_inverse_jacobian_vs_central_differences(robot):
    P = reachable_poses(robot, 500, seed=7)
    _, Jinv, _ = robot.solve_ik(P)
    h = 1e-6
    fd = np.empty_like(Jinv)
    for j in range(3):
        d = np.zeros(3)
        d[j] = h
        qp, _, _ = robot.solve_ik(P + d)
        qm, _, _ = robot.solve_ik(P - d)
        fd[:, :, j] = (qp - qm) / (2 * h)
    np.testing.assert_allclose(Jinv, fd, rtol=0, atol=2e-8)


def test_jacobian_times_inverse_is_identity(robot):
    P = reachable_poses(robot, 1000, seed=8)
    J = robot.jacobian(P)
    Jinv = robot.inverse_jacobian(P)
    assert not np.ma.is_masked(J)
    np.testing.assert_allclose(J.data @ Jinv.data, np.broadcast_to(np.eye(3), (1000, 3, 3)),
                               rtol=0, atol=1e-12)
    np.testing.assert_allclose(Jinv.data @ J.data, np.broadcast_to(np.eye(3), (1000, 3, 3)),
                               rtol=0, atol=1e-12)


def test_jacobian_vs_fk_differences(robot):
    """J_h = dP/dq from central differences of the forward model (independent of J_h^-1)."""
    P = reachable_poses(robot, 300, seed=9)
    q, _, _ = robot.solve_ik(P)
    h = 1e-6
    fd = np.empty((len(P), 3, 3))
    for j in range(3):
        d = np.zeros(3)
        d[j] = h
        fd[:, :, j] = (robot.forward_arrays(q + d)[0] - robot.forward_arrays(q - d)[0]) / (2 * h)
    np.testing.assert_allclose(robot.jacobian(P).data, fd, rtol=0, atol=1e-7)


def test_velocity_matrices(robot):
    """A v = B qdot with J_h^-1 = B^-1 A."""
    P = reachable_poses(robot, 500, seed=10)
    A, B, ok = robot.velocity_matrices(P)
    assert ok.all()
    _, Jinv, _ = robot.solve_ik(P)
    np.testing.assert_allclose(np.linalg.solve(B, A), Jinv, rtol=0, atol=1e-13)


def test_orthoglide_isotropic_point():
    robot = workbench.load_robot("orthoglide")
    P0 = np.zeros((1, 3))
    np.testing.assert_allclose(robot.jacobian(P0).data[0], np.eye(3), rtol=0, atol=1e-15)
    np.testing.assert_allclose(robot.inverse_jacobian(P0).data[0], np.eye(3), rtol=0, atol=1e-15)
    assert float(robot.condition_number(P0)[0]) == pytest.approx(1.0, abs=1e-14)
    q = robot.inverse_kinematics(P0).data[0]
    np.testing.assert_allclose(q, [0.31 + 0.05] * 3, rtol=0, atol=1e-15)


def test_orthoglide_cyclic_symmetry():
    """With equal legs, q(y, z, x) = (q2, q3, q1)(x, y, z) and J_h^-1 permutes alike."""
    robot = workbench.load_robot("orthoglide")
    P = reachable_poses(robot, 1000, seed=11)
    Pc = P[:, [1, 2, 0]]
    q, Jinv, _ = robot.solve_ik(P)
    qc, Jinvc, _ = robot.solve_ik(Pc)
    np.testing.assert_allclose(qc, q[:, [1, 2, 0]], rtol=0, atol=1e-15)
    perm = [1, 2, 0]
    np.testing.assert_allclose(Jinvc, Jinv[:, perm][:, :, perm], rtol=0, atol=1e-15)
    th, _ = robot.joint_coordinates(P)
    thc, _ = robot.joint_coordinates(Pc)
    np.testing.assert_allclose(thc, np.concatenate([th[:, 3:6], th[:, 6:9], th[:, 0:3]], -1),
                               rtol=0, atol=1e-14)


def test_condition_number_vs_svd(robot):
    P = reachable_poses(robot, 500, seed=12)
    J = robot.jacobian(P).data
    s = np.linalg.svd(J, compute_uv=False)
    np.testing.assert_allclose(robot.condition_number(P).data, s[:, 0] / s[:, -1], rtol=1e-12)


# --- velocity and acceleration maps -----------------------------------------------------------
def test_acceleration_map_vs_finite_differences(robot):
    """qdot = J_h^-1 v and qddot = J_h^-1 a + (J_h^-1)' v against differences of the IGM."""
    t = np.linspace(0.0, 3.0, 301)
    h = 1e-4
    P, v, a = smooth_path(t)
    assert robot.within_limits(P)["all"].all()
    qp = robot.solve_ik(smooth_path(t + h)[0])[0]
    q0 = robot.solve_ik(P)[0]
    qm = robot.solve_ik(smooth_path(t - h)[0])[0]
    qd_fd = (qp - qm) / (2 * h)
    qdd_fd = (qp - 2 * q0 + qm) / h ** 2
    np.testing.assert_allclose(robot.actuator_velocities(P, v), qd_fd, rtol=0, atol=1e-8)
    np.testing.assert_allclose(robot.actuator_accelerations(P, v, a), qdd_fd, rtol=0, atol=2e-6)
    # the J_h^-1-dot v term alone is not zero on this path for the coupled legs
    assert np.abs(robot.inverse_jacobian_dot_v(P, v)[:, 1:]).max() > 1e-3


def test_joint_rates_and_accelerations_vs_finite_differences(robot):
    t = np.linspace(0.0, 3.0, 301)
    h = 1e-4
    P, v, a = smooth_path(t)
    thp = robot.joint_coordinates(smooth_path(t + h)[0])[0]
    th0, ok = robot.joint_coordinates(P)
    thm = robot.joint_coordinates(smooth_path(t - h)[0])[0]
    assert ok.all()
    dth = robot.joint_rates(th0, v)
    ddth = robot.joint_accelerations(th0, dth, a)
    np.testing.assert_allclose(dth, (thp - thm) / (2 * h), rtol=0, atol=1e-7)
    np.testing.assert_allclose(ddth, (thp - 2 * th0 + thm) / h ** 2, rtol=0, atol=5e-6)
    th1, dth1, ddth1, ok1 = robot.motion(P, v, a)
    assert ok1.all()
    np.testing.assert_array_equal(th1, th0)
    np.testing.assert_allclose(dth1, dth, rtol=0, atol=1e-15)
    np.testing.assert_allclose(ddth1, ddth, rtol=0, atol=1e-12)
    # actuator entries of the joint motion agree with the actuator maps
    np.testing.assert_allclose(dth[:, [0, 3, 6]], robot.actuator_velocities(P, v), atol=1e-12)
    np.testing.assert_allclose(ddth[:, [0, 3, 6]], robot.actuator_accelerations(P, v, a),
                               atol=1e-9)


def test_leg_jacobians_vs_finite_differences(robot):
    P = reachable_poses(robot, 200, seed=13)
    th, _ = robot.joint_coordinates(P)
    h = 1e-6
    for i, leg in enumerate(robot.legs):
        ti = th[:, 3 * i:3 * i + 3]
        np.testing.assert_allclose(leg.point(ti), P, rtol=0, atol=1e-13)
        fd = np.empty((len(P), 3, 3))
        for j in range(3):
            d = np.zeros(3)
            d[j] = h
            fd[:, :, j] = (leg.point(ti + d) - leg.point(ti - d)) / (2 * h)
        np.testing.assert_allclose(leg.jacobian(ti), fd, rtol=0, atol=1e-8)


def test_constraints_vanish_and_jacobian(robot):
    P = reachable_poses(robot, 200, seed=14)
    th, _ = robot.joint_coordinates(P)
    np.testing.assert_allclose(robot.constraint_residual(th), 0.0, atol=1e-13)
    G = robot.constraint_jacobian(th)
    h = 1e-6
    for j in range(9):
        d = np.zeros(9)
        d[j] = h
        fd = (robot.constraint_residual(th + d) - robot.constraint_residual(th - d)) / (2 * h)
        np.testing.assert_allclose(G[:, :, j], fd, rtol=0, atol=1e-8)


# --- body frames -------------------------------------------------------------------------------
def _check_body_frames(robot, P):
    th, ok = robot.joint_coordinates(P)
    assert ok.all()
    frames = robot.body_frames(th)
    assert set(frames) == set(robot.body_names) == set(robot.bodies)
    n = len(P)
    for name, (R, o) in frames.items():
        assert R.shape == (n, 3, 3) and o.shape == (n, 3), name
        np.testing.assert_allclose(R @ np.swapaxes(R, 1, 2), np.broadcast_to(np.eye(3), R.shape),
                                   atol=1e-14, err_msg=name)
        np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-14, err_msg=name)
    np.testing.assert_allclose(frames["platform"][1], P, atol=1e-13)
    np.testing.assert_allclose(frames["payload"][1], P, atol=1e-13)
    for i, leg in enumerate(robot.legs):
        L = leg.label
        q = th[:, 3 * i]
        C = P + leg.c                               # platform-side joint centre
        B = frames[f"slider_{L}"][1]                # slider joint centre
        # the slider stays on its rail at B = o + q e
        np.testing.assert_allclose(B, leg.o + q[:, None] * leg.e, atol=1e-14)
        np.testing.assert_allclose(frames[f"slider_{L}"][0], np.broadcast_to(leg.E, (n, 3, 3)))
        if leg.type_name == "PRPaR":
            Rp, Op = frames[f"proximal_{L}"]
            Rd, Od = frames[f"distal_{L}"]
            np.testing.assert_allclose(Op, B, atol=1e-14)
            np.testing.assert_allclose(Od, C, atol=1e-13)
            np.testing.assert_allclose(Rd, Rp, atol=1e-14)   # parallelogram: distal parallel to proximal
            for bar, sgn in ((f"bar1_{L}", 1.0), (f"bar2_{L}", -1.0)):
                Rb, Ob = frames[bar]
                half = sgn * 0.5 * leg.w * Rp[:, :, 1]       # along the proximal's axis f
                np.testing.assert_allclose(Rp[:, :, 1], np.broadcast_to(leg.f, (n, 3)), atol=1e-14)
                # the bar starts at the platform joint and ends at the slider joint, length l4
                np.testing.assert_allclose(Ob, C + half, atol=1e-13)
                end = Ob + leg.l4 * Rb[:, :, 0]
                np.testing.assert_allclose(end, B + half, atol=1e-13)
                u = (B - C) / np.linalg.norm(B - C, axis=1)[:, None]
                np.testing.assert_allclose(Rb[:, :, 0], u, atol=1e-13)
                np.testing.assert_allclose(np.linalg.norm(B - C, axis=1), leg.l4, atol=1e-13)
                # bar turns about the proximal's z axis: its z axis stays the proximal's z
                np.testing.assert_allclose(Rb[:, :, 2], Rp[:, :, 2], atol=1e-14)
        else:
            R3, O3 = frames[f"link3_{L}"]
            R4, O4 = frames[f"link4_{L}"]
            np.testing.assert_allclose(O3, B, atol=1e-14)
            np.testing.assert_allclose(O3 + leg.l3 * R3[:, :, 1], O4, atol=1e-13)   # links meet
            np.testing.assert_allclose(O4 + leg.l4 * R4[:, :, 1], C, atol=1e-13)    # end at C
            for R in (R3, R4):                                                      # axes along e
                np.testing.assert_allclose(R[:, :, 0], np.broadcast_to(leg.e, (n, 3)), atol=1e-14)
    coms = robot.body_com_positions(th)
    for name, (R, o) in frames.items():
        np.testing.assert_allclose(coms[name], o + R @ robot.bodies[name].com, atol=1e-15)


def test_body_frames_consistent(robot):
    _check_body_frames(robot, reachable_poses(robot, 500, seed=15))


def test_bar_com_at_midpoint_of_bundled_files(robot):
    """The bundled bars have their centre of mass halfway between their two joints."""
    P = reachable_poses(robot, 50, seed=16)
    th, _ = robot.joint_coordinates(P)
    frames = robot.body_frames(th)
    coms = robot.body_com_positions(th)
    for leg in robot.legs:
        if leg.type_name != "PRPaR":
            continue
        for bar in (f"bar1_{leg.label}", f"bar2_{leg.label}"):
            R, o = frames[bar]
            np.testing.assert_allclose(coms[bar], o + 0.5 * leg.l4 * R[:, :, 0], atol=1e-13)


# --- unequal legs ----------------------------------------------------------------------------------
def test_unequal_legs(unequal_robot):
    robot = unequal_robot
    g = paper_geometry(robot)
    assert len({g["l4a"], g["l4b"], g["l4c"]}) == 3
    assert len({g["l7a"], g["l7b"], g["l7c"]}) == 3
    P = reachable_poses(robot, 2000, seed=17, half=0.09, mask="passive")
    q, Jinv, ok = robot.solve_ik(P)
    assert ok.all()
    np.testing.assert_allclose(q, paper_igm(kind_of(robot), g, P), rtol=0, atol=1e-14)
    np.testing.assert_allclose(Jinv, paper_inverse_jacobian(kind_of(robot), g, P),
                               rtol=1e-13, atol=1e-15)
    Pf, okf = robot.forward_arrays(q)
    assert okf.all()
    np.testing.assert_allclose(Pf, P, rtol=0, atol=1e-12)
    J = robot.jacobian(P).data
    np.testing.assert_allclose(J @ Jinv, np.broadcast_to(np.eye(3), J.shape), atol=1e-12)
    h = 1e-6
    for j in range(3):
        d = np.zeros(3)
        d[j] = h
        fd = (robot.solve_ik(P + d)[0] - robot.solve_ik(P - d)[0]) / (2 * h)
        np.testing.assert_allclose(Jinv[:, :, j], fd, rtol=0, atol=2e-8)
    _check_body_frames(robot, P[:200])
    th, _ = robot.joint_coordinates(P)
    np.testing.assert_allclose(robot.constraint_residual(th), 0.0, atol=1e-13)


def test_unequal_legs_break_orthoglide_symmetry():
    robot = workbench.load_robot("orthoglide", overrides=UNEQUAL["orthoglide"])
    P = np.array([[0.01, 0.02, 0.03]])
    q = robot.solve_ik(P)[0]
    qc = robot.solve_ik(P[:, [1, 2, 0]])[0]
    assert np.abs(qc - q[:, [1, 2, 0]]).max() > 1e-3


# --- masks for unreachable poses ---------------------------------------------------------------------
def test_unreachable_poses_are_masked_not_nan(robot):
    P = np.array([[0.0, 0.0, 0.0], [0.0, 0.5, 0.5], [0.0, 0.0, 0.0]])
    q, Jinv, ok = robot.solve_ik(P)
    assert ok.tolist() == [True, False, True]
    qm = robot.inverse_kinematics(P)
    assert qm.mask[:, 0].tolist() == [False, True, False]
    assert np.all(np.isfinite(qm.data))
    Jm = robot.jacobian(P)
    assert Jm.mask[1].all() and not Jm.mask[0].any()
    assert np.all(np.isfinite(Jm.data))
    Pm = robot.forward_kinematics(np.array([[10.0, 10.0, 10.0]]))
    assert np.ma.is_masked(Pm) and np.all(np.isfinite(Pm.data))
    lim = robot.within_limits(P)
    assert lim["all"].tolist() == [True, False, True]


@pytest.mark.parametrize("name", ROBOTS)
def test_leg_skeletons_have_the_link_lengths_and_meet_the_platform(name):
    """Every drawn segment has its link's length; each leg ends at C = P + r e on the platform."""
    robot = workbench.load_robot(name)
    P = reachable_poses(robot, 200, seed=11)
    theta, ok = robot.joint_coordinates(P)
    assert ok.all()
    for i, leg in enumerate(robot.legs):
        th = theta[:, 3 * i:3 * i + 3]
        segs, joints, C = leg.skeleton(th)
        np.testing.assert_allclose(C, P + leg.c, atol=1e-12)
        lengths = np.linalg.norm(segs[:, :, 1] - segs[:, :, 0], axis=-1)
        expected = ([leg.l4, leg.l4, leg.w, leg.w] if leg.type_name == "PRPaR"
                    else [leg.l3, leg.l4])
        np.testing.assert_allclose(lengths, np.broadcast_to(expected, lengths.shape), atol=1e-12)
        # the slider end of the drawing sits on the rail at B = o + q e
        B = leg.slider_position(th[:, 0])
        half_width = 0.5 * getattr(leg, "w", 0.0)
        d = np.min(np.linalg.norm(joints - B[:, None], axis=-1), axis=1)
        np.testing.assert_allclose(d, half_width, atol=1e-12)


@pytest.mark.parametrize("name", ROBOTS)
def test_velocity_rows_against_finite_differences(name):
    """A v = B qdot holds for qdot from central differences of the IGM along v."""
    robot = workbench.load_robot(name)
    P = reachable_poses(robot, 100, seed=12)
    v = np.random.default_rng(13).normal(size=P.shape)
    h = 1e-6
    qdot = (robot.solve_ik(P + h * v)[0] - robot.solve_ik(P - h * v)[0]) / (2 * h)
    A, B, ok = robot.velocity_matrices(P)
    assert ok.all()
    np.testing.assert_allclose((A @ v[..., None])[..., 0], (B @ qdot[..., None])[..., 0],
                               atol=1e-8)


@pytest.mark.parametrize("name", ["orthoglide", "1prrr-2prpar", "2prrr-1prpar", "3prrr",
                                  "linear-delta"])
def test_motion_of_a_batch_with_unreachable_poses(name):
    """``motion`` over poses some of which are unreachable: the reachable rows are those of the
    reachable poses alone (no singular placeholder for the others), the others NaN."""
    r = workbench.load_robot(name)
    rng = np.random.default_rng(5)
    P = rng.uniform(-0.04, 0.04, (6, 3))
    P[[1, 4]] = [5.0, 5.0, 5.0]
    v, a = rng.normal(0, 0.1, (6, 3)), rng.normal(0, 1.0, (6, 3))
    th, dth, ddth, ok = r.motion(P, v, a)
    assert ok.tolist() == [True, False, True, True, False, True]
    th1, dth1, ddth1, ok1 = r.motion(P[ok], v[ok], a[ok])
    # a batch of six and one of four: OpenBLAS rounds a row of the poses' leg-frame products by
    # its place in the batch, per CPU; 1e-12 of the largest rate (a placeholder row in the
    # solve would change far more)
    assert_rel_close(dth[ok], dth1)
    assert_rel_close(ddth[ok], ddth1)
    assert np.isnan(dth[~ok]).all() and np.isnan(ddth[~ok]).all()
