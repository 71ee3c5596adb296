"""The VJM stiffness (workbench/analysis/stiffness.py) against closed forms and a PyNiteFEA
frame model (workbench/verify/stiffness_fe.py); the elastic description's mass rule."""

import numpy as np
import pytest

import workbench
from workbench.analysis.stiffness import (StiffnessModel, cartesian_mass, natural_frequencies,
                                          translational)
from workbench.errors import InputErrors
from workbench.robots.description import bundled_names
from workbench.verify.stiffness_fe import TOLERANCE, agreement

from test_family import CASES, IDS, _robot, poses

ROBOTS = bundled_names()


@pytest.mark.parametrize("name", ROBOTS)
def test_rigid_links_give_the_actuators_stiffness_through_J_h(name):
    # link compliances times 1e-16: the translational block is J_h^-T diag(k) J_h^-1 up to
    # k_a / k_link ~ 1e-13 (the compliance form loses nothing as the links stiffen)
    robot = workbench.load_robot(name)
    P = np.random.default_rng(0).uniform(-0.05, 0.05, (100, 3))
    m = StiffnessModel(robot, rigid_scale=1e-16)
    C, ok = m.compliance(P)
    Kt, _, _, _ = translational(C)
    _, Jinv, ok2 = robot.solve_ik(P)
    ref = np.einsum("nki,k,nkj->nij", Jinv, m.k_actuator, Jinv)
    g = ok & ok2
    assert g.sum() > 50
    err = np.abs(Kt[g] - ref[g]).max((1, 2)) / np.abs(ref[g]).max((1, 2))
    assert err.max() < 1e-9


def test_orthoglide_isotropic_point_equal_stiffness():
    robot = workbench.load_robot("orthoglide")
    C, ok = StiffnessModel(robot).compliance(np.zeros((1, 3)))
    Kt = translational(C)[0][0]
    d = np.diag(Kt)
    assert ok[0] and np.ptp(d) <= 1e-9 * d.mean()


def test_3prrr_rigid_massless_legs_frequency_is_sqrt_k_over_m():
    # massless legs: links of a massless material (a mass of 0 against steel's density is
    # refused, rightly), every other leg body of mass 0
    base = workbench.load_robot("3prrr")
    legs = {k: {"mass": 0.0} for k in base.bodies if k not in ("platform", "payload")}
    for k in base.description.elastic.links:
        legs[k]["material"] = "massless"
    robot = workbench.load_robot("3prrr", overrides={"bodies": legs, "elastic": {"materials": {
        "massless": {"E": 200e9, "G": 80e9, "density": 0.0}}}})
    P = np.random.default_rng(1).uniform(-0.05, 0.05, (20, 3))
    m = StiffnessModel(robot, rigid_scale=1e-16)
    Kt = translational(m.compliance(P)[0])[0]
    Mx, ok = cartesian_mass(robot, P)
    f = natural_frequencies(Kt, Mx)
    mass = robot.bodies["platform"].mass + robot.bodies["payload"].mass
    ref = np.sqrt(m.k_actuator[0] / mass) / (2 * np.pi)
    np.testing.assert_allclose(f[ok], ref, rtol=1e-9)


@pytest.mark.parametrize("name", ROBOTS)
def test_frame_model_agrees_at_five_poses(name):
    # every bundled robot, the Delta's rotary actuators (a torsion member) and 10 x 20 mm box
    # upper arms included. Two shares of the difference (module docstring of stiffness_fe):
    # the frame model's rigid bodies are RIGID = 1e4 times stiffer than the links, not rigid
    # (a share falling tenfold per decade of RIGID: 2e-5 .. 2.4e-4 on the linear delta, the
    # Orthoglide, the 3-PUU), and its solve's rounding with stiffnesses that far apart (rising
    # with RIGID; its size shows in the asymmetry of the FE compliance, whose exact value is
    # symmetric: 8.5e-5 at a Delta pose, where the Delta differs by 5e-5 .. 1.4e-4). Measured
    # 7e-7 .. 2.4e-4 over the seven robots; TOLERANCE = 1e-3, four times the largest, where an
    # upper arm section turned by 90 degrees differs by 0.35 .. 0.9 (test below)
    robot = workbench.load_robot(name)
    model = StiffnessModel(robot)
    P = np.random.default_rng(5).uniform(-0.07, 0.05, (5, 3))
    e, _, _ = agreement(model, P)
    assert e.max() < TOLERANCE


