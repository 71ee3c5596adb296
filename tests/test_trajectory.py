"""Trajectories: exact boundary conditions, continuity at waypoints, time scaling, reachability."""

import json

import numpy as np
import pytest

import workbench
from workbench.analysis.trajectory import (
    Trajectory, TrajectoryResult, TrajectorySettings, minimum_duration, plan, plan_normalised,
    quintic_hermite, quintic_profile, run_trajectory)
from workbench.errors import InputError

# compares numerical code paths: .ci/portable runs it again with another machine's rounding
pytestmark = pytest.mark.numerics

ROBOTS = ("orthoglide", "1prrr-2prpar")
PAPER = TrajectorySettings()       # quintic [-0.06,-0.05,-0.04] -> [0.06,0.05,0.04] m, 0.6 s, 1 ms


@pytest.fixture(scope="module", params=ROBOTS)
def robot(request):
    return workbench.load_robot(request.param)


def test_paper_default_settings():
    assert PAPER.law == "quintic"
    assert PAPER.duration == 0.6 and PAPER.time_step == 1e-3
    np.testing.assert_array_equal(np.asarray(PAPER.waypoints),
                                  [[-0.06, -0.05, -0.04], [0.06, 0.05, 0.04]])


def test_quintic_boundary_conditions_exact():
    tr = plan(PAPER)
    assert len(tr.t) == 601 and tr.t[0] == 0.0 and tr.t[-1] == 0.6
    W = np.asarray(PAPER.waypoints)
    # exact, not approximate: the law hits the end points and rests there in floating point
    np.testing.assert_array_equal(tr.x[0], W[0])
    np.testing.assert_array_equal(tr.x[-1], W[1])
    for arr in (tr.v, tr.a):
        np.testing.assert_array_equal(arr[0], 0.0)
        np.testing.assert_array_equal(arr[-1], 0.0)


def test_quintic_profile_against_textbook_values():
    # s(1/2) = 1/2, peak velocity 15/8 at tau = 1/2, peak acceleration 10/sqrt(3) at
    # tau = (3 - sqrt(3))/6
    s, ds, dds = quintic_profile(np.array([0.5, (3 - np.sqrt(3)) / 6]))
    assert s[0] == pytest.approx(0.5, abs=1e-15)
    assert ds[0] == pytest.approx(15 / 8, rel=1e-15)
    assert dds[1] == pytest.approx(10 / np.sqrt(3), rel=1e-14)


def test_velocity_and_acceleration_are_time_derivatives():
    """v and a against central finite differences of the sampled x and v (independent of the
    law's derivative formulas); also for the waypoint law, where the jerk jumps at the waypoints
    (quintic segments are C2, not C3): the central difference of v there errs by about
    h * (jerk jump) / 4, hence the looser tolerance."""
    wp = TrajectorySettings(law="waypoints", time_step=1e-4, duration=1.3,
                            waypoints=((0, 0, 0), (0.05, 0.02, -0.03), (-0.02, 0.06, 0.01),
                                       (0.04, -0.04, 0.05)))
    for st, tol in ((TrajectorySettings(time_step=1e-4), 1e-6), (wp, 2e-4)):
        tr = plan(st)
        h = tr.t[1] - tr.t[0]
        v_fd = (tr.x[2:] - tr.x[:-2]) / (2 * h)
        a_fd = (tr.v[2:] - tr.v[:-2]) / (2 * h)
        np.testing.assert_allclose(v_fd, tr.v[1:-1], rtol=0, atol=1e-6 * np.abs(tr.v).max())
        np.testing.assert_allclose(a_fd, tr.a[1:-1], rtol=0, atol=tol * np.abs(tr.a).max())


def test_quintic_hermite_matches_its_boundary_values():
    rng = np.random.default_rng(4)
    p0, v0, a0, p1, v1, a1 = rng.normal(size=(6, 3))
    h = 0.7
    x, v, a = quintic_hermite(p0, v0, a0, p1, v1, a1, h, np.array([0.0, h]))
    for got, want in ((x, (p0, p1)), (v, (v0, v1)), (a, (a0, a1))):
        np.testing.assert_allclose(got, np.array(want), rtol=1e-13, atol=1e-13)


