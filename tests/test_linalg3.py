"""Closed-form 3x3 linear algebra against LAPACK (numpy.linalg) on seeded random matrices."""

import numpy as np
import pytest

from workbench.linalg3 import (adjugate3, condition_number3, det3, gram3, inv3,
                               inverse_condition_number3, singular_values3, sym_eigvals3)

from tolerance import assert_decisions_agree

# compares numerical code paths: .ci/portable runs it again with another machine's rounding
pytestmark = pytest.mark.numerics


def _with_singular_values(rng, n, sv):
    U = np.linalg.qr(rng.normal(size=(n, 3, 3)))[0]
    V = np.linalg.qr(rng.normal(size=(n, 3, 3)))[0]
    return U * np.asarray(sv, float)[..., None, :] @ V


def test_det_inv_adjugate_random():
    rng = np.random.default_rng(0)
    M = rng.normal(size=(5000, 3, 3))
    np.testing.assert_allclose(det3(M), np.linalg.det(M), rtol=1e-10, atol=1e-13)
    Minv, d = inv3(M, return_det=True)
    np.testing.assert_allclose(d, np.linalg.det(M), rtol=1e-10, atol=1e-13)
    np.testing.assert_allclose(Minv @ M, np.broadcast_to(np.eye(3), M.shape), atol=1e-8)
    np.testing.assert_allclose(M @ adjugate3(M), d[:, None, None] * np.eye(3), atol=1e-12)
    np.testing.assert_allclose(gram3(M), np.swapaxes(M, 1, 2) @ M, atol=1e-13)


def test_inv_singular_gives_nonfinite_not_error():
    M = np.array([[[1.0, 2, 3], [2, 4, 6], [0, 1, 1]]])
    Minv, d = inv3(M, return_det=True)
    assert d[0] == 0.0 and not np.all(np.isfinite(Minv))


def test_singular_values_random():
    rng = np.random.default_rng(1)
    M = rng.normal(size=(20000, 3, 3)) * rng.uniform(0.01, 100, size=(20000, 1, 1))
    s = singular_values3(M)
    ref = np.linalg.svd(M, compute_uv=False)
    np.testing.assert_allclose(s, ref, rtol=1e-9, atol=0)
    np.testing.assert_allclose(condition_number3(M), np.linalg.cond(M), rtol=1e-9)
    np.testing.assert_allclose(inverse_condition_number3(M), 1 / np.linalg.cond(M), rtol=1e-9)


@pytest.mark.parametrize("sv", [
    (1.0, 1.0, 1.0),            # isotropic (Orthoglide at P = 0)
    (2.0, 1.0, 1.0),            # repeated smallest pair
    (2.0, 2.0, 1.0),            # repeated largest pair
    (1.0, 1.0 + 1e-9, 0.3),     # nearly repeated
    (3.0, 0.7, 1e-9),           # near singular
    (1.0, 0.5, 0.0),            # singular
])
def test_singular_values_structured(sv):
    rng = np.random.default_rng(2)
    M = _with_singular_values(rng, 2000, sv)
    s = singular_values3(M)
    assert np.all(np.isfinite(s))
    assert np.all(np.diff(s, axis=-1) <= 1e-12)
    ref = np.linalg.svd(M, compute_uv=False)
    # repeated roots are sqrt(eps)-sensitive through the characteristic cubic (module doc)
    np.testing.assert_allclose(s, ref, rtol=0, atol=5e-8 * max(sv))
    # an isolated smallest one to much better than sqrt(eps): it comes from det(M)
    if sv[2] < 0.5 * sv[1]:
        np.testing.assert_allclose(s[:, 2], ref[:, 2], rtol=0, atol=1e-13 * max(sv))


def test_sym_eigvals():
    rng = np.random.default_rng(3)
    A = rng.normal(size=(5000, 3, 3))
    S = A + np.swapaxes(A, 1, 2)
    ref = np.linalg.eigvalsh(S)[:, ::-1]
    np.testing.assert_allclose(sym_eigvals3(S), ref, rtol=0, atol=1e-11)
    # triple root
    np.testing.assert_allclose(sym_eigvals3(np.eye(3)[None] * 2.5), [[2.5, 2.5, 2.5]], atol=1e-15)


def test_batch_shapes():
    rng = np.random.default_rng(4)
    M = rng.normal(size=(4, 5, 3, 3))
    assert singular_values3(M).shape == (4, 5, 3)
    assert det3(M).shape == (4, 5)
    assert inv3(M).shape == (4, 5, 3, 3)


def test_robot_condition_number_matches_lapack():
    import workbench

    rng = np.random.default_rng(6)
    for name in ("orthoglide", "1prrr-2prpar"):
        robot = workbench.load_robot(name)
        P = rng.uniform(-0.15, 0.15, (40000, 3))      # more than one chunk
        c = robot.condition_number(P)
        _, Jinv, ok = robot.solve_ik(P)
        # the public condition number takes the fused kernel, solve_ik the numpy formulas
        assert_decisions_agree(~c.mask, ok, P, lambda X: robot.solve_ik(X)[2])
        same = ~c.mask & ok
        np.testing.assert_allclose(c.data[same], np.linalg.cond(Jinv[same]), rtol=1e-9)
        assert robot.condition_number([0.0, 0.0, 0.0]) == pytest.approx(
            np.linalg.cond(robot.solve_ik(np.zeros((1, 3)))[1][0]), rel=1e-9)


def test_cross_rows_against_numpy():
    """The row-wise cross product equals numpy.cross, with a (3,) vector on either side and
    for complex steps (the chain's complex-step derivatives)."""
    from workbench.linalg3 import cross

    rng = np.random.default_rng(7)
    a, b, v = rng.normal(size=(50, 3)), rng.normal(size=(50, 3)), rng.normal(size=3)
    np.testing.assert_allclose(cross(a, b), np.cross(a, b), rtol=0, atol=1e-15)
    np.testing.assert_allclose(cross(v, b), np.cross(v, b), rtol=0, atol=1e-15)
    np.testing.assert_allclose(cross(a, v), np.cross(a, v), rtol=0, atol=1e-15)
    z = a + 1e-20j * b
    assert cross(z, v).dtype == complex
    np.testing.assert_allclose(cross(z, v), np.cross(z, v), rtol=0, atol=1e-15)
