"""Tolerances between two code paths.

Two code paths that evaluate the same formulas (a numba kernel and the numpy formulas, a
generated model and the hand-written one, two batch sizes through BLAS) round differently on
different CPUs: numba compiles for the host CPU, OpenBLAS and numpy pick their kernels by CPU
(with or without FMA) and by the shape of the call, so a row of a batch of nine and the same
pose alone can differ in the last bit. Such comparisons use these helpers; bit-equality is kept
only where one path is compared with itself (determinism, prefix or chunk invariance of one
kernel, the same function twice, saved and reloaded).
"""

from __future__ import annotations

import itertools

import numpy as np

EPS = np.finfo(float).eps


def ulps(n: float, scale) -> float:
    """``n`` units in the last place of numbers of magnitude ``scale``."""
    return float(n * EPS * np.max(np.abs(scale)))


def assert_ulp_close(actual, desired, n: float = 4, scale=None, err_msg: str = "") -> None:
    """``actual`` equals ``desired`` to ``n`` ulp of ``scale`` (default: the largest |desired|,
    at least 1: the numbers a result is computed from are of the order of its largest entry)."""
    desired = np.asarray(desired, float)
    if scale is None:
        finite = desired[np.isfinite(desired)]
        scale = max(1.0, float(np.max(np.abs(finite)))) if finite.size else 1.0
    np.testing.assert_allclose(actual, desired, rtol=0, atol=ulps(n, scale), err_msg=err_msg)


def assert_rel_close(actual, desired, rel: float = 1e-12, err_msg: str = "") -> None:
    """``actual`` equals ``desired`` to ``rel`` of the largest |desired|: for results computed
    through a chain of operations (kinematics, solves), where a last-bit difference at the start
    grows with the conditioning of the steps after it."""
    desired = np.asarray(desired, float)
    finite = desired[np.isfinite(desired)]
    scale = float(np.max(np.abs(finite))) if finite.size else 1.0
    np.testing.assert_allclose(actual, desired, rtol=0, atol=rel * scale, err_msg=err_msg)


def assert_decisions_agree(got, want, P, decide, n: int = 4, err_msg: str = "") -> None:
    """Two code paths' yes/no answers for poses ``P`` agree, except at a pose where the
    reference itself answers both ways within ``n`` ulp of the pose in each coordinate (a pose
    within rounding of a threshold: the tests put some there on purpose).

    Parameters
    ----------
    got, want : array of bool, shape (N,) or (N, k)
        The answers of the path under test and of the reference path.
    P : array, shape (N, 3)
    decide : callable (M, 3) -> array of bool, shape (M,) or (M, k)
        The reference path (it gives ``want`` for ``P``).
    """
    got, want = np.asarray(got), np.asarray(want)
    assert got.shape == want.shape, (got.shape, want.shape)
    bad = np.flatnonzero((got != want).reshape(len(got), -1).any(axis=1))
    if not len(bad):
        return
    steps = np.array(list(itertools.product(range(-n, n + 1), repeat=3)), float)
    for i in bad:
        p = np.asarray(P[i], float)
        ulp = np.spacing(np.maximum(np.abs(p), np.finfo(float).tiny))
        near = decide(p + steps * ulp)
        near = np.asarray(near).reshape(len(steps), -1)
        g = got[i].reshape(-1)
        ok = all(np.any(near[:, j] == g[j]) for j in range(len(g)))
        assert ok, (f"{err_msg} pose {i} {p.tolist()}: {g.tolist()} where the reference says "
                    f"{want[i].reshape(-1).tolist()} within {n} ulp of the pose")
