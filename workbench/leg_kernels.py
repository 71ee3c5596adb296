"""The fused kernels that evaluate legs (the IGM with J_h^-1, the limits, det A and det B, the
maps' measures, the bisections): the text that :mod:`workbench.kernels` compiles once per set of
registered leg types.

This file is not imported as it is: :func:`workbench.kernels.leg_kernels` writes it, followed by
the generated dispatch over the registered leg types (their derived closed-form functions,
:mod:`workbench.robots.closed_form`), into the cache folder under a name keyed by the sha256 of
all the sources involved, and imports that copy. numba's on-disk cache (``cache=True``) is keyed
by the file a function is defined in, so each set and version of leg types gets its own compiled
code, and a new leg type (a plug-in) is fast without a line of kernel code. The dispatch defines
the table layout (the column constants below) and, per operation, one function that picks the
leg type by the table's kind column and calls the generic function here with that type's
functions as arguments (numba specialises and inlines them):

* ``leg_point(kind, x, y, z, T, i, want_lim)`` -> :func:`_leg_point`;
* ``leg_theta(kind, x, y, z, T, i, th, n, off)`` -> :func:`_leg_theta`;
* ``leg_chunk(kind, X, k, T, i, W, L)`` -> :func:`_chunk_leg`.

Table of a robot (one row per leg; :func:`workbench.kernels._build_table`): the kind, the leg
frame ``E`` row-major, ``c - o``, the stroke, the number of coordinates, the actuated index, per
coordinate its limits (``-inf, inf`` for the actuator and padding), per passive coordinate the
thresholds of its monotone argument (``-inf, inf``: never binds; NaN: decided exactly), the
closed form's constants ``K``, the home pose's sign of det A (row 0) and the actuator's lever
(``Leg.lever``: 1 for a prismatic actuator). The singular values, the condition number and the
per-actuator transmission are those of the dimensionless J_h^-1, each row times its lever
(``ParallelRobot.dimensionless``); q and J_h^-1 themselves stay in SI.

Each kernel does, per platform position and in one pass, the arithmetic of the numpy path (the
same generated code), in float64 and without fast-math, so the results agree with it to rounding
(tests/test_kernels.py checks 1e-12, unreachable poses and singular points included).
"""

import math

import numpy as np
from numba import njit, prange
from numba.np.unsafe.ndarray import to_fixed_tuple

_JIT = dict(cache=True, fastmath=False, error_model="numpy", nogil=True)
_INLINE = dict(inline="always", fastmath=False, error_model="numpy", nogil=True)
_TWO_PI = 2 * np.pi
_EPS = float(np.finfo(np.float64).eps)

# --- the table layout and the dispatch: defined by the generated text after this file ---------
KIND, E0, D0, ST, NC, ACT, LIM, THR, KO, HOME, LV, NT = range(12)
NCMAX = NPMAX = NKMAX = 0
#: lengths of the tuples of a leg's constants and thresholds in the chunked loops (at least 1)
NKT = NTH = 1


def leg_point(kind, x, y, z, T, i, want_lim):    # replaced by the generated dispatch
    raise NotImplementedError


def leg_theta(kind, x, y, z, T, i, th, n, off):  # replaced by the generated dispatch
    raise NotImplementedError


def leg_chunk(kind, X, k, T, i, W, L):           # replaced by the generated dispatch
    raise NotImplementedError


#: tolerance of the threshold tests: within it the closed form itself decides
BAND = 1e-12


# --- one leg, generic over its type's functions ------------------------------------------------
@njit(**_INLINE)
def _frame(T, i):
    """Leg ``i``'s frame ``E`` (row major) and ``c - o``, as a tuple of 12 numbers (a loop over
    points holds them in registers)."""
    return (T[i, E0], T[i, E0 + 1], T[i, E0 + 2], T[i, E0 + 3], T[i, E0 + 4], T[i, E0 + 5],
            T[i, E0 + 6], T[i, E0 + 7], T[i, E0 + 8], T[i, D0], T[i, D0 + 1], T[i, D0 + 2])


@njit(**_INLINE)
def _local(x, y, z, F):
    """Leg-frame components (e, f, g) of ``C - o = P + c - o`` (``Leg.local``); ``F`` the leg's
    :func:`_frame`."""
    xc = x + F[9]
    yc = y + F[10]
    zc = z + F[11]
    return (xc * F[0] + yc * F[3] + zc * F[6],
            xc * F[1] + yc * F[4] + zc * F[7],
            xc * F[2] + yc * F[5] + zc * F[8])


@njit(**_INLINE)
def _world(F, l0, l1, l2):
    """The row ``E (l0, l1, l2)`` of J_h^-1 in world axes (``Leg.ik_row``)."""
    return (F[0] * l0 + F[1] * l1 + F[2] * l2,
            F[3] * l0 + F[4] * l1 + F[5] * l2,
            F[6] * l0 + F[7] * l1 + F[8] * l2)


@njit(**_INLINE)
def _thresholds(ts, TH):
    """The monotone arguments against their thresholds ``TH`` (lo, hi per argument: the leg's
    row from :data:`THR`, or a tuple of it): (no limit certainly broken, every test certain). A
    test within BAND of its threshold (or against a NaN threshold) is uncertain."""
    fails = False
    sure = True
    for m in range(len(ts)):
        t = ts[m]
        tol = BAND * (1.0 + abs(t))
        d1 = t - TH[2 * m]
        d2 = TH[2 * m + 1] - t
        s1 = abs(d1) > tol
        s2 = abs(d2) > tol
        fails = fails | (s1 & (d1 <= 0.0)) | (s2 & (d2 <= 0.0))
        sure = sure & s1 & s2
    return ~fails, sure


@njit(**_INLINE)
def _exact(theta_fn, pe, pf, pg, T, i):
    """Every coordinate of the closed form within its limits (the numpy path's test)."""
    ok, th = theta_fn(pe, pf, pg, T[i], KO)
    good = ok
    for m in range(len(th)):
        v = th[m]
        good = good & (v >= T[i, LIM + 2 * m]) & (v <= T[i, LIM + 2 * m + 1])
    return good


