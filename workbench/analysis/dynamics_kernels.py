"""Fused numba kernels of the closed-form inverse dynamics (:mod:`workbench.analysis.dynamics`).

One pass per sample, in float64 and without fast-math, of what the numpy path does in a dozen
passes over (N, 3) and (N, 3, 3) temporaries:

* from the platform motion (P, v, a) (:func:`cartesian`, behind
  :func:`~workbench.analysis.dynamics.inverse_dynamics_cartesian`): the leg coordinates
  (:meth:`PRPaRLeg.inverse`, :meth:`PRRRLeg.inverse`), the leg Jacobians ``J_i`` and
  ``Jdot_i thetadot_i`` (:meth:`Leg.jacobian`, :meth:`Leg.jacobian_dot_rate`), the rates
  ``thetadot_i = J_i^-1 v`` and accelerations ``thetaddot_i = J_i^-1 (a - Jdot_i thetadot_i)``
  (``robot.motion``), then as below;
* from (theta, thetadot, thetaddot) (:func:`joint_space`, behind
  :func:`~workbench.analysis.dynamics.inverse_dynamics` and ``run_dynamics``): the Lagrange
  terms ``tau_i`` of each leg (the generated ``terms_<type>`` of
  :mod:`workbench.analysis.lagrange_generated`, compiled here: the numpy path runs the very same
  function on columns) and the block elimination of
  :func:`~workbench.analysis.dynamics.solve_multipliers` (``u_i``, ``w_i`` from the adjugate
  inverse of ``J_i^T``, ``F = U^-1 sum_i w_i``, the multipliers).

The rates use the inverse ``J_i^-1 = (J_i^-T)^T`` that the elimination needs anyway, where the
numpy path calls LAPACK's LU solve: the two agree to rounding times the condition number of
``J_i`` (tests/test_dynamics.py checks 1e-12 relative against the numpy path, unreachable
poses and parallel singularities included).

Robots
------
A robot is described by a small table (:func:`dynamics_table`): per leg its type (PRPaR or
PRRR), its frame ``E``, ``c - o``, its lengths and elbow sign, and the coefficients K of its
generated Lagrange terms (inertia, geometry and gravity). A leg of another type, a robot with
another number of legs or coordinates, or one whose numpy path disagrees with the kernels on a
seeded sample (checked once per table content) gets ``None``: the callers use the numpy path.

Compilation and threads
-----------------------
``cache=True`` keeps the compiled code on disk; :func:`compile_all` fills that cache (a fresh
checkout's first call compiles for about 10 s of CPU). The kernels run in parallel over the
samples under the threading layer chosen in :mod:`workbench.kernels` (``workqueue``: survives
``fork()``) and take that module's lock (the layer is not re-entrant).

The compiled kernels contain the generated terms: numba's disk cache does not notice a change
of :mod:`workbench.analysis.lagrange_generated` alone, so :data:`GENERATED_SHA256` records the
generated file this module was last built against (tests/test_dynamics.py fails when they
differ; update the constant, which also invalidates the cache).
"""

from __future__ import annotations

import hashlib
import math
import threading
from pathlib import Path

import numpy as np
from numba import njit, prange

from workbench import kernels as _wk
from workbench.analysis import lagrange_generated as lg

__all__ = ["dynamics_table", "cartesian", "joint_space", "compile_all", "disabled",
           "GENERATED_SHA256"]

#: sha256 of workbench/analysis/lagrange_generated.py that the kernels below were built against
GENERATED_SHA256 = "b0234d545364c2e763e52728341c0cd7b4f7e363d8f11b7638dd1085ae87d054"

_LOCK = getattr(_wk, "_LOCK", None) or threading.RLock()
_JIT = dict(cache=True, fastmath=False, error_model="numpy", nogil=True)

PRPAR, PRRR = 0.0, 1.0
# table columns: type, E row-major (E[j, k] at 1 + 3 j + k), c - o, l3, l4, elbow
TYPE, E0, D0, L3, L4, ELBOW, NT = 0, 1, 10, 13, 14, 15, 16

