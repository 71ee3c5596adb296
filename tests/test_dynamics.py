"""Closed-form inverse dynamics against independent answers.

* massless legs: virtual work on the platform and the sliders alone;
* energy balance: the actuators' work equals the change of T + V, with T and V computed from body
  velocities obtained by complex-step differentiation of ``robot.body_frames`` (not from the
  dynamics module's Jacobians);
* statics: at rest the forces are the gradient of the potential energy through the forward
  geometric model (finite differences);
* the loop closures hold along the trajectory.
"""

import json

import numpy as np
import pytest

import workbench
from workbench.analysis.dynamics import (
    DynamicsResult, DynamicsSettings, body_motions, inverse_dynamics, inverse_dynamics_cartesian,
    run_dynamics)
from workbench.analysis.dynamics import _inverse_dynamics_block_numpy as NUMPY_PATH
from workbench.analysis.trajectory import TrajectorySettings, run_trajectory

from tolerance import assert_decisions_agree

# compares numerical code paths: .ci/portable runs it again with another machine's rounding
pytestmark = pytest.mark.numerics

ROBOTS = ("orthoglide", "1prrr-2prpar")
G = 9.81
WAYPOINTS = TrajectorySettings(law="waypoints", duration=0.8, time_step=1e-4,
                               waypoints=((0, 0, 0), (0.05, 0.02, -0.03), (-0.02, 0.06, 0.01),
                                          (0.04, -0.04, 0.05)))


def leg_body_names(robot):
    return [n for n in robot.bodies if n not in ("platform", "payload")]


def random_inertia_overrides(robot, rng):
    """Every body gets a random mass, centre of mass offset and full (non-diagonal) inertia; the
    centre of mass of a link body stays on its link (anywhere along it: an off-link one is
    refused)."""
    out = {}
    links = robot.link_bodies()
    for name in robot.bodies:
        m = float(rng.uniform(0.05, 1.0))
        a, b, c = rng.uniform(0.01, 0.1, 3)
        p = m / 5 * np.array([b * b + c * c, a * a + c * c, a * a + b * b])
        Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        I = Q @ np.diag(p) @ Q.T
        com = rng.uniform(-0.05, 0.05, 3)
        if name in links:
            key, axis = links[name]
            frac = 0.5 + 10 * com[axis]                          # 0 to 1
            com = np.zeros(3)
            com[axis] = frac * robot.geometry[key]
        out[name] = {"mass": m, "com": [float(x) for x in com],
                     "inertia": [I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]]}
    return {"bodies": out}


def energies(robot, theta, dtheta, g=G, h=1e-30):
    """Kinetic and potential energy of every body, from complex-step body velocities.

    ``body_frames(theta + i h dtheta)`` has imaginary part ``h d/dt`` of each frame (exact to
    rounding): origin velocity ``Im(o)/h`` and ``Rdot = Im(R)/h``; ``R^T Rdot`` is the skew
    matrix of the body-frame angular velocity.

    Returns
    -------
    T, V : ndarray, shape (N,)
    """
    frames = robot.body_frames(theta + 1j * h * dtheta)
    T = np.zeros(len(theta))
    V = np.zeros(len(theta))
    for name, (R, o) in frames.items():
        b = robot.bodies[name]
        R, o = np.asarray(R, dtype=complex), np.asarray(o, dtype=complex)
        Rr, Rd = R.real, R.imag / h
        c = o.real + Rr @ b.com
        vc = o.imag / h + Rd @ b.com
        Om = np.swapaxes(Rr, 1, 2) @ Rd
        wb = np.stack([Om[:, 2, 1], Om[:, 0, 2], Om[:, 1, 0]], -1)
        T += 0.5 * b.mass * np.sum(vc * vc, 1) + 0.5 * np.einsum("ni,ij,nj->n", wb, b.inertia, wb)
        V += b.mass * g * c[:, 2]
    return T, V


@pytest.fixture(scope="module", params=ROBOTS)
def robot(request):
    return workbench.load_robot(request.param)


@pytest.fixture(scope="module")
def paper(robot):
    tr = run_trajectory(robot, TrajectorySettings())
    return tr, run_dynamics(robot, tr)