def test_waypoints_passes_through_points_with_continuous_v_and_a():
    W = np.array([[0.0, 0.0, 0.0], [0.05, 0.02, -0.03], [-0.02, 0.06, 0.01], [0.04, -0.04, 0.05]])
    st = TrajectorySettings(law="waypoints", waypoints=tuple(map(tuple, W)), duration=1.0)
    chord = np.linalg.norm(np.diff(W, axis=0), axis=1)
    knots = np.concatenate([[0], np.cumsum(chord)]) / chord.sum()
    x, dx, ddx = plan_normalised(st, knots)
    np.testing.assert_allclose(x, W, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(dx[[0, -1]], 0.0)
    np.testing.assert_array_equal(ddx[[0, -1]], 0.0)
    # left and right limits at the interior waypoints
    eps = 1e-8
    inner = knots[1:-1]
    xl, vl, al = plan_normalised(st, inner - eps)
    xr, vr, ar = plan_normalised(st, inner + eps)
    scale_v, scale_a = np.abs(dx).max() + 1, np.abs(ddx).max() + 1
    np.testing.assert_allclose(xl, xr, rtol=0, atol=4 * eps * scale_v)
    np.testing.assert_allclose(vl, vr, rtol=0, atol=4 * eps * scale_a)
    # acceleration continuity: the jump is at most jerk * 2 eps (jerk bounded by ~1e4 here)
    np.testing.assert_allclose(al, ar, rtol=0, atol=1e5 * eps)
    # and the velocity at an interior waypoint is not trivially zero (a real through-motion)
    assert np.all(np.linalg.norm(dx[1:-1], axis=1) > 1e-3)


def test_paper_trajectory_reachable_for_both_robots(robot):
    res = run_trajectory(robot, PAPER)
    assert np.all(robot.within_limits(res.x)["all"])
    np.testing.assert_allclose(robot.constraint_residual(res.theta), 0.0, atol=1e-12)
    # joint-space velocities against finite differences of the IGM along the path
    h = res.t[1] - res.t[0]
    qd_fd = (res.q[2:] - res.q[:-2]) / (2 * h)
    np.testing.assert_allclose(qd_fd, res.qd[1:-1], rtol=0, atol=2e-5 * np.abs(res.qd).max())
    th_fd = (res.theta[2:] - res.theta[:-2]) / (2 * h)
    np.testing.assert_allclose(th_fd, res.dtheta[1:-1], rtol=0,
                               atol=2e-5 * np.abs(res.dtheta).max())
    s = res.scalars()
    json.dumps(s)
    assert s["samples"] == 601
    for ax, d in zip("xyz", (0.12, 0.10, 0.08)):
        assert s["platform_displacement"][ax] == pytest.approx(d, rel=1e-12)


def test_time_scaling_laws(robot):
    """qdot scales with 1/T and qddot with 1/T^2 along the same path."""
    a = run_trajectory(robot, TrajectorySettings(duration=0.6, samples=301))
    b = run_trajectory(robot, TrajectorySettings(duration=1.2, samples=301))
    np.testing.assert_allclose(b.x, a.x, rtol=0, atol=1e-15)
    np.testing.assert_allclose(b.qd, a.qd / 2, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(b.qdd, a.qdd / 4, rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize("vmax,amax", [(0.2, 0.0), (0.0, 0.5), (0.3, 0.8), (5.0, 50.0)])
def test_time_scaling_respects_actuator_limits(robot, vmax, amax):
    st = TrajectorySettings(max_actuator_velocity=vmax, max_actuator_acceleration=amax,
                            time_scaling="minimum", time_step=2e-4)
    res = run_trajectory(robot, st)
    qd, qdd = np.abs(res.qd).max(), np.abs(res.qdd).max()
    if vmax:
        assert qd <= vmax * (1 + 1e-9)
    if amax:
        assert qdd <= amax * (1 + 1e-9)
    # the smallest duration: at least one limit is reached (to the sampling of the peak)
    reached = [qd / vmax if vmax else 0.0, qdd / amax if amax else 0.0]
    assert max(reached) == pytest.approx(1.0, rel=1e-3)
    T = minimum_duration(robot, st)
    assert res.t[-1] == pytest.approx(T, rel=1e-15)
    # 'extend' keeps the longer of the two
    ext = plan(TrajectorySettings(max_actuator_velocity=vmax, max_actuator_acceleration=amax,
                                  time_scaling="extend"), robot)
    assert ext.t[-1] == pytest.approx(max(T, 0.6), rel=1e-15)


def test_unreachable_waypoint_named():
    robot = workbench.load_robot("orthoglide")
    st = TrajectorySettings(waypoints=((0, 0, 0), (0.0, 0.0, 0.4)))
    with pytest.raises(InputError) as exc:
        run_trajectory(robot, st)
    assert "waypoint 1" in str(exc.value) and exc.value.key == "waypoints[1]"


def test_path_leaving_workspace_names_time():
    # q1 = x + sqrt(l4^2 - y^2 - z^2) + l7 is largest at y = z = 0: a stroke limit of 0.29 m
    # admits both end points (q1 = 0.2834 m) but not the middle of the path (q1 = 0.30 m)
    # (q2 reaches 0.454 m at the end points: its stroke is widened to keep them reachable;
    # such a robot cannot reach its home pose, q1 = 0.36 m, so loading a file refuses it: the
    # description is built directly here, as the analysis sees it)
    from workbench.robots.description import deep_merge, read_toml, resolve_robot_path
    data = deep_merge(read_toml(resolve_robot_path("orthoglide")),
                      {"actuators": {"q1": [0.18, 0.29], "q2": [0.18, 0.46]}})
    robot = workbench.build_robot(workbench.robots.parse_robot(data))
    st = TrajectorySettings(waypoints=((-0.06, -0.1, 0.0), (-0.06, 0.1, 0.0)))
    with pytest.raises(InputError) as exc:
        run_trajectory(robot, st)
    msg = str(exc.value)
    assert "t = 0." in msg and "stroke" in msg and "Orthoglide" in msg


def test_invalid_settings_are_input_errors():
    for bad in (dict(law="cubic"), dict(waypoints=((0, 0, 0),)), dict(duration=-1.0),
                dict(waypoints=((0, 0, 0), (0.01, 0, 0), (0.02, 0, 0))),
                dict(max_actuator_velocity=-1.0), dict(time_scaling="fast"),
                dict(law="waypoints", waypoints=((0, 0, 0), (0, 0, 0)))):
        with pytest.raises(InputError):
            plan(TrajectorySettings(**bad))


def test_result_round_trip(robot):
    res = run_trajectory(robot, TrajectorySettings(samples=51))
    back = TrajectoryResult.from_saved(json.loads(json.dumps(res.scalars())), res.arrays())
    for k in Trajectory.ARRAYS:
        np.testing.assert_array_equal(getattr(back, k), getattr(res, k))
    assert back.scalars() == res.scalars()


def test_waypoint_times_put_each_waypoint_at_its_time():
    """With ``waypoint_times`` the path passes waypoint k at t_k (not at the chord-length
    time), at rest at both ends, and its velocity is continuous through the interior
    waypoints (one-sided differences agree)."""
    from workbench.analysis.trajectory import TrajectorySettings, plan
    from workbench.settings import validate_settings
    W = ((-0.05, -0.04, -0.03), (0.0, 0.02, 0.0), (0.04, 0.0, 0.03), (0.05, 0.04, 0.03))
    times = (0.0, 0.1, 0.45, 0.6)
    s = TrajectorySettings(law="waypoints", waypoints=W, duration=0.6, waypoint_times=times,
                           samples=6001)
    validate_settings(s)
    tr = plan(s)
    for tk, wk in zip(times, W):
        k = int(np.argmin(np.abs(tr.t - tk)))
        assert tr.t[k] == pytest.approx(tk, abs=1e-12)
        np.testing.assert_allclose(tr.x[k], wk, rtol=0, atol=1e-12)
    np.testing.assert_allclose(tr.v[[0, -1]], 0.0, atol=1e-12)
    dt = tr.t[1] - tr.t[0]
    for tk in times[1:-1]:
        k = int(np.argmin(np.abs(tr.t - tk)))
        left = (tr.x[k] - tr.x[k - 1]) / dt
        right = (tr.x[k + 1] - tr.x[k]) / dt
        np.testing.assert_allclose(left, right, atol=2e-3 * np.abs(tr.v).max())
    # the chord-length default passes the second waypoint at another time
    auto = plan(TrajectorySettings(law="waypoints", waypoints=W, duration=0.6, samples=6001))
    k = int(np.argmin(np.abs(auto.t - 0.1)))
    assert np.linalg.norm(auto.x[k] - np.array(W[1])) > 1e-3


@pytest.mark.parametrize("times, why", [((0.0, 0.3, 0.5), "to the duration"),
                                        ((0.0, 0.7, 0.6, 0.6)[:3], "increasing"),
                                        ((0.1, 0.3, 0.6), "from 0"),
                                        ((0.0, 0.6), "one per waypoint")])
def test_waypoint_times_are_checked(times, why):
    from workbench.analysis.trajectory import TrajectorySettings
    from workbench.errors import InputError
    from workbench.settings import validate_settings
    s = TrajectorySettings(law="waypoints", waypoints=((0, 0, 0), (0.01, 0, 0), (0.02, 0.01, 0)),
                           duration=0.6, waypoint_times=times)
    with pytest.raises(InputError) as e:
        validate_settings(s)
    assert e.value.key == "waypoint_times"