assert lg.LEG_ANGLES == {"PRPaR": ("phi2", "phi3"), "PRRR": ("phi2", "phi2 + phi3")}, \
    "the angles of the generated terms changed: update _trig"
_terms_prpar = njit(**_JIT)(lg.terms_PRPaR)
_terms_prrr = njit(**_JIT)(lg.terms_PRRR)


def generated_sha256() -> str:
    """sha256 of the generated Lagrange module as it is on disk."""
    return hashlib.sha256(Path(lg.__file__).read_bytes()).hexdigest()


# --- one leg, one sample -----------------------------------------------------------------------
@njit(**_JIT)
def _ik(x, y, z, T, i):
    """``Leg.inverse`` of one leg at one platform point: (q, phi2, phi3, ok)."""
    xc = x + T[i, D0]
    yc = y + T[i, D0 + 1]
    zc = z + T[i, D0 + 2]
    pe = xc * T[i, E0] + yc * T[i, E0 + 3] + zc * T[i, E0 + 6]
    pf = xc * T[i, E0 + 1] + yc * T[i, E0 + 4] + zc * T[i, E0 + 7]
    pg = xc * T[i, E0 + 2] + yc * T[i, E0 + 5] + zc * T[i, E0 + 8]
    l4 = T[i, L4]
    if T[i, TYPE] == PRPAR:
        rad = l4 ** 2 - pf ** 2 - pg ** 2
        if not rad > 0.0:
            return 0.0, 0.0, 0.0, False
        S = math.sqrt(rad)
        t = -pf / l4
        if t < -1.0:
            t = -1.0
        elif t > 1.0:
            t = 1.0
        return pe + S, math.atan2(pg, S), math.asin(t), True
    l3 = T[i, L3]
    d2 = pf * pf + pg * pg
    c3 = (d2 - l3 ** 2 - l4 ** 2) / (2 * l3 * l4)
    if not abs(c3) < 1.0:
        return 0.0, 0.0, 0.0, False
    phi3 = T[i, ELBOW] * math.acos(c3)
    phi2 = math.atan2(pg, pf) - math.atan2(l4 * math.sin(phi3), l3 + l4 * math.cos(phi3))
    phi2 = (phi2 + np.pi) % (2 * np.pi) - np.pi
    return pe, phi2, phi3, True


@njit(**_JIT)
def _trig(T, i, p2, p3):
    """The cosines and sines of one leg's Jacobian and Lagrange terms: (cos phi2, sin phi2,
    cos u, sin u) with u = phi3 (PRPaR) or phi2 + phi3 (PRRR), the generator's LEG_ANGLES."""
    if T[i, TYPE] == PRPAR:
        return math.cos(p2), math.sin(p2), math.cos(p3), math.sin(p3)
    p23 = p2 + p3
    return math.cos(p2), math.sin(p2), math.cos(p23), math.sin(p23)


@njit(**_JIT)
def _jacobian(T, i, c2, s2, c3, s3):
    """``Leg.jacobian`` of one leg: J row-major (9 floats), from :func:`_trig`."""
    e0, e1, e2 = T[i, E0], T[i, E0 + 3], T[i, E0 + 6]
    f0, f1, f2 = T[i, E0 + 1], T[i, E0 + 4], T[i, E0 + 7]
    g0, g1, g2 = T[i, E0 + 2], T[i, E0 + 5], T[i, E0 + 8]
    l4 = T[i, L4]
    if T[i, TYPE] == PRPAR:
        # du2 = E (-c3 s2, 0, -c3 c2), du3 = E (-s3 c2, c3, s3 s2); J = [e, -l4 du2, -l4 du3]
        a0, a2 = -c3 * s2, -c3 * c2
        b0, b1, b2 = -s3 * c2, c3, s3 * s2
        return (e0, -l4 * (a0 * e0 + a2 * g0), -l4 * (b0 * e0 + b1 * f0 + b2 * g0),
                e1, -l4 * (a0 * e1 + a2 * g1), -l4 * (b0 * e1 + b1 * f1 + b2 * g1),
                e2, -l4 * (a0 * e2 + a2 * g2), -l4 * (b0 * e2 + b1 * f2 + b2 * g2))
    l3 = T[i, L3]
    c23, s23 = c3, s3
    # J = E [[1, 0, 0], [0, -l3 s2 - l4 s23, -l4 s23], [0, l3 c2 + l4 c23, l4 c23]]
    m11, m12 = -l3 * s2 - l4 * s23, -l4 * s23
    m21, m22 = l3 * c2 + l4 * c23, l4 * c23
    return (e0, f0 * m11 + g0 * m21, f0 * m12 + g0 * m22,
            e1, f1 * m11 + g1 * m21, f1 * m12 + g1 * m22,
            e2, f2 * m11 + g2 * m21, f2 * m12 + g2 * m22)