def test_body_motions_agree_with_body_frames(robot):
    rng = np.random.default_rng(1)
    P = rng.uniform(-0.08, 0.08, (50, 3))
    v, a = rng.normal(size=(2, 50, 3))
    th, dth, ddth, ok = robot.motion(P, v, a)
    assert ok.all()
    frames = robot.body_frames(th)
    bm = body_motions(robot, th, dth, ddth)
    assert set(bm) == set(frames) == set(robot.bodies)
    for name, (R, o) in frames.items():
        np.testing.assert_allclose(bm[name][1].R, R, rtol=0, atol=1e-15)
        np.testing.assert_allclose(bm[name][1].origin, o, rtol=0, atol=1e-15)


@pytest.mark.parametrize("traj", ["paper", "waypoints"])
def test_massless_legs_match_virtual_work(robot, traj):
    """Every leg body except the sliders massless: by virtual work
    ``F = J_h^T (m_platform + m_payload) (a + g e_z) + m_slider,i (qddot_i + g e_i . e_z)``
    (the platform translates, the sliders translate along their axes e_i)."""
    legs = [n for n in leg_body_names(robot) if not n.startswith("slider")]
    rm = workbench.load_robot(
        robot.description.source,
        overrides={"bodies": {n: {"mass": 0.0, "inertia": [0] * 6} for n in legs}})
    st = TrajectorySettings() if traj == "paper" else WAYPOINTS
    tr = run_trajectory(rm, st)
    F = run_dynamics(rm, tr).F
    _, Jinv, ok = rm.solve_ik(tr.x)
    assert ok.all()
    Jh = np.linalg.inv(Jinv)
    m_p = rm.bodies["platform"].mass + rm.bodies["payload"].mass
    f = m_p * (tr.a + G * np.array([0.0, 0.0, 1.0]))
    F_vw = np.einsum("nij,ni->nj", Jh, f)
    for i, leg in enumerate(rm.legs):
        F_vw[:, i] += rm.bodies[f"slider_{leg.label}"].mass * (tr.qdd[:, i] + G * leg.e[2])
    err = np.abs(F - F_vw).max() / np.abs(F_vw).max()
    assert err < 1e-9, err


def _check_energy_balance(robot, tr, dyn, gravity, rtol):
    T, V = energies(robot, tr.theta, tr.dtheta, g=gravity)
    E = (T + V) - (T[0] + V[0])
    W = dyn.energy.sum(axis=1)          # cumulative actuator work, J
    err = np.abs(W - E).max() / np.abs(E).max()
    assert err < rtol, err
    return err


def test_energy_balance_paper_trajectory(robot, paper):
    tr, dyn = paper
    _check_energy_balance(robot, tr, dyn, G, 1e-6)


def test_energy_balance_kinetic_only_full_inertia(robot):
    """Without gravity the work is the kinetic energy alone (a sharper check of the inertia
    terms); random masses, centre-of-mass offsets and full inertia tensors on every body."""
    kind = "orthoglide" if robot.kind == "3PRPaR" else "1prrr-2prpar"
    rr = workbench.load_robot(kind, overrides=random_inertia_overrides(robot,
                                                                       np.random.default_rng(7)))
    for st in (TrajectorySettings(), WAYPOINTS):
        tr = run_trajectory(rr, st)
        for g in (0.0, G):
            dyn = run_dynamics(rr, tr, DynamicsSettings(gravity=g))
            _check_energy_balance(rr, tr, dyn, g, 1e-6)


def test_static_equilibrium_is_gradient_of_potential(robot):
    """At rest F = dV/dq, V(q) the potential energy of every body at the pose of the forward
    geometric model; central differences in q."""
    rng = np.random.default_rng(3)
    P = rng.uniform(-0.08, 0.08, (8, 3))
    P = P[robot.within_limits(P)["all"]]
    assert len(P) >= 5
    q, _, _ = robot.solve_ik(P)
    zero = np.zeros_like(P)
    F, lam, ok = inverse_dynamics_cartesian(robot, P, zero, zero)
    assert ok.all()

    def V(qq):
        Pq, okq = robot.forward_arrays(qq)
        assert okq.all()
        th, _ = robot.joint_coordinates(Pq)
        com = robot.body_com_positions(th)
        return sum(robot.bodies[k].mass * G * c[:, 2] for k, c in com.items())

    h = 1e-5
    dV = np.empty_like(q)
    for i in range(3):
        dq = np.zeros(3)
        dq[i] = h
        dV[:, i] = (V(q + dq) - V(q - dq)) / (2 * h)
    np.testing.assert_allclose(F, dV, rtol=0, atol=1e-7 * np.abs(dV).max())
    # and with no gravity nothing is needed at rest
    F0, lam0, _ = inverse_dynamics_cartesian(robot, P, zero, zero, gravity=0.0)
    np.testing.assert_allclose(F0, 0.0, atol=1e-12)
    np.testing.assert_allclose(lam0, 0.0, atol=1e-12)