E_AL, G_AL = 68.9e9, 26.0e9          # the bundled aluminium (robots/materials/materials.toml)


def test_box_cantilever_deflections_by_hand_pin_the_section_orientation():
    # a 10 x 20 mm aluminium box cantilever of L = 112 mm (the Delta's upper arm), width w =
    # 10 mm along the body axis b = (a + 1) % 3, height h = 20 mm along c = (a + 2) % 3 (the
    # convention of workbench/robots/elastic.py), a unit force at the tip. By hand
    # (Euler-Bernoulli, delta = F L^3 / (3 E I)): along c (across the 20 mm side) it bends
    # about b, I_b = w h^3 / 12 = 6.6667e-9 m^4: delta_c = 4 L^3 / (E w h^3) = 4 * 0.001404928
    # / (68.9e9 * 0.01 * 8e-6) = 1.019541e-6 m; along b, I_c = h w^3 / 12: delta_b = 4 L^3 /
    # (E h w^3) = 4.078165e-6 m, four times more ((h / w)^2). A unit moment about b (c) turns
    # the tip by L / (E I_b) (L / (E I_c)). Both models against these values: the VJM's
    # cantilever compliance and the frame model's link member in any orientation (its local
    # axes turned onto the link's body axes), 1e-12 and 1e-9 relative (closed forms against
    # the same closed forms; PyNite's 12 x 12 solve rounds)
    import math

    from Pynite import FEModel3D

    from workbench.robots.elastic import LinkElastic, Material, section_constants
    from workbench.verify.stiffness_fe import link_member

    L, F = 0.112, 1.0
    d_c, d_b = 1.019541e-6, 4.078165e-6                        # by hand, above
    assert 4 * L ** 3 / (E_AL * 0.01 * 0.02 ** 3) == pytest.approx(d_c, rel=1e-6)
    assert 4 * L ** 3 / (E_AL * 0.02 * 0.01 ** 3) == pytest.approx(d_b, rel=1e-6)
    rot_b, rot_c = L / (E_AL * 0.01 * 0.02 ** 3 / 12), L / (E_AL * 0.02 * 0.01 ** 3 / 12)
    mat = Material("aluminium", E_AL, G_AL, 2700.0)
    for a in range(3):
        b, c = (a + 1) % 3, (a + 2) % 3
        A, I, J = section_constants("box", {"width": 0.01, "height": 0.02}, a)
        el = LinkElastic(mat, a, A, I, J)
        Cv = el.tip_compliance(L, np.eye(3)[a])
        np.testing.assert_allclose([Cv[c, c], Cv[b, b]], [d_c * F, d_b * F], rtol=1e-6)
        np.testing.assert_allclose([Cv[3 + b, 3 + b], Cv[3 + c, 3 + c]], [rot_b, rot_c],
                                   rtol=1e-12)
        # the frame model's member, the link's body frame turned at random
        rng = np.random.default_rng(a)
        R, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        R *= np.sign(np.linalg.det(R))
        fe = FEModel3D()
        fe.add_node("base", 0.0, 0.0, 0.0)
        fe.add_node("tip", *map(float, L * R[:, a]))
        fe.def_support("base", True, True, True, True, True, True)
        link_member(fe, "arm", "base", "tip", el, R)
        for k, (axis, ref) in enumerate(((c, d_c), (b, d_b))):
            u = R[:, axis]
            for comp, name in zip(u, ("FX", "FY", "FZ")):
                fe.add_node_load("tip", name, float(F * comp), case=f"F{k}")
            fe.add_load_combo(f"F{k}", {f"F{k}": 1.0})
        fe.analyze_linear(log=False, check_stability=False, check_statics=False)
        n = fe.nodes["tip"]
        for k, (axis, ref) in enumerate(((c, d_c), (b, d_b))):
            disp = np.array([n.DX[f"F{k}"], n.DY[f"F{k}"], n.DZ[f"F{k}"]])
            assert disp @ R[:, axis] == pytest.approx(ref * F, rel=1e-6)
            assert np.linalg.norm(disp - (disp @ R[:, axis]) * R[:, axis]) <= 1e-9 * ref
        assert not math.isclose(d_b, d_c, rel_tol=0.5)


