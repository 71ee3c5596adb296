"""The fused numba kernels (workbench/kernels.py) against the plain numpy formulas, to 1e-12.

Every kernel is compared on the same poses with the numpy path it replaces: random poses over a
box much larger than the workspace (most of them unreachable), poses exactly on the IGM
boundary, on the Orthoglide's parallel singularity, at the isotropic point and within rounding
of the passive-joint limits. Floats equal to 1e-12 relative; masks identical except at a pose
where the numpy formulas themselves answer both ways within 4 ulp of the pose (two compiled
paths round a value on a threshold differently: tolerance.assert_decisions_agree).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import workbench
from workbench import kernels
from workbench.analysis import maps, singularities, workspace

from tolerance import assert_decisions_agree, assert_ulp_close

# compares numerical code paths: .ci/portable runs it again with another machine's rounding
pytestmark = pytest.mark.numerics

#: robots the kernels cover: every bundled robot (PRPaR and PRRR legs on any rails); a leg of
#: another type takes the numpy path (test_an_unknown_leg_type_takes_the_numpy_path)
ROBOTS = ("orthoglide", "1prrr-2prpar", "2prrr-1prpar", "3prrr", "linear-delta")
RTOL = 1e-12


def _variant():
    """An Orthoglide with unequal legs and limits at and beyond +-90 deg (every threshold case)."""
    return workbench.load_robot("orthoglide", overrides={
        "geometry": {"l4a": 0.33, "l4b": 0.29},
        "joint_limits": {"phi2a": [-95.0, 95.0], "phi3a": [-90.0, 90.0],
                         "phi2b": [-30.0, 89.99999999], "phi3b": [-89.99999999, 20.0]}})


NEAR_LIMIT = np.array([0.0, 0.03, 0.03])


def _prrr_variant():
    """The 1PRRR+2PRPaR with the lower phi3a limit at the value of phi3a at NEAR_LIMIT (so the
    poses about it straddle the limit within rounding) and phi2a limited (the exact path)."""
    r = workbench.load_robot("1prrr-2prpar")
    th, _ = r.joint_coordinates(NEAR_LIMIT[None])
    return workbench.load_robot("1prrr-2prpar", overrides={"joint_limits": {
        "phi3a": [float(np.degrees(th[0, 2])), 175.0], "phi2a": [-170.0, 170.0]}})


@pytest.fixture(scope="module", params=ROBOTS + ("variant", "prrr-variant"))
def robot(request):
    if request.param == "variant":
        return _variant()
    if request.param == "prrr-variant":
        return _prrr_variant()
    return workbench.load_robot(request.param)


def _poses(robot, n=6000):
    rng = np.random.default_rng(7)
    R = 0.45
    P = [rng.uniform(-R, R, (n, 3)), rng.uniform(-0.15, 0.15, (n, 3))]
    # exactly on the boundary of leg a's IGM domain and at the origin
    leg = robot.legs[0]
    P.append(np.array([leg.l4 * leg.f, leg.l4 * leg.g, -leg.l4 * leg.g, np.zeros(3)]))
    # the Orthoglide's parallel singularity on the diagonal, t = L / sqrt(6), and nearby
    t = 0.31 / math.sqrt(6.0)
    P.append(np.outer(t + np.array([-1e-9, -1e-15, 0.0, 1e-15, 1e-9]), np.ones(3)))
    # about NEAR_LIMIT within rounding (the PRRR variant has a phi3 limit there)
    P.append(NEAR_LIMIT + np.concatenate([rng.normal(0.0, sc, (10, 3))
                                          for sc in (1e-14, 1e-12, 1e-10, 1e-8)]))
    # poses within rounding of the passive-joint limits of every PRPaR leg
    for leg in robot.legs:
        if leg.type_name != "PRPaR":
            continue
        L = leg.label
        for key, pick in ((f"phi3{L}", 1), (f"phi2{L}", 2)):
            lo, hi = robot.joint_limits.get(key, (-np.pi, np.pi))
            for a in (lo, hi):
                if abs(a) >= 0.5 * np.pi:
                    continue
                for eps in (-1e-14, 0.0, 1e-14, 1e-9):
                    b = a + eps
                    if pick == 1:               # phi3 = asin(-pf / l4)
                        loc = np.array([0.0, -leg.l4 * math.sin(b), 0.0])
                    else:                       # phi2 = atan2(pg, S) with pf = 0
                        loc = np.array([0.0, 0.0, leg.l4 * math.sin(b)])
                    e_part = robot.strokes[0].mean() - leg.rail_offset - math.sqrt(
                        max(leg.l4 ** 2 - loc[1] ** 2 - loc[2] ** 2, 0.0))
                    loc[0] = e_part
                    P.append((leg.E @ loc)[None])
    return np.concatenate(P)


def _close(a, b, rtol=RTOL, rows=None):
    """Kernel and numpy floats to ``rtol``, NaN and inf at the same places (``rows``: only
    the poses where both paths took the same decisions)."""
    a, b = np.asarray(a), np.asarray(b)
    if rows is not None:
        a, b = a[rows], b[rows]
    fa, fb = np.isfinite(a), np.isfinite(b)
    assert np.array_equal(fa, fb)
    assert np.array_equal(np.isnan(a), np.isnan(b))
    np.testing.assert_allclose(b[fa], a[fa], rtol=rtol, atol=rtol)


def _agree(got, want, P, decide):
    """Assert the kernel's decisions are the numpy formulas' (but at poses within rounding of a
    threshold, tolerance.assert_decisions_agree); the rows where both decided alike."""
    assert_decisions_agree(got, want, P, decide)
    same = np.asarray(got) == np.asarray(want)
    return same.reshape(len(same), -1).all(axis=1)


def _ik_decisions(robot):
    def decide(X):
        q, _, ok = robot.solve_ik(X)
        return np.stack([ok, ok & robot.within_limits(X, q)["all"]], -1)
    return decide


def test_kernels_cover_the_robots(robot):
    assert kernels.robot_table(robot) is not None


def test_solve_ik_and_limits(robot):
    P = _poses(robot)
    q, J, ok = robot.solve_ik(P)
    reach = ok & robot.within_limits(P, q)["all"]
    kq, kJ, kok, kreach = kernels.solve_ik(robot, P)
    same = _agree(np.stack([kok, kreach], -1), np.stack([ok, reach], -1), P, _ik_decisions(robot))
    assert reach.any() and (~reach).any() and (~ok).any()
    _close(q, kq, rows=same)
    _close(J, kJ, rows=same)


def test_public_api_equals_numpy_layer(robot):
    P = _poses(robot)
    q, J, ok = robot.solve_ik(P)
    reach = ok & robot.within_limits(P, q)["all"]
    ik = robot.inverse_kinematics(P)
    assert np.ma.getmaskarray(ik).all(axis=1).tolist() == np.ma.getmaskarray(ik)[:, 0].tolist()
    Ji = robot.inverse_jacobian(P)
    assert np.ma.getmaskarray(Ji).all(axis=(1, 2)).tolist() == np.ma.getmaskarray(Ji)[:, 0, 0].tolist()
    got = np.stack([~np.ma.getmaskarray(Ji)[:, 0, 0], ~np.ma.getmaskarray(ik)[:, 0]], -1)
    same = _agree(got, np.stack([ok, reach], -1), P, _ik_decisions(robot))
    _close(np.where(reach[:, None], q, 0.0), ik.data, rows=same)
    _close(np.where(ok[:, None, None], J, 0.0), Ji.data, rows=same)
    # one pose in, one row out, as before
    i = int(np.flatnonzero(reach & same)[0])
    np.testing.assert_allclose(robot.inverse_kinematics(P[i]), q[i], rtol=RTOL)
    assert robot.inverse_kinematics(P[i]).shape == (3,)
    assert robot.inverse_jacobian(P[i]).shape == (3, 3)


def test_measures(robot):
    P = _poses(robot)
    for psi in ((0.5, 2.0), (0.8, 1.25)):
        ref = maps._point_measures_numpy(robot, P, psi)
        got = maps.point_measures(robot, P, psi)
        assert set(ref) == set(got)
        flags = sorted(k for k, a in ref.items() if a.dtype == bool)

        def cat(d):
            return np.concatenate([np.reshape(d[k], (len(d[k]), -1)) for k in flags], 1)

        same = _agree(cat(got), cat(ref), P,
                      lambda X: cat(maps._point_measures_numpy(robot, X, psi)))
        for k, a in ref.items():
            if a.dtype != bool:
                _close(a, got[k], rows=same)
        assert ref["reachable"].any()
        if psi == (0.5, 2.0):         # a sample where the psi test decides something
            assert ref["psi_ok"].any()


def test_measures_do_not_depend_on_the_chunking(robot):
    """The map kernel works in chunks of MEASURE_CHUNK points: any prefix of the poses gives the
    same numbers, to the bit, as the whole call (sizes about one and two chunks, and empty)."""
    P = _poses(robot)
    whole = maps.point_measures(robot, P)
    ch = kernels.MEASURE_CHUNK
    for n in (0, 1, ch - 1, ch, ch + 1, 2 * ch + 3):
        part = maps.point_measures(robot, P[:n])
        for k, a in whole.items():
            assert part[k].shape == (n,) + a.shape[1:], k
            assert np.array_equal(part[k], a[:n], equal_nan=True), (k, n)


def test_cube_measures(robot):
    """The synthesis' cube check: actuator values, transmission bounds, IGM and passive-limit
    masks of the fused kernel against the numpy formulas (masks identical, floats 1e-12)."""
    from workbench.design import synthesis

    P = _poses(robot)
    ref = synthesis._cube_measures_numpy(robot, P)
    got = synthesis.cube_measures(robot, P)
    assert kernels.robot_table(robot) is not None        # the kernel path was taken
    q0, lo0, hi0, igm0, pas0 = ref
    q1, lo1, hi1, igm1, pas1 = got
    same = _agree(np.stack([igm1, pas1], -1), np.stack([igm0, pas0], -1), P,
                  lambda X: np.stack(synthesis._cube_measures_numpy(robot, X)[3:], -1))
    assert igm0.any() and pas0.any() and not pas0.all()
    _close(q0[igm0 & same], q1[igm0 & same])
    _close(lo0, lo1, rows=same)
    _close(hi0, hi1, rows=same)
    # the strokes and the assembly mode are not part of the passive mask
    reach = workspace._evaluate_reachable_numpy(robot, P, None, None)
    assert (pas1 & ~reach).any()


def test_reachability(robot):
    P = _poses(robot)
    for thr, psi in ((None, None), (None, (0.5, 2.0)), (0.3, (0.6, 1.6)), (0.45, None)):
        def decide(X, thr=thr, psi=psi):
            r = workspace._evaluate_reachable_numpy(robot, X, thr, psi)
            return r if psi is None else np.stack(r, -1)

        ref = decide(P)
        got = workspace.evaluate_reachable(robot, P, thr, psi)
        _agree(got if psi is None else np.stack(got, -1), ref, P, decide)


def test_reachability_grid_equals_points(robot):
    axes = [np.linspace(-0.3, 0.3, 17), np.linspace(-0.25, 0.35, 13), np.linspace(-0.3, 0.2, 11)]
    P = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
    table = kernels.robot_table(robot)
    F, G = kernels.reachability_grid(table, axes, 0.2, (0.5, 2.0))
    r, g = workspace._evaluate_reachable_numpy(robot, P, 0.2, (0.5, 2.0))
    _agree(np.stack([F.ravel(), G.ravel()], -1), np.stack([r, g], -1), P,
           lambda X: np.stack(workspace._evaluate_reachable_numpy(robot, X, 0.2, (0.5, 2.0)), -1))


def test_singularity_functions(robot):
    P = _poses(robot)
    ref = singularities._singularity_functions_numpy(robot, P)
    got = singularities.singularity_functions(robot, P)
    flags = [i for i, a in enumerate(ref) if a.dtype == bool]
    same = _agree(np.concatenate([np.reshape(got[i], (len(P), -1)) for i in flags], 1),
                  np.concatenate([np.reshape(ref[i], (len(P), -1)) for i in flags], 1), P,
                  lambda X: np.concatenate([np.reshape(singularities._singularity_functions_numpy(
                      robot, X)[i], (len(X), -1)) for i in flags], 1))
    for a, b in zip(ref, got):
        if a.dtype != bool:
            _close(a, b, rows=same)


@pytest.mark.parametrize("kind", [0, 1, 2, 3])
def test_bisection_of_singular_crossings(robot, kind):
    axes = [np.linspace(-0.4, 0.4, 15)] * 3
    P = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
    dA, _, leg_ok = singularities._singularity_functions_numpy(robot, P)
    nxt = P + (axes[0][1] - axes[0][0]) * np.array([0.3, 0.7, 1.0])
    dA1, _, leg1 = singularities._singularity_functions_numpy(robot, nxt)
    with np.errstate(invalid="ignore"):
        sel = np.sign(dA) * np.sign(dA1) < 0 if kind == 0 else leg_ok[:, kind - 1] != leg1[:, kind - 1]
    P0, P1 = P[sel], nxt[sel]
    if not len(P0):
        # no crossing of this kind on the grid (a decoupled robot's det A never changes sign):
        # the kernels' singularity functions must see none either
        kA, _, kleg = singularities.singularity_functions(robot, P)
        kA1, _, kleg1 = singularities.singularity_functions(robot, nxt)
        with np.errstate(invalid="ignore"):
            ksel = (np.sign(kA) * np.sign(kA1) < 0 if kind == 0
                    else kleg[:, kind - 1] != kleg1[:, kind - 1])
        assert not ksel.any()
        return
    ref = singularities.find_crossings(robot, P0, P1, kind, 40, numpy_only=True)
    got = singularities.find_crossings(robot, P0, P1, kind, 40)
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-12)


def test_line_crossings_and_cube(robot):
    box = workspace.default_box(robot, resolution=20)
    axes = workspace.grid_axes(box, 0.03)
    P = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
    s = workspace.WorkspaceSettings()
    F = workspace._evaluate_reachable_numpy(robot, P, None, None).reshape([len(a) for a in axes])
    fast = workspace.reachable_predicate(robot, s)
    plain = lambda X: workspace._evaluate_reachable_numpy(robot, X)          # noqa: E731
    for axis in range(3):
        a = workspace.line_crossings(F, axes, axis, fast, 12)
        b = workspace.line_crossings(F, axes, axis, plain, 12)
        # cut indices and sides come from the same grid F, not from the predicate
        assert np.array_equal(a[0], b[0]) and np.array_equal(a[3], b[3])
        np.testing.assert_allclose(a[1], b[1], rtol=0, atol=1e-12)
        np.testing.assert_allclose(a[2], b[2], rtol=0, atol=1e-12)


def test_cube_kernels(robot):
    """The verified face check and the radial bisection of largest_cube, against numpy."""
    s = workspace.WorkspaceSettings()
    psi = (s.psi_min, s.psi_max)
    plain = lambda X: workspace._evaluate_reachable_numpy(robot, X, None, psi)[1]   # noqa: E731
    fast = workspace.reachable_predicate(robot, s, "psi")
    unit = np.unique(np.round(workspace._face_grid(9)[0], 12), axis=0)
    lo_box, hi_box = np.full(3, -0.3), np.full(3, 0.3)
    C = np.random.default_rng(3).uniform(-0.05, 0.05, (12, 3))

    def faces_good(C, a):
        pts = C[:, None, :] + a[:, None, None] * unit[None]
        inside = np.all((pts >= lo_box - 1e-12) & (pts <= hi_box + 1e-12), axis=-1)
        return (plain(pts.reshape(-1, 3)).reshape(inside.shape) & inside).all(axis=1)

    for a_lo, a_hi in ((0.0, 0.4), (0.15, 0.25)):
        lo, hi = np.full(len(C), a_lo), np.full(len(C), a_hi)
        lo = np.where(faces_good(C, lo), lo, 0.0)
        for _ in range(12):
            mid = 0.5 * (lo + hi)
            g = faces_good(C, mid)
            lo, hi = np.where(g, mid, lo), np.where(g, hi, mid)
        got = fast.verified_sides(C, a_lo, a_hi, 12, unit, lo_box, hi_box)
        # the same bisection: the kernel's midpoints and face tests round on their own
        assert_ulp_close(got, lo, scale=a_hi)
        assert (got > 0.05).any()
        # with a cap (the search only looks for sides above it): the same side above the cap,
        # some side at most the cap elsewhere
        for cap in np.quantile(lo, [0.25, 0.5, 0.9]):
            capped = fast.verified_sides(C, a_lo, a_hi, 12, unit, lo_box, hi_box, cap)
            above = lo > cap
            assert_ulp_close(capped[above], lo[above], scale=a_hi)
            assert np.all(capped[~above] <= cap)
    inner = C
    outer = C + 0.4 * np.random.default_rng(4).normal(size=C.shape)
    keep = plain(inner) & ~plain(outer)
    lo_p, hi_p = inner[keep], outer[keep]
    assert len(lo_p)
    flo, fhi = fast.bisect_segments(lo_p, hi_p, 30)
    for _ in range(30):
        mid = 0.5 * (lo_p + hi_p)
        g = plain(mid)
        lo_p, hi_p = np.where(g[:, None], mid, lo_p), np.where(g[:, None], hi_p, mid)
    assert_ulp_close(flo, lo_p)
    assert_ulp_close(fhi, hi_p)


def test_uncovered_or_disagreeing_robots_fall_back():
    r = workbench.load_robot("orthoglide")

    import copy

    class Other(type(r.legs[0])):          # a leg type kept out of the fused kernels
        type_name = "PRPaR-custom"
        FUSED = False

    r2 = workbench.load_robot("orthoglide")
    leg0 = copy.copy(r2.legs[0])
    leg0.__class__ = Other
    r2.legs = (leg0,) + tuple(r2.legs[1:])
    assert kernels.robot_table(r2) is None
    # a class the registry does not know (here one whose numpy formulas differ from its parent
    # type's): the kernels were not generated for it
    class Wrong(type(r.legs[0])):
        type_name = "PRPaR-wrong"

        def ik_row(self, P):
            q, row, ok = super().ik_row(P)
            return q + 1e-9, row, ok

    r4 = workbench.load_robot("orthoglide")
    leg0 = copy.copy(r4.legs[0])
    leg0.__class__ = Wrong
    r4.legs = (leg0,) + tuple(r4.legs[1:])
    assert kernels.robot_table(r4) is None
    P = np.random.default_rng(1).uniform(-0.2, 0.2, (50, 3))
    np.testing.assert_allclose(workspace.evaluate_reachable(r2, P),
                               workspace._evaluate_reachable_numpy(r, P))
    # a robot whose own numpy formulas differ from the kernels' (e.g. an edited leg type)
    r3 = workbench.load_robot("orthoglide", overrides={"geometry": {"l4a": 0.3112345}})
    base = r3.solve_ik
    r3.solve_ik = lambda P: (lambda q, J, ok: (q + 1e-9, J, ok))(*base(P))
    assert kernels.robot_table(r3) is None
    assert isinstance(r3.inverse_kinematics(P), np.ma.MaskedArray)


def test_monotone_intervals_against_the_coordinates():
    """kernels.monotone_interval: for a coordinate a + c f(t) (f asin, acos, atan, c of either
    sign) and limits inside, across and beyond its range, t lies in the interval exactly where
    the coordinate lies in its limits (on a dense sample of t, away from the thresholds); NaN
    only where tan blows up; ranges of non-monotone coordinates that the limits hold never
    bind."""
    rng = np.random.default_rng(3)
    domain = {"asin": np.linspace(-1, 1, 20001), "acos": np.linspace(-1, 1, 20001),
              "atan": np.linspace(-40, 40, 40001)}
    fn = {"asin": np.arcsin, "acos": np.arccos, "atan": np.arctan}
    cases = [(f, a, c, lo, hi) for f in fn for a in (0.0, 0.3) for c in (1.0, -1.0, 2.5)
             for lo, hi in ((-2.0, 2.0), (-0.4, 0.9), (0.2, 0.5), (-4.0, -3.5), (3.5, 4.0),
                            (-np.pi, np.pi))]
    cases += [(f, 0.0, 1.0, *np.sort(rng.uniform(-2, 4, 2))) for f in fn for _ in range(20)]
    for f, a, c, lo, hi in cases:
        tlo, thi = kernels.monotone_interval((f, a, c, None, None), lo, hi)
        t = domain[f]
        phi = a + c * fn[f](t)
        inside = (phi >= lo) & (phi <= hi)
        if np.isnan(tlo) or np.isnan(thi):
            assert f == "atan", (f, a, c, lo, hi)
            continue
        got = (t >= tlo) & (t <= thi)
        clear = (np.abs(t - tlo) > 1e-9) & (np.abs(t - thi) > 1e-9)
        assert np.array_equal(got[clear], inside[clear]), (f, a, c, lo, hi, tlo, thi)
    # a limit 1e-7 from +-pi/2 on an atan coordinate: decided exactly
    assert np.isnan(kernels.monotone_interval(("atan", 0.0, 1.0, None, None),
                                              0.5 * np.pi - 1e-7, 3.0)[0])
    # non-monotone coordinates: a known range inside the limits never binds, otherwise exact
    assert kernels.monotone_interval((None, 0.0, 1.0, -np.pi, np.pi), -np.pi, np.pi) == \
        (-np.inf, np.inf)
    assert all(np.isnan(kernels.monotone_interval((None, 0.0, 1.0, -np.pi, np.pi), -3.0, 3.0)))
    assert all(np.isnan(kernels.monotone_interval((None, 0.0, 1.0, None, None), -9.0, 9.0)))


@pytest.mark.parametrize("name", ["orthoglide", "1prrr-2prpar"])
def test_an_unknown_leg_type_takes_the_numpy_path_with_the_same_answers(name):
    """A leg kept out of the fused kernels (``FUSED = False``) gets no kernel table: the public
    API then gives the numpy layer's answers."""
    r = workbench.load_robot(name)
    assert kernels.robot_table(r) is not None
    r.legs[1].FUSED = False               # an instance attribute: this robot object only
    assert kernels.robot_table(r) is None
    P = np.random.default_rng(3).uniform(-0.2, 0.2, (500, 3))
    q, J, ok = r.solve_ik(P)
    reach = ok & r.within_limits(P, q)["all"]
    qm = r.inverse_kinematics(P)
    np.testing.assert_array_equal(~np.ma.getmaskarray(qm).any(axis=1), reach)
    np.testing.assert_array_equal(np.asarray(qm)[reach], q[reach])