@njit(**_INLINE)
def _leg_point(row_fn, theta_fn, x, y, z, T, i, want_lim):
    """IGM and J_h^-1 row of one leg at one point and, when ``want_lim``, whether its actuator
    and passive joints are within limits: (q, r0, r1, r2, b, ok, lim_ok); ``b = B_ii`` of the
    velocity equation (A row = r b, ``b = 1 / |r|`` as the closed form derives it). The passive
    limits are decided on the monotone arguments
    where clear of their thresholds, by the closed form itself elsewhere, so the mask is the
    numpy path's."""
    F = _frame(T, i)
    pe, pf, pg = _local(x, y, z, F)
    ok, q, l0, l1, l2, b, ts = row_fn(pe, pf, pg, T[i], KO)
    r0, r1, r2 = _world(F, l0, l1, l2)
    lim_ok = False
    if want_lim and ok and q >= T[i, ST] and q <= T[i, ST + 1]:
        passed, sure = _thresholds(ts, T[i, THR:])
        lim_ok = passed
        if passed and not sure:
            lim_ok = _exact(theta_fn, pe, pf, pg, T, i)
    return q, r0, r1, r2, b, ok, lim_ok


@njit(**_INLINE)
def _leg_theta(theta_fn, x, y, z, T, i, th, n, off):
    """Leg i's coordinates at point n into ``th[n, off:]`` (NaN where not real, as
    ``Leg.inverse``); returns whether they are real."""
    pe, pf, pg = _local(x, y, z, _frame(T, i))
    ok, tt = theta_fn(pe, pf, pg, T[i], KO)
    for m in range(len(tt)):
        th[n, off + m] = tt[m] if ok else np.nan
    return ok


@njit(**_INLINE)
def _chunk_leg(row_fn, X, k, T, i, W, L):
    """Leg i over the points of a chunk (a loop without branches): its J_h^-1 row into
    ``W[3 i: 3 i + 3]``, B_ii into ``W[9 + i]``, q into ``W[15 + i]`` and into ``L[4 i: 4 i + 4]``:
    IGM real twice (the layout of the point path), limits met where certain, uncertain
    (1.0 / 0.0). The leg's numbers are read into tuples before the loop (the arithmetic of
    :func:`_leg_point`): loads from ``T`` inside it, which the compiler cannot tell apart from
    the stores into ``W`` and ``L``, kept it from running on several points at once (6x
    slower)."""
    F = _frame(T, i)
    slo, shi = T[i, ST], T[i, ST + 1]
    K = to_fixed_tuple(T[i, KO:KO + NKT], NKT)
    TH = to_fixed_tuple(T[i, THR:THR + NTH], NTH)
    for j in range(k):
        pe, pf, pg = _local(X[0, j], X[1, j], X[2, j], F)
        ok, q, l0, l1, l2, b, ts = row_fn(pe, pf, pg, K, 0)
        W[3 * i, j], W[3 * i + 1, j], W[3 * i + 2, j] = _world(F, l0, l1, l2)
        W[9 + i, j] = b
        W[15 + i, j] = q
        cand = ok & (q >= slo) & (q <= shi)
        passed, sure = _thresholds(ts, TH)
        L[4 * i, j] = 1.0 if ok else 0.0
        L[4 * i + 1, j] = 1.0 if ok else 0.0
        L[4 * i + 2, j] = 1.0 if (cand & passed) else 0.0
        L[4 * i + 3, j] = 1.0 if (cand & passed & ~sure) else 0.0


# --- the three legs -----------------------------------------------------------------------------
@njit(**_JIT)
def _robot(x, y, z, T, want_lim):
    """The three legs at one point: q, J_h^-1 (row major), B diagonal, masks.

    ``ok_row`` and ``igm``: every leg's inverse real (solve_ik's ``ok``, the IGM of
    ``within_limits``: one condition); ``lim_ok``: strokes and passive joints within limits
    (False where not ``igm``).
    """
    q0, a00, a01, a02, b0, i0, m0 = leg_point(int(T[0, KIND]), x, y, z, T, 0, want_lim)
    q1, a10, a11, a12, b1, i1, m1 = leg_point(int(T[1, KIND]), x, y, z, T, 1, want_lim)
    q2, a20, a21, a22, b2, i2, m2 = leg_point(int(T[2, KIND]), x, y, z, T, 2, want_lim)
    m = m0 and m1 and m2
    if want_lim and m and T[0, HOME] != 0.0:
        # the home assembly mode: det A = det(diag(b) J_h^-1) of the home pose's sign
        dA = _det3(a00 * b0, a01 * b0, a02 * b0, a10 * b1, a11 * b1, a12 * b1,
                   a20 * b2, a21 * b2, a22 * b2)
        m = dA * T[0, HOME] > 0.0
    igm = i0 and i1 and i2
    return (q0, q1, q2, a00, a01, a02, a10, a11, a12, a20, a21, a22, b0, b1, b2,
            igm, igm, m, i0, i1, i2)