def test_delta_upper_arm_section_as_the_robot_file_declares_it():
    # delta.toml: the upper arm's box is 20 mm (height, body axis c = 1 of a link along body
    # axis 2) along the actuator axis and 10 mm (width, b = 0) in the arm's plane of motion:
    # the walker's body frame of the upper arm has its axis c along the actuator axis at any
    # pose, and the stiffer bending (height cubed) is out of the plane of motion
    from workbench.robots.walker import Walker

    robot = workbench.load_robot("delta")
    model = StiffnessModel(robot)
    P = np.random.default_rng(2).uniform(-0.05, 0.05, (4, 3))
    theta, ok = robot.joint_coordinates(P)
    assert ok.all()
    for sl, lm in zip(robot.leg_slices, model.legs):
        L, el = lm.links[f"upper_arm_{lm.leg.label}"]
        assert el.axis == 2 and el.I[0] == pytest.approx(0.01 * 0.02 ** 3 / 12, rel=1e-14)
        assert el.I[1] == pytest.approx(0.02 * 0.01 ** 3 / 12, rel=1e-14)     # about c
        k = Walker(lm.base_chain, lm.leg.params, lm.leg.E, lm.leg.o).walk(theta[:, sl])
        R, _ = k.frame("upper_arm")
        u = k.joint_axis("q")
        np.testing.assert_allclose(np.abs(np.einsum("ni,ni->n", R[:, :, 1], u)), 1.0,
                                   rtol=0, atol=1e-12)
        np.testing.assert_allclose(np.einsum("ni,ni->n", R[:, :, 0], u), 0.0, atol=1e-12)


def test_frame_model_follows_a_turned_box_section():
    # the Delta with its upper arms' box turned by 90 degrees (width and height swapped: 20 mm
    # in the plane of motion): both models still agree (TOLERANCE, as above), and the
    # compliance differs from the declared section's by far more than TOLERANCE, so the
    # agreement above pins the orientation in both models (a model that ignored it, or turned
    # it, would fail one of the two)
    turned = {f"upper_arm_{x}": {"width": 0.02, "height": 0.01} for x in "abc"}
    robot = workbench.load_robot("delta", overrides={"bodies": turned})
    P = np.random.default_rng(5).uniform(-0.07, 0.05, (2, 3))
    e, C_fe, C_vjm = agreement(StiffnessModel(robot), P)
    assert e.max() < TOLERANCE
    from workbench.verify.stiffness_fe import relative_difference

    C0, _ = StiffnessModel(workbench.load_robot("delta")).compliance(P)
    assert (relative_difference(C_vjm, C0) > 100 * TOLERANCE).all()


def test_frame_model_releases_a_spherical_joint():
    # the Orthoglide with its leg c a P-S-U (tests/test_delta.py: the 3-PUU's leg with a
    # spherical joint at the slider): the frame model releases the three moments at the ball,
    # the VJM frees its three joint coordinates. They agree (TOLERANCE, as above), and the
    # P-S-U's compliance differs from the P-U-U's (the ball passes no torsion to the bar) by
    # far more (1e-2 to 0.2 at five poses), so the agreement is the release's
    from test_delta import _psu_type, _third_leg
    from workbench.robots import registry
    from workbench.verify.stiffness_fe import relative_difference

    registry.register(_psu_type())
    try:
        psu = _third_leg("PSU_test")
        P = np.random.default_rng(5).uniform(-0.07, 0.05, (2, 3))
        e, _, C_psu = agreement(StiffnessModel(psu), P)
    finally:
        registry.unregister("PSU_test")
    assert e.max() < TOLERANCE
    C_puu, _ = StiffnessModel(_third_leg("PUU")).compliance(P)
    assert (relative_difference(C_psu, C_puu) > 10 * TOLERANCE).all()      # 0.036, 0.20