def test_chebyshev_nearest_is_the_kd_tree_query():
    """The brute-force max-norm nearest distance of largest_cube equals cKDTree(p=inf) exactly."""
    from scipy.spatial import cKDTree

    rng = np.random.default_rng(7)
    S = rng.uniform(-0.2, 0.2, (3000, 3))
    C = np.concatenate([rng.uniform(-0.25, 0.25, (200, 3)), S[:5]])   # on a sample: 0
    got = kernels.chebyshev_nearest(C, S)
    want = cKDTree(S).query(C, p=np.inf)[0]
    # exact on any CPU: a max-norm distance is a subtraction, an abs and a max, each exactly rounded
    assert np.array_equal(got, want)
    assert np.all(got[-5:] == 0.0)
    # a small lattice of centres inside a shell of samples (the search's case, where the
    # kernel keeps only the samples near the lattice)
    u = rng.uniform(-1.0, 1.0, (20000, 3))
    shell = 0.1 * u / np.max(np.abs(u), axis=1)[:, None] * rng.uniform(0.9, 1.1, (20000, 1))
    off = np.stack(np.meshgrid(*([np.arange(-2, 3)] * 3), indexing="ij"), -1).reshape(-1, 3)
    for delta in (1e-2, 1e-3, 1e-5):
        C = 0.003 + delta * off
        assert np.array_equal(kernels.chebyshev_nearest(C, shell),
                              cKDTree(shell).query(C, p=np.inf)[0])
    assert np.all(np.isinf(kernels.chebyshev_nearest(C, shell[:0])))