# --- singular values and small helpers ---------------------------------------------------
@njit(inline="always", **_JIT)
def _sv3_head(a, b, c, d, e, f, g, h, i):
    """The invariants of :func:`_sv3` before its one trigonometric step: (q, p, r, e2, det) of
    the Gram matrix ``M^T M`` (``r`` clipped to [-1, 1]), as :func:`workbench.linalg3.
    singular_values3` computes them. Branch-free after if-conversion, so that a loop of it over
    a chunk of points vectorises."""
    s00 = a * a + d * d + g * g
    s11 = b * b + e * e + h * h
    s22 = c * c + f * f + i * i
    s01 = a * b + d * e + g * h
    s02 = a * c + d * f + g * i
    s12 = b * c + e * f + h * i
    c00 = e * i - f * h
    c01 = f * g - d * i
    c02 = d * h - e * g
    c10 = c * h - b * i
    c11 = a * i - c * g
    c12 = b * g - a * h
    c20 = b * f - c * e
    c21 = c * d - a * f
    c22 = a * e - b * d
    det = a * c00 + b * c01 + c * c02
    e2 = (c00 * c00 + c01 * c01 + c02 * c02 + c10 * c10 + c11 * c11 + c12 * c12
          + c20 * c20 + c21 * c21 + c22 * c22)
    # _sym_invariants
    q = (s00 + s11 + s22) * (1.0 / 3.0)
    b00 = s00 - q
    b11 = s11 - q
    b22 = s22 - q
    p2 = b00 * b00 + b11 * b11 + b22 * b22 + 2.0 * (s01 * s01 + s02 * s02 + s12 * s12)
    p = math.sqrt(p2 * (1.0 / 6.0))
    detB = (b00 * (b11 * b22 - s12 * s12) - s01 * (s01 * b22 - s12 * s02)
            + s02 * (s01 * s12 - b11 * s02))
    if p > 0.0:
        r = detB / (p * p * p) * 0.5
    else:
        r = 0.0
    if r < -1.0:
        r = -1.0
    elif r > 1.0:
        r = 1.0
    return q, p, r, e2, det


@njit(**_JIT)
def _sv3_third(r):
    """``cos(acos(r) / 3)``: the trigonometric step of :func:`_sv3` (a libm call per point)."""
    return math.cos(math.acos(r) * (1.0 / 3.0))


@njit(inline="always", **_JIT)
def _sv3_tail(q, p, ct, e2, det):
    """The singular values from the invariants and ``ct = _sv3_third(r)``: (s1, s2, s3, det)."""
    l1 = q + 2.0 * p * ct
    if l1 < 0.0:
        l1 = 0.0
    inv_l1 = 1.0 / l1 if l1 > 0.0 else 0.0
    prod23 = (det * det) * inv_l1
    sum23 = (e2 - prod23) * inv_l1
    if sum23 < 0.0:
        sum23 = 0.0
    dd = sum23 * sum23 - 4.0 * prod23
    if dd < 0.0:
        dd = 0.0
    disc = math.sqrt(dd)
    l2 = 0.5 * (sum23 + disc)
    if l2 > l1:
        l2 = l1
    s1 = math.sqrt(l1)
    s2 = math.sqrt(l2)
    s12_ = s1 * s2
    s3 = abs(det) / s12_ if s12_ > 0.0 else 0.0
    if s3 > s2:
        s3 = s2
    return s1, s2, s3, det


@njit(**_JIT)
def _sv3(a, b, c, d, e, f, g, h, i):
    """Singular values and determinant, exactly :func:`workbench.linalg3.singular_values3`."""
    q, p, r, e2, det = _sv3_head(a, b, c, d, e, f, g, h, i)
    return _sv3_tail(q, p, _sv3_third(r), e2, det)


@njit(inline="always", **_JIT)
def _det3(a, b, c, d, e, f, g, h, i):
    return a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)


@njit(**_JIT)
def _sign(x):
    if x > 0.0:
        return 1.0
    if x < 0.0:
        return -1.0
    if x == 0.0:
        return 0.0
    return np.nan


# --- point kernels ------------------------------------------------------------------------------
@njit(**_JIT)
def _k_solve(P, T, q, J, ok_row, reach):
    """solve_ik (q, J_h^-1, ok) and the public reachability (ok & within_limits)."""
    for n in prange(P.shape[0]):
        r = _robot(P[n, 0], P[n, 1], P[n, 2], T, True)
        q[n, 0] = r[0]
        q[n, 1] = r[1]
        q[n, 2] = r[2]
        J[n, 0, 0], J[n, 0, 1], J[n, 0, 2] = r[3], r[4], r[5]
        J[n, 1, 0], J[n, 1, 1], J[n, 1, 2] = r[6], r[7], r[8]
        J[n, 2, 0], J[n, 2, 1], J[n, 2, 2] = r[9], r[10], r[11]
        ok_row[n] = r[15]
        reach[n] = r[15] and r[16] and r[17]


# --- the forward geometric model -------------------------------------------------------------
@njit(inline="always", **_JIT)
def _max3(a, b, c):
    """``numpy.max`` of three values: NaN if any is NaN."""
    if a != a or b != b or c != c:
        return np.nan
    m = a if a > b else b
    return m if m > c else c