def test_constraints_hold_along_trajectory(robot, paper):
    tr, _ = paper
    np.testing.assert_allclose(robot.constraint_residual(tr.theta), 0.0, atol=1e-12)
    Gq = robot.constraint_jacobian(tr.theta)
    scale = np.abs(tr.dtheta).max()
    np.testing.assert_allclose(np.einsum("nij,nj->ni", Gq, tr.dtheta), 0.0, atol=1e-12 * scale)
    # acceleration level: d/dt (Gamma_theta thetadot) = 0, via finite differences in time
    h = tr.t[1] - tr.t[0]
    gd = np.einsum("nij,nj->ni", Gq, tr.dtheta)
    np.testing.assert_allclose((gd[2:] - gd[:-2]) / (2 * h), 0.0, atol=1e-9 * scale)


def test_paper_trajectory_numbers(robot, paper):
    tr, dyn = paper
    s = dyn.scalars()
    json.dumps(s)
    # the vertical actuator carries the weight: 4.3 kg * 9.81 within a factor 2 over the motion
    assert 10 < s["peak_force"]["q3"] < 60
    assert s["total_moving_mass"] == pytest.approx(4.3, rel=1e-12)
    np.testing.assert_allclose(dyn.power, dyn.F * tr.qd, rtol=0, atol=0)
    assert dyn.energy[0].tolist() == [0.0, 0.0, 0.0]


def test_chunking_and_result_round_trip(robot, paper):
    tr, dyn = paper
    F1, lam1 = inverse_dynamics(robot, tr.theta, tr.dtheta, tr.ddtheta, chunk=97)
    np.testing.assert_allclose(F1, dyn.F, rtol=0, atol=1e-12)
    np.testing.assert_allclose(lam1, dyn.lam, rtol=0, atol=1e-12)
    back = DynamicsResult.from_saved(json.loads(json.dumps(dyn.scalars())), dyn.arrays())
    assert back.scalars() == dyn.scalars()
    for k in DynamicsResult.ARRAYS:
        np.testing.assert_array_equal(getattr(back, k), getattr(dyn, k))


def test_cancel_between_chunks(robot, paper):
    from workbench.errors import Cancelled
    tr, _ = paper
    calls = []
    with pytest.raises(Cancelled):
        run_dynamics(robot, tr, DynamicsSettings(chunk=100), progress=lambda f, m: calls.append(f),
                     cancel=lambda: len(calls) >= 2)
    assert len(calls) == 2


@pytest.fixture(scope="module")
def both():
    out = {}
    for k in ROBOTS:
        r = workbench.load_robot(k)
        tr = run_trajectory(r, TrajectorySettings())
        out[k] = {"trajectory": tr, "dynamics": run_dynamics(r, tr)}
    return out