@pytest.mark.parametrize("seed", [0, 1])
def test_blocked_distance_cascade_equals_the_kd_tree_cascade(seed):
    """distance_map's blocked kernel against its KD-tree queries (kernels.disabled()): the same
    distances to a few ulp (each sums the same squares in its own compiled code), and the kind
    of a locus point at that distance."""
    rng = np.random.default_rng(seed)
    # loci on two spheres and a plane (surfaces, as singular loci are), queries on a 3D grid,
    # a slice and scattered points, near and far (every band of the cascade)
    u = rng.normal(size=(4000, 3))
    u /= np.linalg.norm(u, axis=1)[:, None]
    loci = np.concatenate([0.3 * u[:2000] + [0.1, 0.0, 0.0], 0.12 * u[2000:],
                           np.c_[rng.uniform(-0.5, 0.5, (1500, 2)), np.full(1500, 0.41)]])
    kinds = rng.integers(0, 4, len(loci))
    loci = np.concatenate([loci, loci[:50]])                  # exact duplicates: ties
    kinds = np.concatenate([kinds, (kinds[:50] + 1) % 4])
    ax = np.linspace(-0.45, 0.45, 41)
    G = np.stack(np.meshgrid(ax, ax, ax, indexing="ij"), -1).reshape(-1, 3)
    sl = np.stack(np.meshgrid(ax, ax, [0.05], indexing="ij"), -1).reshape(-1, 3)
    Q = np.concatenate([G, sl, rng.uniform(-1.5, 1.5, (500, 3)), loci[:20]])
    spacing = 0.9 / 40
    d, k = singularities.distance_map(Q, loci, kinds, spacing)
    with kernels.disabled():
        d0, k0 = singularities.distance_map(Q, loci, kinds, spacing)
    np.testing.assert_allclose(d, d0, rtol=4 * np.finfo(float).eps, atol=0)
    assert np.all(d[-20:] == 0.0)
    # the kind is that of a locus point at the reported distance in the band that answered
    same = k == k0
    assert same.mean() > 0.99
    for i in np.flatnonzero(~same):
        dd = np.sqrt(np.sum((loci - Q[i]) ** 2, axis=1))
        assert k[i] in set(kinds[np.abs(dd - d[i]) <= 1e-12 * max(d[i], 1e-300) + 1e-15]) or \
            d[i] > 4 * spacing                      # thinned bands: a point of the thinned set
    # no loci, one locus
    d, k = singularities.distance_map(Q[:10], loci[:0], kinds[:0], spacing)
    assert np.all(np.isinf(d)) and np.all(k == -1)
    d, k = singularities.distance_map(Q[:10], loci[:1], kinds[:1], spacing)
    with kernels.disabled():
        d0, k0 = singularities.distance_map(Q[:10], loci[:1], kinds[:1], spacing)
    np.testing.assert_allclose(d, d0, rtol=4 * np.finfo(float).eps, atol=0)
    assert np.array_equal(k, k0)