@njit(**_JIT)
def _fk_closed(n, PL, SP, sdir, P):
    """:meth:`ParallelRobot._forward` at pose ``n``: the platform point into ``P[n]`` (0 where
    there is none) from the legs' constraints at that pose, planes ``PL[k, n] = (normal,
    offset)`` and spheres ``SP[k, n] = (centre, radius)``; returns whether it exists. The same
    arithmetic as the numpy path (to rounding: its dot products and 3 x 3 solve may sum in
    another order)."""
    if SP.shape[0] == 0:                       # three planes: one linear solve
        a, b, c = PL[0, n, 0], PL[0, n, 1], PL[0, n, 2]
        d, e, f = PL[1, n, 0], PL[1, n, 1], PL[1, n, 2]
        g, h, i = PL[2, n, 0], PL[2, n, 1], PL[2, n, 2]
        r0, r1, r2 = PL[0, n, 3], PL[1, n, 3], PL[2, n, 3]
        det = _det3(a, b, c, d, e, f, g, h, i)
        if not abs(det) > 1e-12:
            P[n, 0], P[n, 1], P[n, 2] = 0.0, 0.0, 0.0
            return False
        P[n, 0] = ((e * i - f * h) * r0 + (c * h - b * i) * r1 + (b * f - c * e) * r2) / det
        P[n, 1] = ((f * g - d * i) * r0 + (a * i - c * g) * r1 + (c * d - a * f) * r2) / det
        P[n, 2] = ((d * h - e * g) * r0 + (b * g - a * h) * r1 + (a * e - b * d) * r2) / det
        return True
    m0, m1, m2, rr = SP[0, n, 0], SP[0, n, 1], SP[0, n, 2], SP[0, n, 3]
    mm1 = m0 * m0 + m1 * m1 + m2 * m2
    # the two linear equations u . P = bu, w . P = bw: the planes, then each other sphere
    # minus the first (three legs: two equations)
    u0 = u1 = u2 = w0 = w1 = w2 = bu = bw = 0.0
    row = 0
    for k in range(PL.shape[0] + SP.shape[0] - 1):
        if k < PL.shape[0]:
            a0, a1, a2, rhs = PL[k, n, 0], PL[k, n, 1], PL[k, n, 2], PL[k, n, 3]
        else:
            s = k - PL.shape[0] + 1
            c0, c1, c2, rk = SP[s, n, 0], SP[s, n, 1], SP[s, n, 2], SP[s, n, 3]
            a0, a1, a2 = 2.0 * (c0 - m0), 2.0 * (c1 - m1), 2.0 * (c2 - m2)
            rhs = rr * rr - rk * rk + (c0 * c0 + c1 * c1 + c2 * c2) - mm1
        if row == 0:
            u0, u1, u2, bu = a0, a1, a2, rhs
        else:
            w0, w1, w2, bw = a0, a1, a2, rhs
        row += 1
    n0 = u1 * w2 - u2 * w1
    n1 = u2 * w0 - u0 * w2
    n2 = u0 * w1 - u1 * w0
    nn = n0 * n0 + n1 * n1 + n2 * n2
    ok = nn > 1e-24
    if ok:
        a00 = u0 * u0 + u1 * u1 + u2 * u2
        a01 = u0 * w0 + u1 * w1 + u2 * w2
        a11 = w0 * w0 + w1 * w1 + w2 * w2
    else:
        a00, a01, a11 = 1.0, 0.0, 1.0
    det2 = a00 * a11 - a01 * a01
    y0 = (a11 * bu - a01 * bw) / det2
    y1 = (a00 * bw - a01 * bu) / det2
    p0 = u0 * y0 + w0 * y1
    p1 = u1 * y0 + w1 * y1
    p2 = u2 * y0 + w2 * y1
    t_mid = -(n0 * (p0 - m0) + n1 * (p1 - m1) + n2 * (p2 - m2)) / nn
    q0 = p0 + t_mid * n0
    q1 = p1 + t_mid * n1
    q2 = p2 + t_mid * n2
    e0, e1, e2 = q0 - m0, q1 - m1, q2 - m2
    h2 = (rr * rr - (e0 * e0 + e1 * e1 + e2 * e2)) / nn
    ok = ok and h2 >= 0.0
    hh = math.sqrt(h2) if ok else 0.0
    side = n0 * sdir[0] + n1 * sdir[1] + n2 * sdir[2]
    sh = (-1.0 if side > 0.0 else 1.0) * hh
    x, y, z = q0 + sh * n0, q1 + sh * n1, q2 + sh * n2
    ok = ok and math.isfinite(x) and math.isfinite(y) and math.isfinite(z)
    if ok:
        P[n, 0], P[n, 1], P[n, 2] = x, y, z
    else:
        P[n, 0], P[n, 1], P[n, 2] = 0.0, 0.0, 0.0
    return ok


@njit(**_JIT)
def _newton_polish(n, q, P, T, qc0, qc1, qc2, J, ok, okc, tiny):
    """The Newton steps of :meth:`ParallelRobot._forward_polished` at pose ``n`` (at most two,
    while the IGM residual is above ``tiny``, rounding): ``P[n]`` moves; returns whether it is
    kept."""
    for _ in range(2):
        good = ok and okc
        a, b, c = (J[0], J[1], J[2]) if good else (1.0, 0.0, 0.0)
        d, e, f = (J[3], J[4], J[5]) if good else (0.0, 1.0, 0.0)
        g, h, i = (J[6], J[7], J[8]) if good else (0.0, 0.0, 1.0)
        dq0 = q[n, 0] - qc0 if good else 0.0
        dq1 = q[n, 1] - qc1 if good else 0.0
        dq2 = q[n, 2] - qc2 if good else 0.0
        # the step by the adjugate formula (workbench.robots.base._newton_step)
        c00, c01, c02 = e * i - f * h, c * h - b * i, b * f - c * e
        c10, c11, c12 = f * g - d * i, a * i - c * g, c * d - a * f
        c20, c21, c22 = d * h - e * g, b * g - a * h, a * e - b * d
        det = a * c00 + b * c10 + c * c20
        s0 = (c00 * dq0 + c01 * dq1 + c02 * dq2) / det
        s1 = (c10 * dq0 + c11 * dq1 + c12 * dq2) / det
        s2 = (c20 * dq0 + c21 * dq1 + c22 * dq2) / det
        P[n, 0] += s0 if (good and math.isfinite(s0)) else 0.0
        P[n, 1] += s1 if (good and math.isfinite(s1)) else 0.0
        P[n, 2] += s2 if (good and math.isfinite(s2)) else 0.0
        r = _robot(P[n, 0], P[n, 1], P[n, 2], T, False)
        qc0, qc1, qc2 = r[0], r[1], r[2]
        J[0], J[1], J[2], J[3], J[4] = r[3], r[4], r[5], r[6], r[7]
        J[5], J[6], J[7], J[8] = r[8], r[9], r[10], r[11]
        okc = r[15]
        res = _max3(abs(qc0 - q[n, 0]), abs(qc1 - q[n, 1]), abs(qc2 - q[n, 2]))
        ok = ok and okc and res < 1e-9
        if not (ok and not res <= tiny):
            break
    return ok