def test_comparison_claims_on_paper_trajectory(both):
    from workbench.analysis.comparison import compare

    robots = {k: workbench.load_robot(k) for k in ROBOTS}
    c = compare(both, robots, {k: robots[k].name for k in ROBOTS})
    json.dumps(c)
    claims = c["claims"]
    for claim in claims.values():
        assert set(claim) >= {"claim", "verdict", "reason", "evidence", "explanation", "figures"}
        assert claim["verdict"] in ("agrees", "disagrees", "not evaluated") and claim["reason"]
    # coupling read off J_h^-1: q1 of the 1PRRR+2PRPaR robot depends on x alone (eq. 2)
    st = c["structure"]["1prrr-2prpar"]
    assert st["q1"] == {"coupled": False, "axes": ["x"], "axis": "x"}
    assert st["q2"]["coupled"] and st["q3"]["coupled"]
    assert all(s["coupled"] for s in c["structure"]["orthoglide"].values())
    assert c["classes"] == {"orthoglide": "coupled", "1prrr-2prpar": "decoupled"}
    # (a) on travel: on this symmetric path every actuator travels exactly as far as the
    # platform (IGM eq. 3: same coupling term at both ends, q monotonic)
    assert claims["a_travel"]["verdict"] == "disagrees"
    for k in ROBOTS:
        for ax in "xyz":
            m = c["motion"][k][ax]
            assert m["travel_ratio"] == pytest.approx(1.0, rel=1e-6)
            assert m["range_ratio"] == pytest.approx(1.0, rel=1e-9)
            if c["structure"][k][m["actuator"]]["coupled"]:
                assert m["speed_ratio"] > 1.01
    # (a) as the paper plots it: q_i with its offset lies above x_i for every coupled actuator
    assert claims["a"]["verdict"] == "agrees"
    # (b): equal total mass; the decoupled robot needs larger peak forces on every actuator
    ev = claims["b"]["evidence"]
    assert ev["total_moving_mass"]["orthoglide"] == pytest.approx(
        ev["total_moving_mass"]["1prrr-2prpar"], rel=1e-12)
    assert claims["b"]["verdict"] == "agrees"
    peak = ev["peak_force"]
    assert all(peak["1prrr-2prpar"][q] > peak["orthoglide"][q] for q in ("q1", "q2", "q3"))
    # where leg a's link weight goes: the PRRR links load q3 more
    sh = ev["leg_weight_share_at_start"]
    assert sh["1prrr-2prpar"]["a"]["on_actuators"][2] > sh["orthoglide"]["a"]["on_actuators"][2]
    # a leg's links weigh 0.4 kg; at P = 0 an Orthoglide parallelogram leg a puts exactly half
    # of it on q3 by symmetry (checked here through leg_weight_share at the isotropic point)
    from workbench.analysis.comparison import leg_weight_share
    half = leg_weight_share(workbench.load_robot("orthoglide"), [0.0, 0.0, 0.0])["a"]
    np.testing.assert_allclose(half["on_actuators"], [0.0, 0.0, 0.2], atol=1e-12)
    # per-actuator rows agree with the result scalars and mark the lower peak force
    row = next(r for r in c["rows"] if r["quantity"] == "peak_force" and r["actuator"] == "q3")
    assert row["best"] == "orthoglide"
    assert row["values"]["orthoglide"] == both["orthoglide"]["dynamics"].scalars()["peak_force"]["q3"]


def test_dynamics_figures_svg(both, tmp_path):
    import xml.etree.ElementTree as ET

    from workbench.reporting import figures_dynamics as fd

    trs = {k: v["trajectory"] for k, v in both.items()}
    dys = {k: v["dynamics"] for k, v in both.items()}
    for name, fig in (("fig10", fd.fig_displacement(trs, 0)), ("fig15", fd.fig_force(dys, 2))):
        paths = fd.save_figure(fig, tmp_path / name)
        svg = paths["svg"].read_text()
        root = ET.fromstring(svg)                       # well-formed XML
        texts = ["".join(t.itertext()) for t in root.iter("{http://www.w3.org/2000/svg}text")]
        assert "time (s)" in texts
        for colour in fd.ROBOT_COLOURS[:2]:
            assert colour in svg
        # the legend names the robots, the second one last
        assert texts.index(next(t for t in texts if t.startswith("1PRRR"))) > \
            texts.index(next(t for t in texts if t.startswith("Orthoglide")))
        again = fd.save_figure(fig, tmp_path / f"{name}-again")["svg"]
        assert again.read_text() == svg.replace(f'id="{name}-', f'id="{name}-again-').replace(
            f'url(#{name}-', f'url(#{name}-again-')       # deterministic, ids from the name


def test_symbolic_lagrangian_matches_body_jacobian_form(robot):
    """Two derivations of tau = d/dt dL/dthetadot - dL/dtheta: sympy differentiation of the
    Lagrangian (generated code) and the hand-derived body Jacobians (J_v^T m (a + g) + J_w^T (I
    wdot + w x I w)); random states (each leg is an open chain, no closure needed), random full
    inertia tensors and centre-of-mass offsets."""
    from workbench.analysis.dynamics import generalized_forces, generalized_forces_lagrange

    rng = np.random.default_rng(11)
    kind = "orthoglide" if robot.kind == "3PRPaR" else "1prrr-2prpar"
    rr = workbench.load_robot(kind, overrides=random_inertia_overrides(robot, rng))
    th, dth, ddth = rng.normal(size=(3, 500, 9))
    for g in (0.0, G):
        a = generalized_forces(rr, th, dth, ddth, g)
        b = generalized_forces_lagrange(rr, th, dth, ddth, g)
        np.testing.assert_allclose(b, a, rtol=0, atol=1e-12 * np.abs(a).max())
    tr = run_trajectory(rr, TrajectorySettings())
    F1 = run_dynamics(rr, tr, DynamicsSettings(method="lagrange")).F
    F2 = run_dynamics(rr, tr, DynamicsSettings(method="body-jacobians")).F
    np.testing.assert_allclose(F1, F2, rtol=0, atol=1e-12 * np.abs(F1).max())