def test_frame_model_bar_between_two_balls():
    # the Delta with its bar 2 hanging on a ball joint at the elbow (a spin coordinate psi held
    # at zero, as tests/test_delta.py's P-S-U): the bar, between that ball and the point
    # closure at its lower end, is a two-force member with an idle spin. The VJM gives the
    # universal-joint Delta's compliance (the bar carries no torsion either way; its spin
    # column is zero: measured equal, held to 1e-12 as two code paths), and the frame model,
    # which releases the ball on the bar and keeps the bar's torsion at one end (PyNite cannot
    # condense both), agrees within TOLERANCE, as for the Delta
    import dataclasses

    from workbench.robots import build_robot, registry
    from workbench.robots.chain import Constraint, Joint
    from workbench.robots.description import BUNDLED_DIR, parse_robot, read_toml
    from workbench.robots.legtypes import rpa
    from workbench.robots.scalar import closed_form
    from workbench.verify.stiffness_fe import relative_difference

    @closed_form
    def inverse(x, y, z, rf, re, w):
        ok, (q, phi2, phi3) = rpa.inverse(x, y, z, rf, re, w)
        return ok, (q, phi2, phi3, 0.0 * x)

    ch = rpa.RPaLeg.CHAIN
    e2 = ch.joints[2]
    ball = Joint("elbow2", "spherical", "upper_arm", "bar2", e2.axis + ((0, 0, 1),),
                 e2.value + ({"psi": 1},), origin=e2.origin, child_offset=e2.child_offset)
    chain = dataclasses.replace(ch, coordinates=ch.coordinates + ("psi",),
                                joints=(ch.joints[0], ch.joints[1], ball, ch.joints[3]),
                                constraints=(Constraint("spin", {"psi": 1}, "bar 2 idle"),))
    registry.register(type("RPaBallLeg", (rpa.RPaLeg,), {
        "type_name": "RPaBall_test", "CHAIN": chain, "CLOSED_FORM": inverse,
        "__module__": __name__}))
    try:
        data = read_toml(BUNDLED_DIR / "delta.toml")
        data["kind"] = ["RPaBall_test"] * 3
        robot = build_robot(parse_robot(data, source="<ball delta>"))
        P = np.random.default_rng(5).uniform(-0.07, 0.05, (2, 3))
        e, _, C_ball = agreement(StiffnessModel(robot), P)
    finally:
        registry.unregister("RPaBall_test")
    assert e.max() < TOLERANCE
    C0, _ = StiffnessModel(workbench.load_robot("delta")).compliance(P)
    assert (relative_difference(C_ball, C0) <= 1e-12).all()


@pytest.mark.parametrize("case", range(len(CASES)), ids=IDS)
def test_family_rigid_limit_and_frame_model(case):
    # the same code for any legs and rails: the family test's robots (bundled, random rails,
    # four-coordinate legs), with an actuator stiffness given here
    robot = _robot(CASES[case])
    k = np.array([3e7, 4e7, 5e7])
    P = poses(robot, 12, 3)
    m = StiffnessModel(robot, rigid_scale=1e-16, k_actuator=k)
    Kt = translational(m.compliance(P)[0])[0]
    _, Jinv, _ = robot.solve_ik(P)
    ref = np.einsum("nki,k,nkj->nij", Jinv, k, Jinv)
    assert (np.abs(Kt - ref).max((1, 2)) / np.abs(ref).max((1, 2))).max() < 1e-9


def test_material_mass_mismatch_is_one_line_error():
    with pytest.raises(InputErrors) as e:
        workbench.load_robot("orthoglide", overrides={"bodies": {"bar1_a": {
            "linear_density": 0.6}}})
    msg = str(e.value)
    assert "bodies.bar1_a" in msg and "differs from carbon-tube density" in msg
    assert len(msg.strip().splitlines()) == 1