@njit(**_JIT)
def _forward_chunk(c, q, PL, SP, sdir, T, P, okP, W, X, L, J):
    """Chunk ``c`` of :func:`_k_forward` (scratch: :func:`_scratch` and J, 9 values)."""
    N = q.shape[0]
    CH = MEASURE_CHUNK
    eps8 = 8.0 * _EPS                  # 8 ulp of 1: a residual within rounding
    lo = c * CH
    k = min(N, lo + CH) - lo
    for j in range(k):
        okP[lo + j] = _fk_closed(lo + j, PL, SP, sdir, P)
    _legs_chunk(P, lo, k, T, W, X, L)
    for j in range(k):
        n = lo + j
        okc = W[13, j] != 0.0
        qc0, qc1, qc2 = W[15, j], W[16, j], W[17, j]
        tiny = eps8 * _max3(1.0 + abs(q[n, 0]), 1.0 + abs(q[n, 1]), 1.0 + abs(q[n, 2]))
        res = _max3(abs(qc0 - q[n, 0]), abs(qc1 - q[n, 1]), abs(qc2 - q[n, 2]))
        done = res <= tiny
        ok = okP[n] and (okc or not done)
        if ok and not done:
            for m in range(9):
                J[m] = W[m, j]
            ok = _newton_polish(n, q, P, T, qc0, qc1, qc2, J, ok, okc, tiny)
        okP[n] = ok
        if not ok:
            P[n, 0], P[n, 1], P[n, 2] = np.nan, np.nan, np.nan