@njit(**_JIT)
def _jdot_rate(T, i, c2, s2, c3, s3, d2, d3):
    """``Leg.jacobian_dot_rate`` of one leg (3 floats), from :func:`_trig`."""
    e0, e1, e2 = T[i, E0], T[i, E0 + 3], T[i, E0 + 6]
    f0, f1, f2 = T[i, E0 + 1], T[i, E0 + 4], T[i, E0 + 7]
    g0, g1, g2 = T[i, E0 + 2], T[i, E0 + 5], T[i, E0 + 8]
    l4 = T[i, L4]
    if T[i, TYPE] == PRPAR:
        dd, dx, ee = d2 * d2, d2 * d3, d3 * d3
        u0 = -c3 * c2 * dd + 2 * (s3 * s2) * dx + (-c3 * c2) * ee
        u1 = (-s3) * ee
        u2 = c3 * s2 * dd + 2 * (s3 * c2) * dx + c3 * s2 * ee
        return (-l4 * (u0 * e0 + u1 * f0 + u2 * g0), -l4 * (u0 * e1 + u1 * f1 + u2 * g1),
                -l4 * (u0 * e2 + u1 * f2 + u2 * g2))
    l3 = T[i, L3]
    c23, s23 = c3, s3
    d23 = d2 + d3
    ay = -l3 * c2 * d2 ** 2 - l4 * c23 * d23 ** 2
    az = -l3 * s2 * d2 ** 2 - l4 * s23 * d23 ** 2
    return f0 * ay + g0 * az, f1 * ay + g1 * az, f2 * ay + g2 * az


@njit(**_JIT)
def _inv3(a, b, c, d, e, f, g, h, i):
    """``dynamics._inv3`` of one matrix [[a, b, c], [d, e, f], [g, h, i]]: row-major inverse."""
    A, B, C = e * i - f * h, f * g - d * i, d * h - e * g
    det = a * A + b * B + c * C
    return (A / det, (c * h - b * i) / det, (b * f - c * e) / det,
            B / det, (a * i - c * g) / det, (c * d - a * f) / det,
            C / det, (b * g - a * h) / det, (a * e - b * d) / det)


@njit(**_JIT)
def _inv_jt(J):
    """Inverse of J^T (``_inv3(swapaxes(J))``) for J row-major."""
    return _inv3(J[0], J[3], J[6], J[1], J[4], J[7], J[2], J[5], J[8])


@njit(**_JIT)
def _tau(Ki, T, i, c2, s2, c3, s3, dq, d2, d3, ddq, dd2, dd3):
    """Lagrange terms of leg i (generated ``terms_<type>``) with its coefficients Ki, from the
    cosines and sines of :func:`_trig` (the generator's ``LEG_ANGLES``)."""
    if T[i, TYPE] == PRPAR:
        return _terms_prpar(Ki, c2, s2, c3, s3, dq, d2, d3, ddq, dd2, dd3)
    return _terms_prrr(Ki, c2, s2, c3, s3, dq, d2, d3, ddq, dd2, dd3)