def test_material_and_section_give_the_mass():
    d = workbench.load_robot("orthoglide").description
    from workbench.robots.description import read_toml, parse_robot, BUNDLED_DIR

    data = read_toml(BUNDLED_DIR / "orthoglide.toml")
    del data["bodies"]["bar1_a"]["linear_density"]
    d2 = parse_robot(data, "x.toml")
    rho = 1500.0 * np.pi * (0.0105 ** 2 - 0.00275 ** 2)
    assert d2.bodies["bar1_a"].mass == pytest.approx(rho * 0.31, rel=1e-14)
    assert d.bodies["bar1_a"].mass == pytest.approx(0.15, rel=1e-14)


@pytest.mark.parametrize("name", ROBOTS)
def test_kernels_match_the_numpy_path(name):
    # the numba kernels (constraint rows from the links' frames, pivoted QR null space, LU of
    # the saddle-point system, closed-form 3 x 3 eigen) against the augmented walk, numpy's
    # SVD, LAPACK solve and eigh on random poses. Each of the two paths' three stages (rows,
    # null-space basis, solve) is backward stable: together they differ by up to a few eps
    # times the saddle system's condition number kappa(M) (5e7 on the Orthoglide and the
    # linear delta: 2e-11 measured there; 1.04 eps kappa at one Delta pose; below 1e-12 on the
    # others): each pose is held to max(1e-12, 4 eps kappa(M)), one eps kappa per stage and one
    # for the compliance's symmetrisation and scaling
    robot = workbench.load_robot(name)
    P = np.random.default_rng(7).uniform(-0.12, 0.07, (300, 3))
    mk, mn = StiffnessModel(robot), StiffnessModel(robot)
    import workbench.analysis.stiffness as st

    conds = []
    solve = np.linalg.solve

    def recording(M, b):
        conds.append(np.linalg.cond(M))
        return solve(M, b)

    st.np.linalg.solve = recording
    try:
        Cn, okn = mn.compliance(P, kernels=False)
    finally:
        st.np.linalg.solve = solve
    Ck, okk = mk.compliance(P)
    assert (okk == okn).all() and okn.sum() > 100
    g = okn
    kappa = conds[0][g]
    t = np.abs(Cn[g][:, :3, :3]).max((1, 2))
    r = np.abs(Cn[g][:, 3:, 3:]).max((1, 2))
    sc = np.empty((g.sum(), 6, 6))
    sc[:, :3, :3], sc[:, 3:, 3:] = t[:, None, None], r[:, None, None]
    sc[:, :3, 3:] = sc[:, 3:, :3] = np.sqrt(t * r)[:, None, None]
    err = (np.abs(Ck[g] - Cn[g]) / sc).max((1, 2))
    tol = np.maximum(1e-12, 4 * np.finfo(float).eps * kappa)
    assert (err <= tol).all(), (err / tol).max()
    # the eigen-decompositions on the same compliances: closed form vs eigh, to eps times the
    # stiffness ratio; directions where the eigenvalues are apart
    Kk, lk, vk, rk = translational(Cn[g])
    Kn, ln, vn, rn = translational(Cn[g], kernels=False)
    ratio = ln[:, 2] / ln[:, 0]
    lim = np.maximum(1e-12, 8 * np.finfo(float).eps * ratio)
    assert (np.abs(lk / ln - 1).max(1) <= lim).all()
    assert (np.abs(rk / rn - 1) <= 1e-12).all()
    assert (np.abs(Kk - Kn).max((1, 2)) / np.abs(Kn).max((1, 2)) <= lim).all()
    for j in (0, 2):
        gap = np.min(np.abs(ln[:, j, None] - np.delete(ln, j, 1)), 1) / ln[:, 2]
        sep = gap > 1e-3
        dots = np.abs(np.einsum("ni,ni->n", vk[sep][:, :, j], vn[sep][:, :, j]))
        assert (1 - dots <= 1e-12 / gap[sep] ** 2).all()
    Mx, okm = cartesian_mass(robot, P[g])
    fk, fn = natural_frequencies(Kn, Mx), natural_frequencies(Kn, Mx, kernels=False)
    h = okm
    assert h.sum() > 100
    np.testing.assert_allclose(fk[h], fn[h], rtol=np.max(lim), atol=0)