def test_generated_lagrange_module_is_up_to_date():
    """Regenerating workbench/analysis/lagrange_generated.py from the derivation gives the
    committed file (the derivation is reproducible from the repository)."""
    from workbench.analysis import lagrange_derivation as ld

    assert ld.GENERATED.read_text() == ld.generate_source()


def test_constraint_equations_as_written_in_the_docstring(robot):
    """The 6 loop-closure equations written out in workbench.analysis.dynamics (eq. 9, 10
    re-derived) equal robot.constraint_residual for random leg coordinates."""
    rng = np.random.default_rng(5)
    th = rng.uniform(-1.0, 1.0, (40, 9))
    g = dict(robot.geometry)
    for leg in robot.legs:            # the paper's offsets: l7 = (c - o) . e, (y0a, z0a) = o - c
        g[f"l7{leg.label}"] = float((leg.c - leg.o) @ leg.e)
    la = robot.legs[0]
    g["y0a"], g["z0a"] = float((la.o - la.c) @ la.f), float((la.o - la.c) @ la.g)
    q1, p2a, p3a, q2, p2b, p3b, q3, p2c, p3c = th.T
    c, s = np.cos, np.sin
    if robot.kind == "3PRPaR":
        Pa_x = q1 - g["l7a"] - g["l4a"] * c(p3a) * c(p2a)
        Pa_y = -g["l4a"] * s(p3a)
        Pa_z = g["l4a"] * c(p3a) * s(p2a)
    else:
        Pa_x = q1 - g["l7a"]
        Pa_y = g["y0a"] + g["l3a"] * c(p2a) + g["l4a"] * c(p2a + p3a)
        Pa_z = g["z0a"] + g["l3a"] * s(p2a) + g["l4a"] * s(p2a + p3a)
    gamma = np.stack([
        Pa_x - g["l4b"] * c(p3b) * s(p2b),
        Pa_y - q2 + g["l7b"] + g["l4b"] * c(p3b) * c(p2b),
        Pa_z + g["l4b"] * s(p3b),
        Pa_x + g["l4c"] * s(p3c),
        Pa_y - g["l4c"] * c(p3c) * s(p2c),
        Pa_z - q3 + g["l7c"] + g["l4c"] * c(p3c) * c(p2c)], -1)
    np.testing.assert_allclose(robot.constraint_residual(th), gamma, rtol=0, atol=1e-15)


def test_block_elimination_matches_dense_solve(robot, paper):
    """solve_multipliers (block elimination, F = J_h^T sum J_i^-T tau_i) against a dense 9 x 9
    solve of [S Gamma_theta^T] built from robot.constraint_jacobian, for random right-hand sides;
    and the multipliers reproduce every one of the 9 equations."""
    from workbench.analysis.dynamics import actuator_selector, solve_multipliers, solve_multipliers_dense

    tr, _ = paper
    rng = np.random.default_rng(2)
    tau = rng.normal(size=(len(tr.t), 9))
    F, lam = solve_multipliers(robot, tr.theta, tau)
    Fd, lamd = solve_multipliers_dense(robot, tr.theta, tau)
    np.testing.assert_allclose(F, Fd, rtol=0, atol=1e-11 * np.abs(Fd).max())
    np.testing.assert_allclose(lam, lamd, rtol=0, atol=1e-11 * np.abs(lamd).max())
    G = robot.constraint_jacobian(tr.theta)
    lhs = F @ actuator_selector(robot).T + np.einsum("nji,nj->ni", G, lam)
    np.testing.assert_allclose(lhs, tau, rtol=0, atol=1e-12 * np.abs(tau).max())