@njit(**_JIT)
def _uw(N, t0, t1, t2):
    """``u_i = N[:, 0]`` and ``w_i = N tau_i`` for N = J_i^-T row-major."""
    return (N[0], N[3], N[6],
            N[0] * t0 + N[1] * t1 + N[2] * t2,
            N[3] * t0 + N[4] * t1 + N[5] * t2,
            N[6] * t0 + N[7] * t1 + N[8] * t2)


@njit(**_JIT)
def _eliminate(ua, ub, uc, F, lam, n):
    """F and lambda of sample n from ``(u_i, w_i)`` of the three legs (``solve_multipliers``)."""
    W0 = ua[3] + ub[3] + uc[3]
    W1 = ua[4] + ub[4] + uc[4]
    W2 = ua[5] + ub[5] + uc[5]
    # U = [u_a u_b u_c] (columns)
    Ui = _inv3(ua[0], ub[0], uc[0], ua[1], ub[1], uc[1], ua[2], ub[2], uc[2])
    F0 = Ui[0] * W0 + Ui[1] * W1 + Ui[2] * W2
    F1 = Ui[3] * W0 + Ui[4] * W1 + Ui[5] * W2
    F2 = Ui[6] * W0 + Ui[7] * W1 + Ui[8] * W2
    F[n, 0], F[n, 1], F[n, 2] = F0, F1, F2
    lam[n, 0] = ub[0] * F1 - ub[3]
    lam[n, 1] = ub[1] * F1 - ub[4]
    lam[n, 2] = ub[2] * F1 - ub[5]
    lam[n, 3] = uc[0] * F2 - uc[3]
    lam[n, 4] = uc[1] * F2 - uc[4]
    lam[n, 5] = uc[2] * F2 - uc[5]


@njit(**_JIT)
def _leg_joint(T, Ki, i, th, dth, ddth, n):
    k = 3 * i
    p2, p3 = th[n, k + 1], th[n, k + 2]
    c2, s2, c3, s3 = _trig(T, i, p2, p3)
    N = _inv_jt(_jacobian(T, i, c2, s2, c3, s3))
    t0, t1, t2 = _tau(Ki, T, i, c2, s2, c3, s3, dth[n, k], dth[n, k + 1], dth[n, k + 2],
                      ddth[n, k], ddth[n, k + 1], ddth[n, k + 2])
    return _uw(N, t0, t1, t2)


@njit(parallel=True, **_JIT)
def _k_joint(th, dth, ddth, T, Ka, Kb, Kc, F, lam):
    for n in prange(th.shape[0]):
        ua = _leg_joint(T, Ka, 0, th, dth, ddth, n)
        ub = _leg_joint(T, Kb, 1, th, dth, ddth, n)
        uc = _leg_joint(T, Kc, 2, th, dth, ddth, n)
        _eliminate(ua, ub, uc, F, lam, n)


@njit(**_JIT)
def _leg_cart(T, Ki, i, q, p2, p3, v0, v1, v2, a0, a1, a2):
    c2, s2, c3, s3 = _trig(T, i, p2, p3)
    N = _inv_jt(_jacobian(T, i, c2, s2, c3, s3))
    # thetadot = J^-1 v = N^T v
    dq = N[0] * v0 + N[3] * v1 + N[6] * v2
    d2 = N[1] * v0 + N[4] * v1 + N[7] * v2
    d3 = N[2] * v0 + N[5] * v1 + N[8] * v2
    j0, j1, j2 = _jdot_rate(T, i, c2, s2, c3, s3, d2, d3)
    r0, r1, r2 = a0 - j0, a1 - j1, a2 - j2
    ddq = N[0] * r0 + N[3] * r1 + N[6] * r2
    dd2 = N[1] * r0 + N[4] * r1 + N[7] * r2
    dd3 = N[2] * r0 + N[5] * r1 + N[8] * r2
    t0, t1, t2 = _tau(Ki, T, i, c2, s2, c3, s3, dq, d2, d3, ddq, dd2, dd3)
    return _uw(N, t0, t1, t2)