def test_frame_model_refuses_other_joint_kinds_as_not_modelled():
    # a passive prismatic joint (no bundled leg has one; the frame model's end releases are
    # moments only): the frame model says in one line that it does not model it, and the
    # declared check is listed as not modelled
    from types import SimpleNamespace

    from workbench.analysis.contract import evaluate_checks, scalar_value
    from workbench.verify.stiffness_analysis import StiffnessSettings, declare_stiffness
    from workbench.verify.stiffness_fe import NotModelled, check_modelled, frame_compliance

    robot = workbench.load_robot("orthoglide")
    m = StiffnessModel(robot)
    lm = m.legs[0]
    j = next(j for j in lm.base_chain.joints if j.name != lm.actuated_joint)
    joints = tuple(SimpleNamespace(**{**vars(x), "type": "prismatic"}) if x is j else x
                   for x in lm.base_chain.joints)
    lm.base_chain = SimpleNamespace(joints=joints)
    with pytest.raises(NotModelled) as e:
        check_modelled(m)
    assert "prismatic joint" in str(e.value) and len(str(e.value).splitlines()) == 1
    with pytest.raises(NotModelled):
        frame_compliance(m, np.zeros(3))
    res = SimpleNamespace(scalars=lambda: {"fe_difference": None,
                                           "fe_not_modelled": str(e.value)},
                          arrays=lambda: {})
    decl = declare_stiffness(res, StiffnessSettings())
    values = {d.key: scalar_value(d, res.scalars()) for d in decl.scalars}
    (c,) = evaluate_checks(decl, values)
    assert c["passed"] is None and c["reason"].startswith("not modelled: leg")


@pytest.mark.parametrize("name", ["orthoglide", "1prrr-2prpar"])
def test_compliance_kernel_does_not_depend_on_its_block_width(name):
    # the kernel computes LANES poses side by side, each sum in dot-product order: a pose's
    # numbers do not depend on the poses beside it, so any width gives the same bits (a path
    # against itself: exact equality)
    from workbench.analysis import stiffness_kernels as sk

    robot = workbench.load_robot(name)
    P = np.random.default_rng(3).uniform(-0.12, 0.07, (203, 3))
    m = StiffnessModel(robot)
    ref, ok = m.compliance(P)
    keep = sk.LANES
    try:
        for lanes in (1, 7, 64):
            sk.LANES = lanes
            C, ok2 = m.compliance(P)
            assert (ok2 == ok).all() and np.array_equal(C, ref, equal_nan=True)
        sk.LANES = keep
        C, _ = m.compliance(P[5:6])               # one pose alone: the same as in the batch
        assert np.array_equal(C[0], ref[5], equal_nan=True)
    finally:
        sk.LANES = keep


@pytest.mark.parametrize("name", ROBOTS)
def test_cartesian_mass_one_pass_matches_three_calls(name):
    # the dynamics kernel's three unit accelerations in one pass call the per-sample functions
    # of inverse_dynamics_cartesian on the same numbers: equal to a few ulp (bit-equal today)
    robot = workbench.load_robot(name)
    P = np.random.default_rng(4).uniform(-0.1, 0.06, (400, 3))
    with np.errstate(all="ignore"):
        a, oka = cartesian_mass(robot, P)
        b, okb = cartesian_mass(robot, P, kernels=False)
    assert (oka == okb).all() and oka.sum() > 100
    np.testing.assert_allclose(a[oka], b[oka], rtol=4 * np.finfo(float).eps, atol=0)