# --- the fused kernels (workbench/analysis/dynamics_kernels.py) against the numpy path ---------
def _bisect_parallel_singular(robot, P0, P1, steps=60):
    """Points on the parallel-singular locus (det A = 0) between poses of opposite det A sign,
    by bisection with the numpy formulas."""
    from workbench.linalg3 import det3

    def detA(P):
        return det3(robot.velocity_matrices(P)[0])

    lo, hi, slo = P0, P1, np.sign(detA(P0))
    for _ in range(steps):
        mid = 0.5 * (lo + hi)
        same = np.sign(detA(mid)) == slo
        lo = np.where(same[:, None], mid, lo)
        hi = np.where(same[:, None], hi, mid)
    return lo


def _cartesian_samples(robot, rng):
    """Platform motions: the paper trajectory, random poses in a box around home (reachable and
    unreachable ones, some close to parallel singularities) and poses on the singular locus."""
    from workbench.analysis.trajectory import plan
    from workbench.linalg3 import det3

    tr = plan(TrajectorySettings())
    box = np.asarray(robot.HOME, float) + rng.uniform(-0.35, 0.35, (4000, 3))
    _, reach = robot.joint_coordinates(box)
    A, _, okv = robot.velocity_matrices(box)
    d = det3(A)
    P0 = box[reach & okv][:400]
    P1 = P0 + rng.normal(scale=0.05, size=P0.shape)
    _, r1 = robot.joint_coordinates(P1)
    A1, _, ok1 = robot.velocity_matrices(P1)
    cross = r1 & ok1 & (np.sign(det3(A1)) != np.sign(d[reach & okv][:400]))
    sing = _bisect_parallel_singular(robot, P0[cross], P1[cross])
    near = sing + rng.normal(scale=1e-6, size=sing.shape)
    P = np.concatenate([tr.x, box, sing, near, [[np.nan, 0.0, 0.0], [10.0, 0.0, 0.0]]])
    v = np.concatenate([tr.v, rng.normal(size=(len(P) - len(tr.x), 3))])
    a = np.concatenate([tr.a, 10 * rng.normal(size=(len(P) - len(tr.x), 3))])
    return P, v, a, slice(len(tr.x) + len(box), len(tr.x) + len(box) + len(sing))


def _numpy_cartesian_reachable(robot, P, v, a, gravity=G):
    """The numpy path on the reachable poses only (``robot.motion`` cannot solve the joint rates
    of the placeholder pose theta = 0 of an unreachable PRRR leg), NaN elsewhere."""
    from workbench.analysis.dynamics import _inverse_dynamics_cartesian_numpy

    _, ok = robot.joint_coordinates(P)
    F = np.full((len(P), 3), np.nan)
    lam = np.full((len(P), 6), np.nan)
    with np.errstate(all="ignore"):
        F[ok], lam[ok], ok2 = _inverse_dynamics_cartesian_numpy(robot, P[ok], v[ok], a[ok],
                                                                gravity)
    assert ok2.all()
    return F, lam, ok


def _assert_agree(robot, P, got, ref, cond_ok):
    """Per sample, |fast - numpy| <= 1e-12 of the sample's largest |F| or |lambda| where det A
    is well conditioned (cond(A) <= 1e3), 1e-15 cond(A) of it closer to a singularity."""
    A, _, _ = robot.velocity_matrices(P[cond_ok])
    cA = np.full(len(P), np.inf)
    cA[cond_ok] = np.linalg.cond(A)
    scale = np.abs(ref).max(1)
    tol = np.where(cA <= 1e3, 1e-12, 1e-15 * cA) * scale
    err = np.abs(got - ref).max(1)
    bad = ~(err <= tol)
    assert cond_ok.sum() > 1000
    assert not bad[cond_ok].any(), (err / scale)[cond_ok][bad[cond_ok]][:5]


@pytest.mark.parametrize("gravity", [G, 0.0])
def test_fused_cartesian_dynamics_match_numpy_path(robot, gravity):
    """inverse_dynamics_cartesian (fused kernel) against the numpy path: the same reachability,
    NaN where unreachable, equal to 1e-12 away from parallel singularities; on the singular
    locus both blow up (non-finite or |F| > 1e9 peak forces of the trajectory)."""
    from workbench.analysis import dynamics_kernels as dk

    assert dk.dynamics_table(robot, gravity, NUMPY_PATH) is not None
    rng = np.random.default_rng(11)
    P, v, a, sing = _cartesian_samples(robot, rng)
    F, lam, ok = inverse_dynamics_cartesian(robot, P, v, a, gravity=gravity)
    Fr, lamr, okr = _numpy_cartesian_reachable(robot, P, v, a, gravity)
    assert_decisions_agree(ok, okr, P, lambda X: robot.joint_coordinates(X)[1])
    assert 500 < (~ok).sum() and ok.sum() > 1500
    assert np.isnan(F[~ok]).all() and np.isnan(lam[~ok]).all()
    got, ref = np.concatenate([F, lam], 1), np.concatenate([Fr, lamr], 1)
    on_locus = np.zeros(len(P), bool)
    on_locus[sing] = True
    assert on_locus.sum() > 10
    peak = np.abs(Fr[:601]).max()
    for out in (F, Fr):
        blown = ~np.isfinite(out[on_locus]).all(1) | (np.abs(out[on_locus]).max(1) > 1e9 * peak)
        assert blown.all()
    _assert_agree(robot, P, got, ref, ok & okr & ~on_locus)