@njit(parallel=True, **_JIT)
def _k_cart(P, v, a, T, Ka, Kb, Kc, F, lam, ok):
    for n in prange(P.shape[0]):
        x, y, z = P[n, 0], P[n, 1], P[n, 2]
        qa, p2a, p3a, oka = _ik(x, y, z, T, 0)
        qb, p2b, p3b, okb = _ik(x, y, z, T, 1)
        qc, p2c, p3c, okc = _ik(x, y, z, T, 2)
        good = oka and okb and okc
        ok[n] = good
        if not good:
            for k in range(3):
                F[n, k] = np.nan
            for k in range(6):
                lam[n, k] = np.nan
            continue
        v0, v1, v2 = v[n, 0], v[n, 1], v[n, 2]
        a0, a1, a2 = a[n, 0], a[n, 1], a[n, 2]
        ua = _leg_cart(T, Ka, 0, qa, p2a, p3a, v0, v1, v2, a0, a1, a2)
        ub = _leg_cart(T, Kb, 1, qb, p2b, p3b, v0, v1, v2, a0, a1, a2)
        uc = _leg_cart(T, Kc, 2, qc, p2c, p3c, v0, v1, v2, a0, a1, a2)
        _eliminate(ua, ub, uc, F, lam, n)


# --- robot tables ------------------------------------------------------------------------------
class DynamicsTable:
    """Kernel arguments of one robot and gravity: the leg table T (3, NT) and coefficients K."""

    __slots__ = ("T", "K", "key", "args")

    def __init__(self, T, K):
        self.T = np.ascontiguousarray(T, dtype=np.float64)
        self.K = np.ascontiguousarray(K, dtype=np.float64)
        self.key = self.T.tobytes() + self.K.tobytes()
        #: T and one contiguous coefficient row per leg (no slicing inside the kernels)
        self.args = (self.T,) + tuple(np.ascontiguousarray(k) for k in self.K)


_VALID: dict = {}
_DISABLED = [False]


def disabled() -> "_wk.Switch":
    """Context manager: the dynamics take the plain numpy path (benchmarks' reference).
    ``workbench.kernels.disabled()`` does the same for every kernel, these included."""
    return _wk.Switch(_DISABLED)


def _is_disabled() -> bool:
    return _DISABLED[0] or not _wk.enabled()


def _build_table(robot, gravity) -> DynamicsTable | None:
    from workbench.analysis.dynamics import _leg_parameters

    legs = getattr(robot, "legs", ())
    if len(legs) != 3:
        return None
    T = np.zeros((3, NT))
    rows = []
    for i, leg in enumerate(legs):
        name = getattr(leg, "type_name", None)
        if name not in ("PRPaR", "PRRR") or getattr(leg, "n_coordinates", 3) != 3 \
                or tuple(getattr(leg, "actuated_coordinates", (0,))) != (0,):
            return None
        try:
            E = np.asarray(leg.E, float)
            d = np.asarray(leg.c, float) - np.asarray(leg.o, float)
            T[i, L4] = float(leg.l4)
            if name == "PRRR":
                T[i, L3], T[i, ELBOW] = float(leg.l3), float(leg.elbow)
        except (AttributeError, TypeError, ValueError):
            return None
        if E.shape != (3, 3) or d.shape != (3,):
            return None
        T[i, TYPE] = PRPAR if name == "PRPaR" else PRRR
        T[i, E0:E0 + 9] = E.reshape(9)
        T[i, D0:D0 + 3] = d
        rows.append(lg.COEFFICIENTS[name](*_leg_parameters(robot, i, leg, gravity)))
    K = np.zeros((3, max(len(r) for r in rows)))
    for i, r in enumerate(rows):
        K[i, :len(r)] = r
    return DynamicsTable(T, K)