STUDY = """
schema_version = 1
kind = "study"
name = "stiffness-small"

[[robots]]
key = "orthoglide"
robot = "orthoglide"

[[robots]]
key = "delta"
robot = "delta"
overrides = { name = "Delta <b>&amp;</b> </script><script>alert(1)</script>" }

[analyses.workspace]
step = 0.04
refine = false

[analyses.trajectory]
law = "quintic"
waypoints = [[-0.06, -0.05, -0.04], [0.06, 0.05, 0.04]]
duration = 0.6
time_step = 0.002

[analyses.stiffness]
resolution = 7
grid_resolution = 3
fe_poses = 1
trajectory_stride = 20

[report]
title = "Stiffness <small> study"
formats = ["html"]
sections = ["summary", "stiffness"]
"""


def test_report_stiffness_section(tmp_path, capsys, monkeypatch):
    # the section from the saved results: the declared scalars (the same numbers as
    # results.json, formatted by the report's own fmt), the frame-model row of each robot (the
    # Delta checked; the Orthoglide made not modelled here, every bundled robot being
    # modelled, so that the row with its one-line reason is shown), three figures, the
    # interactive figure; user strings escaped in the page and in the figure data
    import json

    import workbench.verify.stiffness_fe as sfe
    from workbench.cli import main
    from workbench.reporting.report import fmt

    real = sfe.check_modelled

    def refuse_orthoglide(model):
        if model.robot.name == "Orthoglide":
            raise sfe.NotModelled("leg a: made not modelled by the test")
        real(model)

    monkeypatch.setattr(sfe, "check_modelled", refuse_orthoglide)      # the robots fork

    study = tmp_path / "s.toml"
    study.write_text(STUDY, encoding="utf-8")
    out = tmp_path / "out"
    assert main(["run", str(study), "-o", str(out), "--quiet", "--interactive"]) == 0
    capsys.readouterr()
    html = (out / "report.html").read_text(encoding="utf-8")
    res = json.loads((out / "results.json").read_text(encoding="utf-8"))
    sec = html[html.index('<section id="stiffness">'):]
    sec = sec[:sec.index("</section>")]
    sc = {r["key"]: r["analyses"]["stiffness"] for r in res["robots"]}
    for key in ("orthoglide", "delta"):
        for k in ("k_min", "deflection_max", "f1_min", "f1_min_trajectory"):
            assert f">{fmt(sc[key][k])}<" in sec.replace('<span class="n">', "").replace(
                "</span>", "") or fmt(sc[key][k]) in sec
    assert sc["delta"]["fe_difference"] < 1e-3 and "pass" in sec
    assert sc["orthoglide"]["fe_difference"] is None
    assert sc["orthoglide"]["fe_not_modelled"] == "leg a: made not modelled by the test"
    assert "not modelled: " + sc["orthoglide"]["fe_not_modelled"] in sec
    for fid in ("stiffness-deflection", "stiffness-f1", "stiffness-trajectory"):
        assert f'id="fig-{fid}"' in sec
    assert 'data-wb-figure="stiffness"' in html
    assert "<script>alert" not in html and "</script><script>alert" not in sec


def test_bundled_materials_are_read_again_when_the_file_changes(tmp_path, monkeypatch):
    """The materials table is kept between calls (a synthesis asks 140 times), but a changed
    file wins, and a caller that adds to its copy does not change the next caller's."""
    from workbench.robots import elastic

    f = tmp_path / "materials.toml"
    f.write_text('[materials.steel]\nE = 2.1e11\nG = 8.1e10\ndensity = 7850\n', encoding="utf-8")
    monkeypatch.setattr(elastic, "MATERIALS_FILE", f)
    first = elastic.bundled_materials()
    assert first["steel"].E == 2.1e11
    first["mine"] = first["steel"]
    assert set(elastic.bundled_materials()) == {"steel"}
    f.write_text('[materials.steel]\nE = 2.05e11\nG = 8.1e10\ndensity = 7850\n'
                 '[materials.alu]\nE = 7.0e10\nG = 2.6e10\ndensity = 2700\n', encoding="utf-8")
    again = elastic.bundled_materials()
    assert again["steel"].E == 2.05e11 and again["alu"].density == 2700.0