def test_fused_joint_space_dynamics_match_numpy_path(robot):
    """inverse_dynamics from (theta, thetadot, thetaddot) (fused kernel) against the numpy path
    (``dynamics_kernels.disabled()``) with random masses, centres of mass and full inertia
    tensors, along the paper trajectory and with random rates and accelerations at its poses."""
    from workbench.analysis import dynamics_kernels as dk

    kind = "orthoglide" if robot.kind == "3PRPaR" else "1prrr-2prpar"
    rng = np.random.default_rng(12)
    rr = workbench.load_robot(kind, overrides=random_inertia_overrides(robot, rng))
    tr = run_trajectory(rr, TrajectorySettings())
    th = np.concatenate([tr.theta, tr.theta])
    dth = np.concatenate([tr.dtheta, rng.normal(size=tr.dtheta.shape)])
    ddth = np.concatenate([tr.ddtheta, 10 * rng.normal(size=tr.ddtheta.shape)])
    for g in (G, 0.0):
        assert dk.dynamics_table(rr, g, NUMPY_PATH) is not None
        F, lam = inverse_dynamics(rr, th, dth, ddth, gravity=g)
        with dk.disabled():
            assert dk.dynamics_table(rr, g, NUMPY_PATH) is None
            Fr, lamr = inverse_dynamics(rr, th, dth, ddth, gravity=g, chunk=500)
        got, ref = np.concatenate([F, lam], 1), np.concatenate([Fr, lamr], 1)
        scale = np.abs(ref).max(1, keepdims=True)
        err = np.abs(got - ref)
        assert np.all(err <= 1e-12 * scale), (err / scale).max()


def test_fused_run_dynamics_matches_numpy_path(robot, paper):
    """The study's dynamics analysis (run_dynamics, chunked for progress) gives the numpy path's
    forces, multipliers, power and energy; workbench.kernels.disabled() turns the fused path off
    too."""
    from workbench import kernels

    tr, dyn = paper
    with kernels.disabled():
        ref = run_dynamics(robot, tr, DynamicsSettings(chunk=256))
    for k in ("F", "lam", "power", "energy"):
        a, b = getattr(dyn, k), getattr(ref, k)
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-12 * np.abs(b).max())


def test_fused_kernels_built_against_the_generated_module():
    """The compiled kernels contain the generated Lagrange terms, which numba's disk cache does
    not track: the module records the sha256 of the generated file it was last updated for."""
    from workbench.analysis import dynamics_kernels as dk

    assert dk.GENERATED_SHA256 == dk.generated_sha256()


def test_fused_kernels_fall_back_for_other_leg_types(robot):
    """A leg type the kernels do not know gives no table (the numpy path runs)."""
    import copy

    from workbench.analysis import dynamics_kernels as dk

    rc = copy.copy(robot)
    leg = copy.copy(robot.legs[1])
    leg.type_name = "PRRRR"
    rc.legs = [robot.legs[0], leg, robot.legs[2]]
    assert dk.dynamics_table(rc, G, NUMPY_PATH) is None


def test_fused_kernels_refuse_a_table_that_disagrees(robot):
    """The once-per-content check against the numpy path refuses a table whose coefficients are
    off by 0.1 % (the callers would then take the numpy path)."""
    from workbench.analysis import dynamics_kernels as dk

    table = dk._build_table(robot, G)
    assert dk._agrees(robot, table, G, NUMPY_PATH)
    K = table.K.copy()
    K[0, 0] *= 1.001
    assert not dk._agrees(robot, dk.DynamicsTable(table.T, K), G, NUMPY_PATH)