@pytest.mark.parametrize("spread", [1.0, 1e6])
def test_blocks_group_points_by_cube(spread):
    """kernels.blocks (counting sort; a sort of the cube indices for sparse points): every point
    once, each block one cube, its bounding box the box of its points."""
    rng = np.random.default_rng(5)
    Q = rng.uniform(-1.0, 1.0, (5000, 3)) * spread
    Q[:100] = Q[100:200]                       # duplicates
    block = 0.1
    order, starts, lo, hi = kernels.blocks(Q, block)
    assert np.array_equal(np.sort(order), np.arange(len(Q)))
    assert starts[0] == 0 and starts[-1] == len(Q) and np.all(np.diff(starts) > 0)
    cells = np.floor((Q - Q.min(0)) / block)
    seen = set()
    for b in range(len(starts) - 1):
        idx = order[starts[b]:starts[b + 1]]
        c = {tuple(r) for r in cells[idx]}
        assert len(c) == 1 and not (c & seen)
        seen |= c
        np.testing.assert_array_equal(lo[b], Q[idx].min(0))
        np.testing.assert_array_equal(hi[b], Q[idx].max(0))


def test_large_batches_take_the_parallel_kernels_with_the_same_answers(robot):
    """Batches of PARALLEL_MIN points and more run on every core: the same masks and values as
    the numpy layer (and as the serial kernel, batch by batch)."""
    n = kernels.PARALLEL_MIN + 17
    P = np.random.default_rng(11).uniform(-0.35, 0.35, (n, 3))
    ik, Ji = robot.inverse_kinematics(P), robot.inverse_jacobian(P)
    with kernels.disabled():
        ik0, Ji0 = robot.inverse_kinematics(P), robot.inverse_jacobian(P)
    same = _agree(np.stack([~np.ma.getmaskarray(Ji)[:, 0, 0], ~np.ma.getmaskarray(ik)[:, 0]], -1),
                  np.stack([~np.ma.getmaskarray(Ji0)[:, 0, 0], ~np.ma.getmaskarray(ik0)[:, 0]], -1),
                  P, _ik_decisions(robot))
    assert (~np.ma.getmaskarray(ik)).any()
    _close(ik.filled(0.0), ik0.filled(0.0), rows=same)
    _close(Ji.filled(0.0), Ji0.filled(0.0), rows=same)
    # the serial kernel, batch by batch, and the parallel one: the same point function inlined
    # in both, without fast-math (the same IEEE operations per point): chunk invariance, to the bit
    small = np.concatenate([robot.inverse_kinematics(P[i:i + 1000]).filled(np.nan)
                            for i in range(0, n, 1000)])
    np.testing.assert_array_equal(small, ik.filled(np.nan))