def _agrees(robot, table, gravity) -> bool:
    """The kernels reproduce this robot's numpy dynamics on a seeded sample (formulas, not
    rounding: 1e-9 of the largest force)."""
    from workbench.analysis import dynamics as dy

    rng = np.random.default_rng(20270101)
    n = 64
    th, dth, ddth = rng.uniform(-1.0, 1.0, (3, n, 9))
    F, lam = dy._inverse_dynamics_block_numpy(robot, th, dth, ddth, gravity)
    kF, klam = _joint_with(table, th, dth, ddth)
    ref = np.concatenate([F, lam], 1)
    got = np.concatenate([kF, klam], 1)
    if not np.allclose(got, ref, rtol=0, atol=1e-9 * np.nanmax(np.abs(ref))):
        return False
    # platform motion around the home pose (the numpy joint motion on the reachable poses only:
    # robot.motion cannot solve the rates at the placeholder theta = 0 of a PRRR leg)
    P = np.asarray(robot.HOME, float) + rng.uniform(-0.05, 0.05, (n, 3))
    P[0] = robot.HOME
    v, a = rng.uniform(-1.0, 1.0, (2, n, 3))
    _, ok = robot.joint_coordinates(P)
    kF, klam, kok = _cart_with(table, P, v, a)
    if not np.array_equal(ok, kok) or not ok.any():
        return False
    try:
        theta, d1, d2, _ = robot.motion(P[ok], v[ok], a[ok])
    except np.linalg.LinAlgError:
        return False
    F, lam = dy._inverse_dynamics_block_numpy(robot, theta, d1, d2, gravity)
    ref = np.concatenate([F, lam], 1)
    got = np.concatenate([kF, klam], 1)[ok]
    return bool(np.allclose(got, ref, rtol=0, atol=1e-9 * np.abs(ref).max()))


def dynamics_table(robot, gravity: float) -> DynamicsTable | None:
    """The kernel table of a robot and gravity, or None (the numpy path is used)."""
    if _is_disabled():
        return None
    table = _build_table(robot, float(gravity))
    if table is None:
        return None
    key = (type(robot).__qualname__, table.key)
    valid = _VALID.get(key)
    if valid is None:
        with np.errstate(all="ignore"):
            valid = _VALID[key] = _agrees(robot, table, float(gravity))
    return table if valid else None


# --- entry points ------------------------------------------------------------------------------
def _rows(x, k):
    x = np.asarray(x, dtype=np.float64)
    return np.ascontiguousarray(x.reshape(-1, k))


def _joint_with(table, theta, dtheta, ddtheta):
    th, dth, ddth = _rows(theta, 9), _rows(dtheta, 9), _rows(ddtheta, 9)
    n = len(th)
    F = np.empty((n, 3))
    lam = np.empty((n, 6))
    with _LOCK:
        _k_joint(th, dth, ddth, *table.args, F, lam)
    return F, lam


def _cart_with(table, P, v, a):
    P, v, a = _rows(P, 3), _rows(v, 3), _rows(a, 3)
    n = len(P)
    F = np.empty((n, 3))
    lam = np.empty((n, 6))
    ok = np.empty(n, bool)
    with _LOCK:
        _k_cart(P, v, a, *table.args, F, lam, ok)
    return F, lam, ok


def joint_space(table, theta, dtheta, ddtheta):
    """``(F, lam)`` as :func:`~workbench.analysis.dynamics.inverse_dynamics` (method
    ``"lagrange"``) for (N, 9) leg coordinates, rates and accelerations."""
    return _joint_with(table, theta, dtheta, ddtheta)


def cartesian(table, P, v, a):
    """``(F, lam, ok)`` as :func:`~workbench.analysis.dynamics.inverse_dynamics_cartesian`
    (method ``"lagrange"``) for (N, 3) platform positions, velocities and accelerations."""
    return _cart_with(table, P, v, a)


def compile_all() -> float:
    """Compile (or load from the disk cache) every dynamics kernel; returns the seconds."""
    import time

    import workbench

    t0 = time.perf_counter()
    robot = workbench.load_robot("orthoglide")
    table = _build_table(robot, 9.81)
    z = np.zeros((2, 9))
    joint_space(table, z, z, z)
    P = np.zeros((2, 3))
    cartesian(table, P, P, P)
    return time.perf_counter() - t0