@njit(**_JIT)
def _k_forward(q, PL, SP, sdir, T, P, okP):
    """:meth:`ParallelRobot._forward_polished` over every pose, in this thread: the closed form
    (:func:`_fk_closed`), the IGM at it a leg at a time over chunks (:func:`_legs_chunk`: the
    formulas of :func:`_robot`), a pose within rounding of its q done, the others
    polished (:func:`_newton_polish`); ``P`` is NaN where no pose is kept."""
    W, X, L = _scratch()
    J = np.empty(9)
    for c in range((q.shape[0] + MEASURE_CHUNK - 1) // MEASURE_CHUNK):
        _forward_chunk(c, q, PL, SP, sdir, T, P, okP, W, X, L, J)


@njit(parallel=True, **_JIT)
def _k_forward_par(q, PL, SP, sdir, T, P, okP):
    """:func:`_k_forward` on every core (:data:`BLOCK` chunks a task)."""
    nch = (q.shape[0] + MEASURE_CHUNK - 1) // MEASURE_CHUNK
    for b in prange((nch + BLOCK - 1) // BLOCK):
        W, X, L = _scratch()
        J = np.empty(9)
        for c in range(b * BLOCK, min(nch, (b + 1) * BLOCK)):
            _forward_chunk(c, q, PL, SP, sdir, T, P, okP, W, X, L, J)


@njit(**_JIT)
def _theta_row(n, P, T, th, ok):
    """Leg coordinates of every leg at point ``n``: each leg's ``inverse`` (NaN where it is not
    real, as there), and whether all are real."""
    x, y, z = P[n, 0], P[n, 1], P[n, 2]
    good = True
    off = 0
    for i in range(3):
        good = leg_theta(int(T[i, KIND]), x, y, z, T, i, th, n, off) and good
        off += int(T[i, NC])
    ok[n] = good


@njit(**_JIT)
def _k_theta(P, T, th, ok):
    for n in range(P.shape[0]):
        _theta_row(n, P, T, th, ok)


@njit(parallel=True, **_JIT)
def _k_theta_par(P, T, th, ok):
    for n in prange(P.shape[0]):
        _theta_row(n, P, T, th, ok)


@njit(**_JIT)
def _reach_point(x, y, z, T, thr, psi0, psi1, mode):
    """evaluate_reachable at one point: (reach, psi_ok). mode bit 1: min 1/kappa; bit 2: psi."""
    r = _robot(x, y, z, T, True)
    ok = r[15] and r[16] and r[17]
    if mode == 0:
        return ok, False
    if ok:
        l0, l1, l2 = T[0, LV], T[1, LV], T[2, LV]
        s1, s2, s3, dj = _sv3(r[3] * l0, r[4] * l0, r[5] * l0, r[6] * l1, r[7] * l1, r[8] * l1,
                              r[9] * l2, r[10] * l2, r[11] * l2)
    else:
        s1, s2, s3, dj = 1.0, 1.0, 1.0, 1.0       # singular values of the identity
    if mode & 1:
        ok = ok and (s3 >= thr * s1)
    good = (s1 * psi0 <= 1.0) and (s3 * psi1 >= 1.0)
    return ok, ok and good


@njit(**_JIT)
def _k_reach(P, T, thr, psi0, psi1, mode, reach, psi_ok):
    for n in range(P.shape[0]):
        a, b = _reach_point(P[n, 0], P[n, 1], P[n, 2], T, thr, psi0, psi1, mode)
        reach[n] = a
        psi_ok[n] = b


@njit(parallel=True, **_JIT)
def _k_reach_par(P, T, thr, psi0, psi1, mode, reach, psi_ok):
    for n in prange(P.shape[0]):
        a, b = _reach_point(P[n, 0], P[n, 1], P[n, 2], T, thr, psi0, psi1, mode)
        reach[n] = a
        psi_ok[n] = b


@njit(parallel=True, **_JIT)
def _k_reach_grid(ax, ay, az, T, thr, psi0, psi1, mode, reach, psi_ok):
    nx, ny, nz = len(ax), len(ay), len(az)
    for m in prange(nx * ny):
        i = m // ny
        j = m % ny
        for k in range(nz):
            a, b = _reach_point(ax[i], ay[j], az[k], T, thr, psi0, psi1, mode)
            reach[i, j, k] = a
            psi_ok[i, j, k] = b


@njit(**_JIT)
def _legs_chunk(P, lo, k, T, W, X, L):
    """The legs of :func:`_robot` at the points ``lo .. lo + k`` of ``P``, a leg at a time over
    the chunk (loops without branches), into W (:data:`CHUNK_ROWS` rows by point: 0-8 J_h^-1 row
    major, the identity where the IGM is not real; 9-11: B_ii; 12: reachable, 13: IGM real, 14:
    every ``ik_row`` real; 15-17: q; 18-20: each leg's IGM real).

    Where a limit test is within its band of a threshold (or its threshold is NaN: decided
    exactly), the point is marked and computed again by the point-by-point :func:`_robot`, so
    every value and mask is that of :func:`_robot` to the bit. ``X`` (3, chunk) and ``L``
    (12, chunk) are scratch arrays (:func:`_scratch`), allocated once by the caller.
    """
    for j in range(k):
        X[0, j] = P[lo + j, 0]
        X[1, j] = P[lo + j, 1]
        X[2, j] = P[lo + j, 2]
    # per leg: ik_row real, inverse real, limits met where certain, uncertain (1.0 / 0.0); the
    # tests combine with & | ~, which numba types as logical on booleans (as numpy's bool_)
    for i in range(3):
        leg_chunk(int(T[i, KIND]), X, k, T, i, W, L)
    home = T[0, HOME]
    for j in range(k):
        i0, i1, i2 = L[1, j] != 0.0, L[5, j] != 0.0, L[9, j] != 0.0
        igm = i0 & i1 & i2
        okr = (L[0, j] != 0.0) & (L[4, j] != 0.0) & (L[8, j] != 0.0)
        m = (L[2, j] != 0.0) & (L[6, j] != 0.0) & (L[10, j] != 0.0)
        if home != 0.0:
            b0, b1, b2 = W[9, j], W[10, j], W[11, j]
            dA = _det3(W[0, j] * b0, W[1, j] * b0, W[2, j] * b0, W[3, j] * b1, W[4, j] * b1,
                       W[5, j] * b1, W[6, j] * b2, W[7, j] * b2, W[8, j] * b2)
            m = m & (dA * home > 0.0)
        # the identity where the IGM is not real, by selects (a loop without branches)
        for a in range(9):
            W[a, j] = W[a, j] if igm else (1.0 if a % 4 == 0 else 0.0)
        W[12, j] = 1.0 if (igm & okr & m) else 0.0
        W[13, j] = 1.0 if igm else 0.0
        W[14, j] = 1.0 if (igm & okr) else 0.0
        W[18, j] = 1.0 if i0 else 0.0
        W[19, j] = 1.0 if i1 else 0.0
        W[20, j] = 1.0 if i2 else 0.0
    for j in range(k):
        if L[3, j] != 0.0 or L[7, j] != 0.0 or L[11, j] != 0.0:
            n = lo + j
            r = _robot(P[n, 0], P[n, 1], P[n, 2], T, True)
            igm = r[15]
            if igm:
                W[0, j], W[1, j], W[2, j] = r[3], r[4], r[5]
                W[3, j], W[4, j], W[5, j] = r[6], r[7], r[8]
                W[6, j], W[7, j], W[8, j] = r[9], r[10], r[11]
            W[9, j], W[10, j], W[11, j] = r[12], r[13], r[14]
            W[12, j] = 1.0 if (igm and r[16] and r[17]) else 0.0
            W[15, j], W[16, j], W[17, j] = r[0], r[1], r[2]


#: rows of the scratch array of :func:`_legs_chunk`
CHUNK_ROWS = 21
#: points per chunk of the chunked kernels (:func:`_k_measures`, :func:`_k_masked_chunks`)
MEASURE_CHUNK = 128
#: chunks per task of the parallel chunked kernels (their scratch is allocated once per task)
BLOCK = 32


@njit(**_JIT)
def _scratch():
    """The scratch arrays of :func:`_legs_chunk` for one chunk: W, X, L."""
    CH = MEASURE_CHUNK
    return np.empty((CHUNK_ROWS, CH)), np.empty((3, CH)), np.empty((12, CH))


@njit(**_JIT)
def _masked_chunk(P, lo, k, T, want_j, data, mask, W, X, L):
    """The rows ``lo .. lo + k`` of the masked-array payloads of the public API, from
    :func:`_legs_chunk`: q where reachable (``want_j`` False: IGM real, strokes and passive
    joints within limits, the home assembly mode) or J_h^-1 where the IGM is real (``want_j``
    True); zeros and True in the mask elsewhere. The formulas per point are those of
    :func:`_robot` (tests/test_kernels.py: the same masks, values within 4 ulp)."""
    _legs_chunk(P, lo, k, T, W, X, L)
    if want_j:
        for j in range(k):
            n = lo + j
            good = W[13, j] != 0.0
            for a in range(3):
                for b in range(3):
                    data[n, a, b] = W[3 * a + b, j] if good else 0.0
                    mask[n, a, b] = not good
    else:
        for j in range(k):
            n = lo + j
            good = W[12, j] != 0.0
            for a in range(3):
                data[n, a, 0] = W[15 + a, j] if good else 0.0
                mask[n, a, 0] = not good


@njit(**_JIT)
def _k_masked_chunks(P, T, want_j, data, mask):
    """:func:`_masked_chunk` over every point, in this thread."""
    N = P.shape[0]
    CH = MEASURE_CHUNK
    W, X, L = _scratch()
    for c in range((N + CH - 1) // CH):
        lo = c * CH
        _masked_chunk(P, lo, min(N, lo + CH) - lo, T, want_j, data, mask, W, X, L)


@njit(parallel=True, **_JIT)
def _k_masked_chunks_par(P, T, want_j, data, mask):
    """:func:`_masked_chunk` over every point, on every core (:data:`BLOCK` chunks a task)."""
    N = P.shape[0]
    CH = MEASURE_CHUNK
    nch = (N + CH - 1) // CH
    for b in prange((nch + BLOCK - 1) // BLOCK):
        W, X, L = _scratch()
        for c in range(b * BLOCK, min(nch, (b + 1) * BLOCK)):
            lo = c * CH
            _masked_chunk(P, lo, min(N, lo + CH) - lo, T, want_j, data, mask, W, X, L)



@njit(parallel=True, **_JIT)
def _k_measures(P, T, psi0, psi1, fl, tr, bo):
    """point_measures: fl (7, N) = inverse_condition, inverse_condition_igm, psi_min, psi_max,
    manipulability, detA, detB; tr (N, 3) transmission; bo (6, N) = reachable, igm, psi_ok,
    leg_ok a, b, c.

    In chunks of :data:`MEASURE_CHUNK` points, in passes: the legs, a leg at a time
    (:func:`_legs_chunk`), the singular values' invariants (a loop that vectorises), their one
    libm step, and the rest. The operations are those of the point-by-point formulas, in the
    same order, so the numbers are the same to the bit; the passes only let the compiler and
    the processor work on several points at once (1.7x the point-by-point loop here).
    """
    N = P.shape[0]
    nan = np.nan
    CH = MEASURE_CHUNK
    for c in prange((N + CH - 1) // CH):
        lo = c * CH
        k = min(N, lo + CH) - lo
        W, X, L = _scratch()         # J_h^-1 (the identity where no IGM), B_ii, masks, q
        F = np.empty((6, CH))        # q, p, r, e2, det, cos(acos(r) / 3)
        _legs_chunk(P, lo, k, T, W, X, L)
        l0, l1, l2 = T[0, LV], T[1, LV], T[2, LV]      # the dimensionless J_h^-1's rows
        for j in range(k):
            igm = W[13, j] != 0.0                      # the identity where no IGM: unscaled
            v0 = l0 if igm else 1.0
            v1 = l1 if igm else 1.0
            v2 = l2 if igm else 1.0
            F[0, j], F[1, j], F[2, j], F[3, j], F[4, j] = _sv3_head(
                W[0, j] * v0, W[1, j] * v0, W[2, j] * v0, W[3, j] * v1, W[4, j] * v1,
                W[5, j] * v1, W[6, j] * v2, W[7, j] * v2, W[8, j] * v2)
        for j in range(k):
            F[5, j] = _sv3_third(F[2, j])
        for j in range(k):
            n = lo + j
            s1, s2, s3, dj = _sv3_tail(F[0, j], F[1, j], F[5, j], F[3, j], F[4, j])
            reach = W[12, j] != 0.0
            igm = W[13, j] != 0.0
            ic = s3 / s1
            pmin = 1.0 / s1
            pmax = 1.0 / s3
            man = 1.0 / abs(dj)
            fl[0, n] = ic if reach else nan
            fl[1, n] = ic if igm else nan
            fl[2, n] = pmin if reach else nan
            fl[3, n] = pmax if reach else nan
            fl[4, n] = man if reach else nan
            bo[0, n] = reach
            bo[1, n] = igm
            bo[3, n] = W[18, j] != 0.0
            bo[4, n] = W[19, j] != 0.0
            bo[5, n] = W[20, j] != 0.0
            bo[2, n] = reach and (pmin >= psi0) and (pmax <= psi1)
        for j in range(k):
            n = lo + j
            reach = W[12, j] != 0.0
            m0, m1, m2 = W[0, j], W[1, j], W[2, j]
            m3, m4, m5 = W[3, j], W[4, j], W[5, j]
            m6, m7, m8 = W[6, j], W[7, j], W[8, j]
            tr[n, 0] = l0 * math.sqrt(m0 * m0 + m1 * m1 + m2 * m2) if reach else nan
            tr[n, 1] = l1 * math.sqrt(m3 * m3 + m4 * m4 + m5 * m5) if reach else nan
            tr[n, 2] = l2 * math.sqrt(m6 * m6 + m7 * m7 + m8 * m8) if reach else nan
            b0, b1, b2 = W[9, j], W[10, j], W[11, j]
            if W[14, j] != 0.0:
                fl[5, n] = _det3(m0 * b0, m1 * b0, m2 * b0, m3 * b1, m4 * b1, m5 * b1,
                                 m6 * b2, m7 * b2, m8 * b2)
                fl[6, n] = b0 * (b1 * b2)
            else:
                fl[5, n] = nan
                fl[6, n] = nan


@njit(parallel=True, **_JIT)
def _k_cube(P, T, q, lohi, flags):
    """cube_measures: q (N, 3); lohi (N, 2) = 1 / sigma_max, 1 / sigma_min of J_h^-1 (of the
    identity where the IGM is not real); flags (2, N) = igm, igm and every passive joint within
    its limits. ``T`` is a table with open strokes and no assembly criterion."""
    for n in prange(P.shape[0]):
        r = _robot(P[n, 0], P[n, 1], P[n, 2], T, True)
        igm = r[15]
        q[n, 0], q[n, 1], q[n, 2] = r[0], r[1], r[2]
        if igm:
            l0, l1, l2 = T[0, LV], T[1, LV], T[2, LV]
            s1, s2, s3, dj = _sv3(r[3] * l0, r[4] * l0, r[5] * l0, r[6] * l1, r[7] * l1,
                                  r[8] * l1, r[9] * l2, r[10] * l2, r[11] * l2)
        else:
            s1, s2, s3, dj = 1.0, 1.0, 1.0, 1.0       # singular values of the identity
        lohi[n, 0] = 1.0 / s1
        lohi[n, 1] = 1.0 / s3
        flags[0, n] = igm
        flags[1, n] = igm and r[16] and r[17]


@njit(**_JIT)
def _detA_point(x, y, z, T):
    r = _robot(x, y, z, T, False)
    if r[15] and r[16]:
        b0, b1, b2 = r[12], r[13], r[14]
        return _det3(r[3] * b0, r[4] * b0, r[5] * b0, r[6] * b1, r[7] * b1, r[8] * b1,
                     r[9] * b2, r[10] * b2, r[11] * b2), b0 * (b1 * b2), r
    return np.nan, np.nan, r


@njit(**_JIT)
def _singular_row(n, P, T, dA, dB, leg_ok):
    a, b, r = _detA_point(P[n, 0], P[n, 1], P[n, 2], T)
    dA[n] = a
    dB[n] = b
    leg_ok[n, 0] = r[18]
    leg_ok[n, 1] = r[19]
    leg_ok[n, 2] = r[20]


@njit(**_JIT)
def _k_singular(P, T, dA, dB, leg_ok):
    for n in range(P.shape[0]):
        _singular_row(n, P, T, dA, dB, leg_ok)


@njit(parallel=True, **_JIT)
def _k_singular_par(P, T, dA, dB, leg_ok):
    for n in prange(P.shape[0]):
        _singular_row(n, P, T, dA, dB, leg_ok)


@njit(**_JIT)
def _sing_value(x, y, z, kind, T):
    """find_crossings' test: sign(det A) (kind 0) or leg kind-1's IGM real as 0/1."""
    if kind == 0:
        a, b, r = _detA_point(x, y, z, T)
        return _sign(a)
    i = kind - 1
    g = leg_point(int(T[i, KIND]), x, y, z, T, i, False)
    return 1.0 if g[5] else 0.0


@njit(parallel=True, **_JIT)
def _k_bisect_singular(P0, P1, kind, steps, T, out):
    for n in prange(P0.shape[0]):
        l0, l1, l2 = P0[n, 0], P0[n, 1], P0[n, 2]
        h0, h1, h2 = P1[n, 0], P1[n, 1], P1[n, 2]
        f_lo = _sing_value(l0, l1, l2, kind, T)
        for _ in range(steps):
            m0 = 0.5 * (l0 + h0)
            m1 = 0.5 * (l1 + h1)
            m2 = 0.5 * (l2 + h2)
            if _sing_value(m0, m1, m2, kind, T) == f_lo:
                l0, l1, l2 = m0, m1, m2
            else:
                h0, h1, h2 = m0, m1, m2
        out[n, 0] = 0.5 * (l0 + h0)
        out[n, 1] = 0.5 * (l1 + h1)
        out[n, 2] = 0.5 * (l2 + h2)


@njit(**_JIT)
def _pred(x, y, z, T, thr, psi0, psi1, mode):
    a, b = _reach_point(x, y, z, T, thr, psi0, psi1, mode)
    return b if mode & 2 else a


@njit(parallel=True, **_JIT)
def _k_bisect_line(base, axis, h, target, steps, T, thr, psi0, psi1, mode, t):
    """line_crossings: cut along ``axis`` from ``base`` in (0, h); predicate == target below."""
    for n in prange(base.shape[0]):
        lo = 0.0
        hi = h[n]
        for _ in range(steps):
            mid = 0.5 * (lo + hi)
            x, y, z = base[n, 0], base[n, 1], base[n, 2]
            if axis == 0:
                x = x + mid
            elif axis == 1:
                y = y + mid
            else:
                z = z + mid
            if _pred(x, y, z, T, thr, psi0, psi1, mode) == target[n]:
                lo = mid
            else:
                hi = mid
        t[n] = 0.5 * (lo + hi)


@njit(parallel=True, **_JIT)
def _k_bisect_segments(lo, hi, steps, T, thr, psi0, psi1, mode):
    """Bisection between lo (predicate true) and hi (false), in place."""
    for n in prange(lo.shape[0]):
        l0, l1, l2 = lo[n, 0], lo[n, 1], lo[n, 2]
        h0, h1, h2 = hi[n, 0], hi[n, 1], hi[n, 2]
        for _ in range(steps):
            m0 = 0.5 * (l0 + h0)
            m1 = 0.5 * (l1 + h1)
            m2 = 0.5 * (l2 + h2)
            if _pred(m0, m1, m2, T, thr, psi0, psi1, mode):
                l0, l1, l2 = m0, m1, m2
            else:
                h0, h1, h2 = m0, m1, m2
        lo[n, 0], lo[n, 1], lo[n, 2] = l0, l1, l2
        hi[n, 0], hi[n, 1], hi[n, 2] = h0, h1, h2


@njit(**_JIT)
def _faces_good(c0, c1, c2, a, unit, first, lo_box, hi_box, T, thr, psi0, psi1, mode):
    """Every face sample ``c + a unit_k`` of the cube inside the box and good: (all good, index
    of a failing sample). The sample ``first`` (the last one that failed for this centre) is
    tried first, then the others in order; the answer does not depend on the order."""
    n = unit.shape[0]
    for kk in range(n + 1):
        if kk == 0:
            k = first
        else:
            k = kk - 1
            if k == first:
                continue
        x = c0 + a * unit[k, 0]
        y = c1 + a * unit[k, 1]
        z = c2 + a * unit[k, 2]
        if not (x >= lo_box[0] - 1e-12 and y >= lo_box[1] - 1e-12 and z >= lo_box[2] - 1e-12
                and x <= hi_box[0] + 1e-12 and y <= hi_box[1] + 1e-12
                and z <= hi_box[2] + 1e-12):
            return False, k
        if not _pred(x, y, z, T, thr, psi0, psi1, mode):
            return False, k
    return True, first


@njit(parallel=True, **_JIT)
def _k_verified(C, a_lo, a_hi, steps, unit, lo_box, hi_box, T, thr, psi0, psi1, mode, cap,
                out):
    """Largest verified side in [a_lo, a_hi] per centre, by bisection (workspace.largest_cube).

    A centre whose bracket falls to ``hi <= cap`` stops there with a side ``<= cap`` (its
    bisection could only end below ``cap``): callers that only look for sides above ``cap``
    get the same answer with fewer face checks."""
    for m in prange(C.shape[0]):
        c0, c1, c2 = C[m, 0], C[m, 1], C[m, 2]
        lo = a_lo
        hi = a_hi
        g, first = _faces_good(c0, c1, c2, lo, unit, 0, lo_box, hi_box, T, thr, psi0, psi1,
                               mode)
        if not g:
            lo = 0.0
        for _ in range(steps):
            mid = 0.5 * (lo + hi)
            g, first = _faces_good(c0, c1, c2, mid, unit, first, lo_box, hi_box, T, thr, psi0,
                                   psi1, mode)
            if g:
                lo = mid
            else:
                hi = mid
                if hi <= cap:
                    break
        out[m] = lo