def test_chunked_public_calls_are_the_point_kernel(robot):
    """inverse_kinematics and inverse_jacobian run a leg at a time over chunks of points, the
    leg's numbers held in registers (loops that vectorise); a point whose limit test is within
    its band of a threshold is computed again by the point function. Their masks are those of
    the point-by-point kernel (kernels.solve_ik, the same formulas per point without
    fast-math) but within rounding of a threshold, and their values agree with it to 4 ulp,
    on poses at every decision edge, in one thread and on every core, for a batch that ends
    inside a chunk."""
    P = _poses(robot)
    P = np.concatenate([P] * (kernels.PARALLEL_MIN // len(P) + 1))[:kernels.PARALLEL_MIN + 77]

    def decide(X):
        _, _, ok, reach = kernels.solve_ik(robot, X)
        return np.stack([ok, reach], -1)

    q, J, ok, reach = kernels.solve_ik(robot, P)
    assert reach.any() and (~reach).any() and (~ok).any()
    for batch in (slice(0, 3001), slice(None)):          # the serial and the parallel kernel
        ik, Ji = robot.inverse_kinematics(P[batch]), robot.inverse_jacobian(P[batch])
        mq, mj = np.ma.getmaskarray(ik), np.ma.getmaskarray(Ji)
        assert (mq == mq[:, :1]).all() and (mj == mj[:, :1, :1]).all()
        r, o = reach[batch], ok[batch]
        same = _agree(np.stack([~mj[:, 0, 0], ~mq[:, 0]], -1), np.stack([o, r], -1), P[batch],
                      decide)
        assert_ulp_close(ik.data[same], np.where(r[:, None], q[batch], 0.0)[same])
        assert_ulp_close(Ji.data[same], np.where(o[:, None, None], J[batch], 0.0)[same])


def test_forward_kernel_against_the_numpy_path(robot):
    """forward_arrays through the fused kernel (the closed form, the IGM at it, the polish and
    the check in one pass per pose) and through the numpy path: the same poses kept (but
    within rounding of a decision), the points equal to rounding as the conditioning amplifies
    it (their dot products and 3 x 3 solves sum in another order: within 1e-14 m where
    kappa(J_h) < 100), and every kept point gives back q through the IGM to the check's
    1e-9 m; in one thread and on every core."""
    rng = np.random.default_rng(5)
    q, _, ok = robot.solve_ik(_poses(robot))
    q = q[ok]
    # reachable values, values near them, and values with no assembly
    q = np.concatenate([q, q + rng.normal(0.0, 1e-3, q.shape), 3.0 * q])
    q = rng.permutation(np.concatenate([q] * (kernels.PARALLEL_MIN // len(q) + 1)))
    q = q[:kernels.PARALLEL_MIN + 33]

    def numpy_path(Q):
        with kernels.disabled():
            return robot.forward_arrays(Q)

    for batch in (slice(0, 4001), slice(None)):          # the serial and the parallel kernel
        Q = q[batch]
        P, ok = robot.forward_arrays(Q)
        P0, ok0 = numpy_path(Q)
        assert ok.any() and (~ok).any()
        assert_decisions_agree(ok, ok0, Q, lambda X: numpy_path(X)[1])
        assert np.isnan(P[~ok]).all()
        both = ok & ok0
        kappa = np.asarray(robot.condition_number(P0[both]))
        well = kappa < 100.0
        assert well.mean() > 0.5
        assert np.abs(P[both][well] - P0[both][well]).max() <= 1e-14
        qk, _, okk = robot.solve_ik(P[ok])
        assert okk.all() and np.abs(qk - Q[ok]).max() < 1e-9


def test_reachability_of_a_large_batch_is_the_serial_kernels_to_the_bit(robot):
    """evaluate_reachable on PARALLEL_MIN points and more takes the parallel twin: the same
    masks as the serial kernel batch by batch (the same point function, no fast-math) and as
    the numpy layer away from the decisions' edges, for every mode (reach, 1/kappa, psi)."""
    from workbench.analysis.workspace import evaluate_reachable

    n = kernels.PARALLEL_MIN + 23
    P = np.random.default_rng(5).uniform(-0.35, 0.35, (n, 3))
    for thr, psi in ((None, None), (0.2, None), (None, (0.5, 2.0)), (0.1, (0.5, 2.0))):
        big = evaluate_reachable(robot, P, thr, psi)
        parts = [evaluate_reachable(robot, P[i:i + 999], thr, psi) for i in range(0, n, 999)]
        if psi is None:
            small = np.concatenate(parts)
            got = big
        else:
            small = np.concatenate([p[1] for p in parts])
            got = big[1]
            np.testing.assert_array_equal(big[0], np.concatenate([p[0] for p in parts]))
        np.testing.assert_array_equal(got, small)
        assert 100 < np.count_nonzero(got) < n - 100          # both answers, many times
        with kernels.disabled():
            ref = evaluate_reachable(robot, P, thr, psi)
        ref = ref if psi is None else ref[1]
        assert np.count_nonzero(ref != got) <= 2, (thr, psi)   # at a threshold's edge only


def test_status_determinants_from_the_kernels_are_the_numpy_formulas():
    """The drag's status takes det A and det B from the map kernels: on every bundled robot,
    at poses in and out of reach, the same masks and the numpy formulas' values to a few ulp
    (both are products of unit-scale factors, so 8 ulp of 1 absolute)."""
    from workbench.gui.state import normalized_determinants, pose_status
    from workbench.robots import bundled_names

    rng = np.random.default_rng(7)
    for name in bundled_names():
        r = workbench.load_robot(name)
        P = np.asarray(r.HOME, float) + rng.uniform(-0.3, 0.3, (4000, 3))
        dA, dB, ok = normalized_determinants(r, P)
        with kernels.disabled():
            rA, rB, rok = normalized_determinants(r, P)
        assert 0.1 < ok.mean() < 1.0, name            # both sides of the boundary sampled
        np.testing.assert_array_equal(ok, rok, err_msg=name)
        assert_ulp_close(dA, rA, 8, scale=1.0, err_msg=name)
        assert_ulp_close(dB, rB, 8, scale=1.0, err_msg=name)
        st = pose_status(r, r.HOME)
        with kernels.disabled():
            ref = pose_status(r, r.HOME)
        for key in ("q", "theta", "Jinv", "psi"):
            np.testing.assert_allclose(getattr(st, key), getattr(ref, key), rtol=1e-12,
                                       atol=1e-15, err_msg=f"{name} {key}")
        # the estimate's second differences divide the determinants' few-ulp differences by
        # h^2 = 1e-8: 1e-16 / 1e-8 relative to the curvature term
        assert st.dist_sing == pytest.approx(ref.dist_sing, rel=1e-6), name
        assert (st.reachable, st.level, st.messages) == (ref.reachable, ref.level, ref.messages)
