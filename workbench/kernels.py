"""Fused numba kernels of the hot paths: the IGM with J_h^-1 (eq. 2, 3, 5, 6), the limits, the
closed-form singular values of J_h^-1, det A and det B of the velocity equation, and the
bisections that refine boundaries and singular loci.

Each kernel does, per platform position and in one pass, exactly the arithmetic of the plain
numpy formulas (the leg types' ``ik_row`` and ``inverse``,
:meth:`ParallelRobot.within_limits`, :func:`workbench.linalg3.singular_values3`,
:func:`workbench.linalg3.det3`), in float64 and without fast-math, so the results agree with them
to rounding (tests/test_kernels.py checks 1e-12, unreachable poses and singular points
included). What it saves is memory traffic: no (N, 3, 3) temporaries, no second pass for the
limits, no Python loop over bisection steps.

Robots
------
A robot is described to the kernels by a small table (:func:`robot_table`): per leg the closed
form its declaration names (``Leg.KERNEL``: ``"sphere"``, the parallelogram leg's
``|C - B| = l4``; ``"planar2r"``, a planar 2R arm carried by the slider), its frame ``E = [e, f, g]``, the vector ``c - o`` from its rail origin to its
attachment point (so legs on any rails are covered), its lengths and the limits of its joints.
Every bundled robot is covered. A leg that names no
kernel (``KERNEL = None``), or a robot whose own numpy formulas disagree with the kernels on a seeded sample of
poses (checked once per geometry), gets ``None``: the callers then use the numpy path, so a new
leg type is correct before it is fast.

Compilation and threads
-----------------------
``cache=True`` keeps the compiled code on disk (``__pycache__`` next to this file): the first
calls in a fresh checkout compile (measured: about 45 s of CPU for every kernel, once;
``tests/benchmarks/bench_speed.py`` prints it), later processes load them in about 1 s. The
kernels of the analyses (grids, bisections, the cube's face checks, nearest points) run in
parallel; the public API's inverse kinematics and J_h^-1 run in parallel from
:data:`PARALLEL_MIN` points (a drag's few poses stay in the calling thread). They use
numba's ``workqueue`` threading layer unless ``NUMBA_THREADING_LAYER`` says otherwise: unlike
GNU OpenMP it survives ``fork()`` (process pools of sweeps and figure rendering), and a lock
serialises calls from several Python threads (the workqueue layer is not re-entrant).

Geometry kernels
----------------
Besides the robot kernels, three exact geometric searches replace KD-tree queries that pruned
badly on their inputs: :func:`chebyshev_nearest` (the cube search: centres inside a shell of
samples, all nearly equidistant), :func:`blocks` and :func:`nearest_cascade` (the maps' distance
to the singular loci: a million grid queries, most far from the loci). They return the values
the KD-tree returns (tests/test_kernels.py compares them bit for bit).
"""

from __future__ import annotations

import math
import os
import threading

import numpy as np
import numba
from numba import njit, prange

if "NUMBA_THREADING_LAYER" not in os.environ:
    numba.config.THREADING_LAYER = "workqueue"

__all__ = ["robot_table", "solve_ik", "masked_ik", "masked_inverse_jacobian", "reachability",
           "reachability_grid", "measures", "cube_measures", "singularity", "bisect_singular",
           "bisect_line", "bisect_segments", "verified_sides", "chebyshev_nearest", "blocks", "nearest_cascade",
           "compile_all", "disabled", "enabled"]

_LOCK = threading.RLock()
_JIT = dict(cache=True, fastmath=False, error_model="numpy", nogil=True)

#: the leg kernels (``Leg.KERNEL``) and their code in the table's first column
SPHERE, PLANAR2R = 0.0, 1.0
KERNELS = {"sphere": SPHERE, "planar2r": PLANAR2R}
# columns of the per-leg parameter table
# (DX, DY, DZ: the world vector c - o from the rail origin to the attachment point, so that the
# leg-frame components are (P + c - o) . E, as Leg.local computes them)
L4, DX, L4SQ, L3, DY, DZ, ELBOW, SUMSQ, DIFFSQ, L3SQ, TWOL3L4, NPAR = range(12)
# one row per leg: type, E row-major (9), the parameters, the limits
PO = 10
# columns of the limit table: phi2 lo, hi, phi3 lo, hi, stroke lo, hi, then the monotone
# thresholds tan(phi2 lo), tan(phi2 hi), sin(phi3 lo), sin(phi3 hi) (NaN: always exact)
NLIM = 10
LO = PO + NPAR
#: the sign of det A at the robot's home pose (the assembly mode a pose must share; 0: the
#: robot's assembly criterion is off)
HOME = LO + NLIM
NT = HOME + 1

_TWO_PI = 2 * np.pi
#: distance shells of the candidates in the nearest-point kernel
NSHELL = 16


# --- one leg, one point ----------------------------------------------------------------------
@njit(inline="always", **_JIT)
def _local(x, y, z, T, i):
    """Leg-frame components (e, f, g) of ``C - o = P + c - o`` for leg ``i`` (``Leg.local``)."""
    xc = x + T[i, PO + DX]
    yc = y + T[i, PO + DY]
    zc = z + T[i, PO + DZ]
    return (xc * T[i, 1] + yc * T[i, 4] + zc * T[i, 7],
            xc * T[i, 2] + yc * T[i, 5] + zc * T[i, 8],
            xc * T[i, 3] + yc * T[i, 6] + zc * T[i, 9])


@njit(inline="always", **_JIT)
def _sphere(pe, pf, pg, T, i):
    """A sphere leg's IGM at leg-frame components (e, f, g): (ok, S, q, r0, r1, r2, b), the
    J_h^-1 row r and B_ii = b (``ik_row`` of the PRPaR leg)."""
    rad = T[i, PO + L4SQ] - pf * pf - pg * pg
    ok = rad > 0.0
    S = math.sqrt(abs(rad))
    q = pe + S
    inv = 1.0 / S
    a = -pf * inv
    b = -pg * inv
    r0 = T[i, 1] + a * T[i, 2] + b * T[i, 3]
    r1 = T[i, 4] + a * T[i, 5] + b * T[i, 6]
    r2 = T[i, 7] + a * T[i, 8] + b * T[i, 9]
    return ok, S, q, r0, r1, r2, S / T[i, PO + L4]


@njit(**_JIT)
def _leg(x, y, z, T, i, want_lim):
    """IGM and J_h^-1 row of one leg (``ik_row``), its IGM mask (``inverse``) and, when
    ``want_lim``, whether its actuator and passive joints are within limits.

    Returns (q, r0, r1, r2, b, ok_row, ok_inv, lim_ok); ``b`` is B_ii of the velocity equation
    (A row = r b). The passive-joint limits are decided without the inverse trigonometric
    functions where the pose is clearly inside or outside (``asin`` and ``atan2`` are monotone),
    and with them within 1e-12 of a limit, so the mask is the numpy one exactly.
    """
    pe, pf, pg = _local(x, y, z, T, i)
    if T[i, 0] == SPHERE:
        ok, S, q, r0, r1, r2, bb = _sphere(pe, pf, pg, T, i)
        lim_ok = False
        if want_lim and ok and q >= T[i, LO + 4] and q <= T[i, LO + 5]:
            # phi3 = asin(clip(-pf / l4)), phi2 = atan2(pg, S) (S > 0 here)
            t = -pf / T[i, PO + L4]
            if t < -1.0:
                t = -1.0
            elif t > 1.0:
                t = 1.0
            d = t - T[i, LO + 8]
            if abs(d) > 1e-12:
                lim_ok = d > 0.0
            else:
                lim_ok = math.asin(t) >= T[i, LO + 2]
            if lim_ok:
                d = T[i, LO + 9] - t
                if abs(d) > 1e-12:
                    lim_ok = d > 0.0
                else:
                    lim_ok = math.asin(t) <= T[i, LO + 3]
            if lim_ok:
                d = pg - S * T[i, LO + 6]
                if abs(d) > 1e-12 * (abs(pg) + S * abs(T[i, LO + 6])):
                    lim_ok = d > 0.0
                else:
                    lim_ok = math.atan2(pg, S) >= T[i, LO + 0]
            if lim_ok:
                d = S * T[i, LO + 7] - pg
                if abs(d) > 1e-12 * (abs(pg) + S * abs(T[i, LO + 7])):
                    lim_ok = d > 0.0
                else:
                    lim_ok = math.atan2(pg, S) <= T[i, LO + 1]
        return q, r0, r1, r2, bb, ok, ok, lim_ok
    # planar 2R: q = (P + c - o).e, constant row e
    dy = pf
    dz = pg
    d2 = dy * dy + dz * dz
    ok = (d2 < T[i, PO + SUMSQ]) and (d2 > T[i, PO + DIFFSQ])
    q = pe
    c3 = (d2 - T[i, PO + L3SQ] - T[i, PO + L4SQ]) / T[i, PO + TWOL3L4]
    ok_inv = abs(c3) < 1.0
    lim_ok = False
    if want_lim and ok_inv and q >= T[i, LO + 4] and q <= T[i, LO + 5]:
        # phi3 = elbow acos(c3) within its limits <=> acos(c3) in [A, B] <=> cos(B) <= c3 <=
        # cos(A) (acos decreases); decided on c3 away from the thresholds, exactly within 1e-12
        exact = False
        lim_ok = True
        d = T[i, LO + 6] - c3                 # c3 <= cos(A)
        if abs(d) > 1e-12:
            lim_ok = d > 0.0
        else:
            exact = True
        if lim_ok:
            d = c3 - T[i, LO + 7]             # c3 >= cos(B)
            if abs(d) > 1e-12:
                lim_ok = d > 0.0
            else:
                exact = True
        if lim_ok and (exact or T[i, LO + 8] == 0.0):
            # near a phi3 limit, or phi2 limited: the numpy formulas themselves
            phi3 = T[i, PO + ELBOW] * math.acos(c3)
            phi2 = math.atan2(dz, dy) - math.atan2(T[i, PO + L4] * math.sin(phi3),
                                                   T[i, PO + L3] + T[i, PO + L4] * math.cos(phi3))
            phi2 = (phi2 + np.pi) % _TWO_PI - np.pi
            lim_ok = (phi2 >= T[i, LO + 0] and phi2 <= T[i, LO + 1] and phi3 >= T[i, LO + 2]
                      and phi3 <= T[i, LO + 3])
    return q, T[i, 1], T[i, 4], T[i, 7], 1.0, ok, ok_inv, lim_ok


@njit(**_JIT)
def _robot(x, y, z, T, want_lim):
    """The three legs at one point: q, J_h^-1 (row major), B diagonal, masks.

    ``ok_row``: every ``ik_row`` real (solve_ik's ``ok``); ``igm``: every ``inverse`` real;
    ``lim_ok``: strokes and passive joints within limits (False where not ``igm``).
    """
    q0, a00, a01, a02, b0, k0, i0, m0 = _leg(x, y, z, T, 0, want_lim)
    q1, a10, a11, a12, b1, k1, i1, m1 = _leg(x, y, z, T, 1, want_lim)
    q2, a20, a21, a22, b2, k2, i2, m2 = _leg(x, y, z, T, 2, want_lim)
    m = m0 and m1 and m2
    if want_lim and m and T[0, HOME] != 0.0:
        # the home assembly mode: det A = det(diag(b) J_h^-1) of the home pose's sign
        dA = _det3(a00 * b0, a01 * b0, a02 * b0, a10 * b1, a11 * b1, a12 * b1,
                   a20 * b2, a21 * b2, a22 * b2)
        m = dA * T[0, HOME] > 0.0
    return (q0, q1, q2, a00, a01, a02, a10, a11, a12, a20, a21, a22, b0, b1, b2,
            k0 and k1 and k2, i0 and i1 and i2, m, i0, i1, i2)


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


@njit(**_JIT)
def _masked_row(n, P, T, want_j, data, mask):
    """One row of the masked-array payloads: q where reachable (want_j False) or J_h^-1 where
    the IGM is real (want_j True); zeros and True in the mask elsewhere."""
    r = _robot(P[n, 0], P[n, 1], P[n, 2], T, not want_j)
    if want_j:
        good = r[15]
        if good:
            data[n, 0, 0], data[n, 0, 1], data[n, 0, 2] = r[3], r[4], r[5]
            data[n, 1, 0], data[n, 1, 1], data[n, 1, 2] = r[6], r[7], r[8]
            data[n, 2, 0], data[n, 2, 1], data[n, 2, 2] = r[9], r[10], r[11]
        else:
            for a in range(3):
                for b in range(3):
                    data[n, a, b] = 0.0
        for a in range(3):
            for b in range(3):
                mask[n, a, b] = not good
    else:
        good = r[15] and r[16] and r[17]
        if good:
            data[n, 0, 0], data[n, 1, 0], data[n, 2, 0] = r[0], r[1], r[2]
        else:
            data[n, 0, 0], data[n, 1, 0], data[n, 2, 0] = 0.0, 0.0, 0.0
        for k in range(3):
            mask[n, k, 0] = not good


@njit(**_JIT)
def _k_masked(P, T, want_j, data, mask):
    """:func:`_masked_row` over every point, in this thread (small batches: a drag's poses)."""
    for n in range(P.shape[0]):
        _masked_row(n, P, T, want_j, data, mask)


@njit(parallel=True, **_JIT)
def _k_masked_par(P, T, want_j, data, mask):
    """:func:`_masked_row` over every point, on every core (large batches)."""
    for n in prange(P.shape[0]):
        _masked_row(n, P, T, want_j, data, mask)


#: batches of at least this many points use the parallel kernels (below, starting the threads
#: costs more than it saves)
PARALLEL_MIN = 20000


@njit(**_JIT)
def _theta_row(n, P, T, th, ok):
    """Leg coordinates (q, phi2, phi3) of every leg at point ``n``: each leg's ``inverse`` (NaN
    where it is not real, as there), and whether all are real."""
    x, y, z = P[n, 0], P[n, 1], P[n, 2]
    good = True
    for i in range(3):
        pe, pf, pg = _local(x, y, z, T, i)
        if T[i, 0] == SPHERE:
            rad = T[i, PO + L4SQ] - pf * pf - pg * pg
            real = rad > 0.0
            S = math.sqrt(rad) if real else np.nan
            t = -pf / T[i, PO + L4]
            if t < -1.0:
                t = -1.0
            elif t > 1.0:
                t = 1.0
            th[n, 3 * i] = pe + S
            th[n, 3 * i + 1] = math.atan2(pg, S)
            th[n, 3 * i + 2] = math.asin(t)
        else:
            d2 = pf * pf + pg * pg
            c3 = (d2 - T[i, PO + L3SQ] - T[i, PO + L4SQ]) / T[i, PO + TWOL3L4]
            real = abs(c3) < 1.0
            phi3 = T[i, PO + ELBOW] * math.acos(c3) if real else np.nan
            phi2 = math.atan2(pg, pf) - math.atan2(T[i, PO + L4] * math.sin(phi3),
                                                   T[i, PO + L3] + T[i, PO + L4] * math.cos(phi3))
            th[n, 3 * i] = pe
            th[n, 3 * i + 1] = (phi2 + np.pi) % _TWO_PI - np.pi
            th[n, 3 * i + 2] = phi3
        good = good and real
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
        s1, s2, s3, dj = _sv3(r[3], r[4], r[5], r[6], r[7], r[8], r[9], r[10], r[11])
    else:
        s1, s2, s3, dj = 1.0, 1.0, 1.0, 1.0       # singular values of the identity
    if mode & 1:
        ok = ok and (s3 >= thr * s1)
    good = (s1 * psi0 <= 1.0) and (s3 * psi1 >= 1.0)
    return ok, ok and good


@njit(**_JIT)
def _k_reach(P, T, thr, psi0, psi1, mode, reach, psi_ok):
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
def _legs_chunk(P, lo, k, T, W, bo):
    """The legs of :func:`_robot` at the points ``lo .. lo + k`` of ``P``, a leg at a time over
    the chunk (loops without branches), into W (rows 0-8: J_h^-1 row major, the identity where
    the IGM is not real; 9-11: B_ii; 12: reachable, 13: IGM real, 14: every ``ik_row`` real) and
    ``bo[3:6]`` (the legs' IGM masks).

    Where a limit test is within its 1e-12 band of a threshold (or its threshold is NaN, or
    phi2 of a PRRR leg is limited), the point is marked and computed again by the point-by-point
    :func:`_robot`, so every value and mask is that of :func:`_robot` to the bit.
    """
    X = np.empty((3, k))
    for j in range(k):
        X[0, j] = P[lo + j, 0]
        X[1, j] = P[lo + j, 1]
        X[2, j] = P[lo + j, 2]
    # per leg: ik_row real, inverse real, limits met where certain, uncertain (1.0 / 0.0); the
    # tests combine with & | ~, which numba types as logical on booleans (as numpy's bool_)
    L = np.empty((12, k))
    for i in range(3):
        slo, shi = T[i, LO + 4], T[i, LO + 5]
        if T[i, 0] == SPHERE:
            l4 = T[i, PO + L4]
            t8, t9, t6, t7 = T[i, LO + 8], T[i, LO + 9], T[i, LO + 6], T[i, LO + 7]
            for j in range(k):
                pe, pf, pg = _local(X[0, j], X[1, j], X[2, j], T, i)
                ok, S, q, W[3 * i, j], W[3 * i + 1, j], W[3 * i + 2, j], W[9 + i, j] = _sphere(
                    pe, pf, pg, T, i)
                cand = ok & (q >= slo) & (q <= shi)
                t = min(max(-pf / l4, -1.0), 1.0)
                d1 = t - t8
                d2 = t9 - t
                d3 = pg - S * t6
                d4 = S * t7 - pg
                s1 = abs(d1) > 1e-12
                s2 = abs(d2) > 1e-12
                s3 = abs(d3) > 1e-12 * (abs(pg) + S * abs(t6))
                s4 = abs(d4) > 1e-12 * (abs(pg) + S * abs(t7))
                fails = ((s1 & (d1 <= 0.0)) | (s2 & (d2 <= 0.0)) | (s3 & (d3 <= 0.0))
                         | (s4 & (d4 <= 0.0)))
                sure = s1 & s2 & s3 & s4
                L[4 * i, j] = 1.0 if ok else 0.0
                L[4 * i + 1, j] = 1.0 if ok else 0.0
                L[4 * i + 2, j] = 1.0 if (cand & ~fails) else 0.0
                L[4 * i + 3, j] = 1.0 if (cand & ~fails & ~sure) else 0.0
        else:
            sumsq, diffsq = T[i, PO + SUMSQ], T[i, PO + DIFFSQ]
            l3sq, l4sq, two = T[i, PO + L3SQ], T[i, PO + L4SQ], T[i, PO + TWOL3L4]
            t6, t7 = T[i, LO + 6], T[i, LO + 7]
            phi2_free = T[i, LO + 8] != 0.0
            c1, c4, c7 = T[i, 1], T[i, 4], T[i, 7]
            for j in range(k):
                pe, pf, pg = _local(X[0, j], X[1, j], X[2, j], T, i)
                d2 = pf * pf + pg * pg
                ok = (d2 < sumsq) & (d2 > diffsq)
                cc = (d2 - l3sq - l4sq) / two
                ok_inv = abs(cc) < 1.0
                W[3 * i, j] = c1
                W[3 * i + 1, j] = c4
                W[3 * i + 2, j] = c7
                W[9 + i, j] = 1.0
                cand = ok_inv & (pe >= slo) & (pe <= shi)
                e1 = t6 - cc
                e2 = cc - t7
                s1 = abs(e1) > 1e-12
                s2 = abs(e2) > 1e-12
                fails = (s1 & (e1 <= 0.0)) | (s2 & (e2 <= 0.0))
                sure = s1 & s2 & phi2_free
                L[4 * i, j] = 1.0 if ok else 0.0
                L[4 * i + 1, j] = 1.0 if ok_inv else 0.0
                L[4 * i + 2, j] = 1.0 if (cand & ~fails) else 0.0
                L[4 * i + 3, j] = 1.0 if (cand & ~fails & ~sure) else 0.0
    home = T[0, HOME]
    for j in range(k):
        n = lo + j
        i0, i1, i2 = L[1, j] != 0.0, L[5, j] != 0.0, L[9, j] != 0.0
        igm = i0 & i1 & i2
        okr = (L[0, j] != 0.0) & (L[4, j] != 0.0) & (L[8, j] != 0.0)
        m = (L[2, j] != 0.0) & (L[6, j] != 0.0) & (L[10, j] != 0.0)
        if home != 0.0:
            b0, b1, b2 = W[9, j], W[10, j], W[11, j]
            dA = _det3(W[0, j] * b0, W[1, j] * b0, W[2, j] * b0, W[3, j] * b1, W[4, j] * b1,
                       W[5, j] * b1, W[6, j] * b2, W[7, j] * b2, W[8, j] * b2)
            m = m & (dA * home > 0.0)
        if not igm:
            W[0, j], W[1, j], W[2, j] = 1.0, 0.0, 0.0
            W[3, j], W[4, j], W[5, j] = 0.0, 1.0, 0.0
            W[6, j], W[7, j], W[8, j] = 0.0, 0.0, 1.0
        W[12, j] = 1.0 if (igm & okr & m) else 0.0
        W[13, j] = 1.0 if igm else 0.0
        W[14, j] = 1.0 if (igm & okr) else 0.0
        bo[3, n] = i0
        bo[4, n] = i1
        bo[5, n] = i2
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


#: points per chunk of the map kernel: its scratch (22 rows of doubles) stays in the L1 cache
MEASURE_CHUNK = 128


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
        W = np.empty((15, CH))       # J_h^-1 (the identity where no IGM), B_ii, reach, igm, all
        F = np.empty((6, CH))        # q, p, r, e2, det, cos(acos(r) / 3)
        _legs_chunk(P, lo, k, T, W, bo)
        for j in range(k):
            F[0, j], F[1, j], F[2, j], F[3, j], F[4, j] = _sv3_head(
                W[0, j], W[1, j], W[2, j], W[3, j], W[4, j], W[5, j], W[6, j], W[7, j], W[8, j])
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
            bo[2, n] = reach and (pmin >= psi0) and (pmax <= psi1)
        for j in range(k):
            n = lo + j
            reach = W[12, j] != 0.0
            m0, m1, m2 = W[0, j], W[1, j], W[2, j]
            m3, m4, m5 = W[3, j], W[4, j], W[5, j]
            m6, m7, m8 = W[6, j], W[7, j], W[8, j]
            tr[n, 0] = math.sqrt(m0 * m0 + m1 * m1 + m2 * m2) if reach else nan
            tr[n, 1] = math.sqrt(m3 * m3 + m4 * m4 + m5 * m5) if reach else nan
            tr[n, 2] = math.sqrt(m6 * m6 + m7 * m7 + m8 * m8) if reach else nan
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
            s1, s2, s3, dj = _sv3(r[3], r[4], r[5], r[6], r[7], r[8], r[9], r[10], r[11])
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


@njit(parallel=True, **_JIT)
def _k_singular(P, T, dA, dB, leg_ok):
    for n in prange(P.shape[0]):
        a, b, r = _detA_point(P[n, 0], P[n, 1], P[n, 2], T)
        dA[n] = a
        dB[n] = b
        leg_ok[n, 0] = r[18]
        leg_ok[n, 1] = r[19]
        leg_ok[n, 2] = r[20]


@njit(**_JIT)
def _sing_value(x, y, z, kind, T):
    """find_crossings' test: sign(det A) (kind 0) or leg kind-1's IGM real as 0/1."""
    if kind == 0:
        a, b, r = _detA_point(x, y, z, T)
        return _sign(a)
    i = kind - 1
    g = _leg(x, y, z, T, kind - 1, False)
    return 1.0 if g[6] else 0.0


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


@njit(**_JIT)
def _cheb(x, y, z, S, k):
    d = abs(x - S[k, 0])
    e = abs(y - S[k, 1])
    if e > d:
        d = e
    e = abs(z - S[k, 2])
    if e > d:
        d = e
    return d


@njit(parallel=True, **_JIT)
def _k_cheb_nearest(C, S, out):
    """Chebyshev (max-norm) distance of every row of C to the nearest row of S (inf: S empty),
    the value ``cKDTree(S).query(C, p=inf)`` returns (max of the absolute differences).

    With m the centre of C's bounding box, e the largest distance of a row of C from m and d0
    the distance of m to S, every row's answer is at most d0 + e, so only the rows of S within
    d0 + 2 e of m (with a margin) can give it: one pass over S, then C against those."""
    nc = C.shape[0]
    ns = S.shape[0]
    if nc == 0:
        return
    if ns == 0:
        for m in range(nc):
            out[m] = np.inf
        return
    lo0, lo1, lo2 = C[0, 0], C[0, 1], C[0, 2]
    hi0, hi1, hi2 = lo0, lo1, lo2
    for m in range(nc):
        lo0 = min(lo0, C[m, 0])
        lo1 = min(lo1, C[m, 1])
        lo2 = min(lo2, C[m, 2])
        hi0 = max(hi0, C[m, 0])
        hi1 = max(hi1, C[m, 1])
        hi2 = max(hi2, C[m, 2])
    m0 = 0.5 * (lo0 + hi0)
    m1 = 0.5 * (lo1 + hi1)
    m2 = 0.5 * (lo2 + hi2)
    e = max(hi0 - lo0, hi1 - lo1, hi2 - lo2)     # >= the distance of any row from m
    dm = np.empty(ns)
    d0 = np.inf
    scale = 0.0
    for k in range(ns):
        dm[k] = _cheb(m0, m1, m2, S, k)
        d0 = min(d0, dm[k])
        scale = max(scale, abs(S[k, 0]), abs(S[k, 1]), abs(S[k, 2]))
    scale = max(scale, abs(m0), abs(m1), abs(m2))
    cut = d0 + 2.0 * e + 1e-9 * (d0 + e) + 1e-12 * scale
    keep = np.empty(ns, np.int64)
    nk = 0
    for k in range(ns):
        if dm[k] <= cut:
            keep[nk] = k
            nk += 1
    for m in prange(nc):
        c0, c1, c2 = C[m, 0], C[m, 1], C[m, 2]
        best = np.inf
        for t in range(nk):
            d = _cheb(c0, c1, c2, S, keep[t])
            if d < best:
                best = d
        out[m] = best


@njit(parallel=True, **_JIT)
def _k_nearest_cascade(P, order, starts, B, R, need, S, sx, srow, soff, ub2, slack, d2_out,
                       band_out, idx_out):
    """Nearest points in a cascade of bands, by blocks of queries.

    Band ``j`` holds the points ``S[soff[j]:soff[j+1]]``, sorted by x (``sx`` their x, ``srow``
    their rows in the band before sorting). For block ``b`` (the queries ``order[starts[b]:
    starts[b+1]]``) and band ``j`` with ``need[j, b]``, the candidates are the band's points
    within ``R[j, b]`` of ``B[b]`` (a slab of x found by bisection, then the distance); each
    query still without an answer takes the smallest squared distance ``(dx^2 + dy^2) + dz^2``
    over them (ties: the smallest row); below ``ub2[j]`` it is the answer (band j, that row).
    Without one in any band: inf, -1, -1. ``slack``: an absolute margin (well above rounding)
    on the early stop, which only ever looks at more candidates.
    """
    nband = need.shape[0]
    for b in prange(len(starts) - 1):
        t0 = starts[b]
        t1 = starts[b + 1]
        for t in range(t0, t1):
            n = order[t]
            d2_out[n] = np.inf
            band_out[n] = -1
            idx_out[n] = -1
        left = t1 - t0
        bx, by, bz = B[b, 0], B[b, 1], B[b, 2]
        for j in range(nband):
            if left == 0:
                break
            if not need[j, b]:
                continue
            r = R[j, b]
            r2 = r * r
            a0 = soff[j]
            a1 = soff[j + 1]
            # first sorted x >= bx - r, last <= bx + r
            lo = np.searchsorted(sx[a0:a1], bx - r) + a0
            hi = np.searchsorted(sx[a0:a1], bx + r, side="right") + a0
            cand = np.empty(hi - lo, np.int64)
            ec = np.empty(hi - lo)
            m = 0
            for u in range(lo, hi):
                dx = S[u, 0] - bx
                dy = S[u, 1] - by
                dz = S[u, 2] - bz
                e2 = dx * dx + dy * dy + dz * dz
                if e2 <= r2:
                    cand[m] = u
                    ec[m] = math.sqrt(e2)
                    m += 1
            if m == 0:
                continue
            # candidates in NSHELL shells of their distance e from the block centre (a counting
            # sort, copied in that order): a query q stops at the first shell whose smallest e
            # is such that e - |q - B| (a lower bound of |c - q|) is beyond its best distance
            emin = np.inf
            emax = -np.inf
            for v in range(m):
                emin = min(emin, ec[v])
                emax = max(emax, ec[v])
            width = (emax - emin) / NSHELL
            cnt = np.zeros(NSHELL + 1, np.int64)
            smin = np.full(NSHELL, np.inf)
            shell = np.empty(m, np.int64)
            for v in range(m):
                sh = int((ec[v] - emin) / width) if width > 0.0 else 0
                if sh > NSHELL - 1:
                    sh = NSHELL - 1
                shell[v] = sh
                cnt[sh + 1] += 1
                smin[sh] = min(smin[sh], ec[v])
            for sh in range(NSHELL):
                cnt[sh + 1] += cnt[sh]
            pos = cnt[:NSHELL].copy()
            cs = np.empty((m, 3))
            ce = np.empty(m)
            cr = np.empty(m, np.int64)
            for v in range(m):
                w_ = pos[shell[v]]
                pos[shell[v]] += 1
                u = cand[v]
                cs[w_, 0] = S[u, 0]
                cs[w_, 1] = S[u, 1]
                cs[w_, 2] = S[u, 2]
                ce[w_] = ec[v]
                cr[w_] = srow[u]
            for t in range(t0, t1):
                n = order[t]
                if band_out[n] >= 0:
                    continue
                x, y, z = P[n, 0], P[n, 1], P[n, 2]
                rq = math.sqrt((x - bx) ** 2 + (y - by) ** 2 + (z - bz) ** 2)
                best = np.inf
                lim = np.inf
                bi = -1
                for sh in range(NSHELL):
                    if cnt[sh] == cnt[sh + 1]:
                        continue                  # an empty shell (its smin is inf)
                    if smin[sh] > lim:
                        break
                    for v in range(cnt[sh], cnt[sh + 1]):
                        if ce[v] > lim:
                            continue
                        dx = x - cs[v, 0]
                        dy = y - cs[v, 1]
                        dz = z - cs[v, 2]
                        d2 = dx * dx + dy * dy
                        d2 = d2 + dz * dz
                        if d2 < best or (d2 == best and cr[v] < bi):
                            if d2 < best:
                                lim = rq + math.sqrt(d2) * (1.0 + 1e-9) + slack
                            best = d2
                            bi = cr[v]
                if best < ub2[j]:
                    d2_out[n] = best
                    band_out[n] = j
                    idx_out[n] = bi
                    left -= 1


@njit(**_JIT)
def _k_blocks(Q, lo, block, dims, order, key):
    """Counting sort of the points Q into cubes of side ``block`` from ``lo`` (``dims`` cubes
    per axis): fills ``order`` (points cube by cube) and returns the start of every non-empty
    cube in it."""
    nk = dims[0] * dims[1] * dims[2]
    count = np.zeros(nk + 1, np.int64)
    for n in range(Q.shape[0]):
        i = min(int((Q[n, 0] - lo[0]) / block), dims[0] - 1)
        j = min(int((Q[n, 1] - lo[1]) / block), dims[1] - 1)
        k = min(int((Q[n, 2] - lo[2]) / block), dims[2] - 1)
        key[n] = (i * dims[1] + j) * dims[2] + k
        count[key[n] + 1] += 1
    nonempty = 0
    for c in range(nk):
        if count[c + 1] > 0:
            nonempty += 1
        count[c + 1] += count[c]
    starts = np.empty(nonempty + 1, np.int64)
    m = 0
    for c in range(nk):
        if count[c + 1] > count[c]:
            starts[m] = count[c]
            m += 1
    starts[nonempty] = Q.shape[0]
    for n in range(Q.shape[0]):
        c = key[n]
        order[count[c]] = n
        count[c] += 1
    blo = np.empty((nonempty, 3))
    bhi = np.empty((nonempty, 3))
    for b in range(nonempty):
        for d in range(3):
            blo[b, d] = np.inf
            bhi[b, d] = -np.inf
        for t in range(starts[b], starts[b + 1]):
            n = order[t]
            for d in range(3):
                blo[b, d] = min(blo[b, d], Q[n, d])
                bhi[b, d] = max(bhi[b, d], Q[n, d])
    return starts, blo, bhi


# --- robot tables ------------------------------------------------------------------------------
class RobotTable:
    """Kernel argument of one robot: one row per leg (type, frame, lengths, limits)."""

    __slots__ = ("T", "key")

    def __init__(self, T):
        self.T = T
        self.key = T.tobytes()

    @property
    def args(self):
        return (self.T,)


_VALID: dict = {}


def _thresholds(angles):
    """tan of the phi2 limits and sin of the phi3 limits for the monotone tests of ``_leg``
    (phi2 = atan2(pg, S) with S > 0 lies in (-pi/2, pi/2), phi3 = asin(t) in [-pi/2, pi/2]);
    beyond that range a limit is always or never met; NaN near +-pi/2 (decided exactly)."""
    half = 0.5 * np.pi
    out = np.empty(4)
    for j, a in enumerate(angles):
        low = j % 2 == 0                      # a lower limit: value >= a
        big = 1e300 if j < 2 else 2.0
        if a < -half:
            out[j] = -big if low else -big    # lower: always met; upper: never met
        elif a > half:
            out[j] = big
        elif abs(a) < half - 1e-6:
            out[j] = math.tan(a) if j < 2 else math.sin(a)
        else:
            out[j] = np.nan
    return out


def _prrr_thresholds(angles, elbow):
    """The monotone tests of a PRRR leg's limits: ``phi3 = elbow acos(c3)`` lies within
    [lo3, hi3] iff ``acos(c3)`` lies in [A, B] ([lo3, hi3], or [-hi3, -lo3] for elbow -1), i.e.
    ``cos(B) <= c3 <= cos(A)``. Returns [cos(A), cos(B), phi2 unlimited, 0]: a bound always met
    is +-2 (``|c3| < 1`` wherever the IGM is real), one never met is -+2; the third entry is 1
    when [lo2, hi2] holds [-pi, pi] (the wrapped phi2 always meets it), else 0."""
    lo2, hi2, lo3, hi3 = (float(a) for a in angles)
    A, B = (lo3, hi3) if elbow > 0 else (-hi3, -lo3)
    if A <= 0.0:
        ca = 2.0
    elif A > np.pi:
        ca = -2.0
    else:
        ca = math.cos(A)
    if B >= np.pi:
        cb = -2.0
    elif B < 0.0:
        cb = 2.0
    else:
        cb = math.cos(B)
    free = 1.0 if (lo2 <= -np.pi and hi2 >= np.pi) else 0.0
    return np.array([ca, cb, free, 0.0])


def _build_table(robot) -> RobotTable | None:
    legs = getattr(robot, "legs", ())
    if len(legs) != 3:
        return None
    kinds = np.empty(3)
    E = np.empty((3, 3, 3))
    par = np.zeros((3, NPAR))
    lim = np.empty((3, NLIM))
    strokes = np.asarray(robot.strokes, float)
    limits = robot.joint_limits
    for i, leg in enumerate(legs):
        kind = KERNELS.get(getattr(leg, "KERNEL", None))
        if kind is None:
            return None
        try:
            E[i] = np.asarray(leg.E, float)
            l4 = float(leg.l4)
            d = np.asarray(leg.c, float) - np.asarray(leg.o, float)
        except (AttributeError, TypeError, ValueError):
            return None
        if d.shape != (3,):
            return None
        par[i, L4] = l4
        par[i, DX], par[i, DY], par[i, DZ] = d
        kinds[i] = kind
        if kind == SPHERE:
            par[i, L4SQ] = l4 * l4
        else:
            try:
                l3, elbow = float(leg.l3), float(leg.elbow)
            except (AttributeError, TypeError, ValueError):
                return None
            par[i, L3], par[i, ELBOW] = l3, elbow
            par[i, SUMSQ] = (l3 + l4) ** 2
            par[i, DIFFSQ] = (l3 - l4) ** 2
            par[i, L3SQ] = l3 ** 2
            par[i, L4SQ] = l4 ** 2
            par[i, TWOL3L4] = 2 * l3 * l4
        names = leg.joint_names                  # (q, phi2, phi3) of both kernels' legs
        if len(names) != 3:
            return None
        lim[i, 0:2] = limits.get(names[1], (-np.pi, np.pi))
        lim[i, 2:4] = limits.get(names[2], (-np.pi, np.pi))
        lim[i, 4:6] = strokes[i]
        if kind == PLANAR2R:
            lim[i, 6:10] = _prrr_thresholds(lim[i, :4], par[i, ELBOW])
        else:
            lim[i, 6:10] = _thresholds(lim[i, :4])
    from workbench.linalg3 import det3
    A0, _, ok0 = robot.velocity_matrices(np.array([robot.HOME], float))
    d0 = float(det3(A0)[0]) if ok0[0] else 0.0
    sign = 1.0 if d0 > 0 else -1.0 if d0 < 0 else np.nan     # NaN: nothing shares it
    home = np.full((3, 1), sign if robot.assembly_criterion else 0.0)   # 0: not applied
    T = np.concatenate([kinds[:, None], E.reshape(3, 9), par, lim, home], axis=1)
    assert T.shape == (3, NT)
    return RobotTable(np.ascontiguousarray(T))


def _numpy_reference(robot, P):
    q, J, ok = robot.solve_ik(P)
    reach = ok & robot.within_limits(P, q)["all"]
    A, B, okv = robot.velocity_matrices(P)
    with np.errstate(divide="ignore", invalid="ignore"):
        leg_ok = np.stack([leg.inverse(P)[2] for leg in robot.legs], -1)
    return q, J, ok, reach, leg_ok


def _agrees(robot, table) -> bool:
    """The kernels reproduce this robot's numpy formulas on a seeded sample of poses."""
    links = max(float(getattr(leg, "l4", 0.0)) + float(getattr(leg, "l3", 0.0))
                for leg in robot.legs)
    R = float(np.max(np.abs(robot.strokes))) + links
    P = np.random.default_rng(20261216).uniform(-R, R, (256, 3))
    P[0] = 0.0
    q, J, ok, reach, leg_ok = _numpy_reference(robot, P)
    kq, kJ, kok, kreach = _solve_with(table, P)
    dA, dB, kleg = _singular_with(table, P)
    th, th_ok = robot.joint_coordinates(P)
    kth, kth_ok = np.empty((len(P), 9)), np.empty(len(P), bool)
    _k_theta(P, *table.args, kth, kth_ok)
    good = ok[:, None]
    scale = 1.0 + np.abs(J)
    return bool(np.array_equal(ok, kok) and np.array_equal(reach, kreach)
                and np.array_equal(th_ok, kth_ok)
                and np.all(np.where(th_ok[:, None], np.abs(th - kth)
                                    <= 1e-12 * (1.0 + np.abs(th)), True))
                and np.array_equal(leg_ok, kleg)
                and np.all(np.abs(np.where(good, q - kq, 0.0)) <= 1e-12 * (1.0 + np.abs(q)))
                and np.all(np.abs(np.where(good[..., None], J - kJ, 0.0)) <= 1e-12 * scale))


_DISABLED = [False]


class Switch:
    """Context manager setting a one-element flag list to True, then back (nesting kept)."""

    def __init__(self, flag: list):
        self._flag = flag

    def __enter__(self):
        self._prev = self._flag[0]
        self._flag[0] = True
        return self

    def __exit__(self, *exc):
        self._flag[0] = self._prev
        return False


def disabled() -> Switch:
    """Context manager: every caller takes the plain numpy path (benchmarks' reference)."""
    return Switch(_DISABLED)


def enabled() -> bool:
    """False inside :class:`disabled` (callers then take their reference path)."""
    return not _DISABLED[0]


def robot_table(robot) -> RobotTable | None:
    """The kernel table of a robot, or None when the kernels do not cover it (numpy path)."""
    if _DISABLED[0]:
        return None
    # the table is kept on the robot, keyed on everything it is built from (a drag asks for it
    # at every mouse move: building it costs ~0.15 ms, the signature ~5 us)
    sig = _signature(robot)
    hit = robot.__dict__.get("_kernel_table") if sig is not None else None
    if hit is not None and hit[0] == sig:
        return hit[1]
    table = _build_table(robot)
    if table is not None:
        key = (type(robot).__qualname__, tuple(type(leg) for leg in robot.legs), table.key)
        valid = _VALID.get(key)
        if valid is None:
            valid = _VALID[key] = _agrees(robot, table)
        if not valid:
            table = None
    if sig is not None:
        robot.__dict__["_kernel_table"] = (sig, table)
    return table


def _signature(robot):
    """What :func:`_build_table` reads of a robot, as a comparable value (None: unknown)."""
    try:
        legs = tuple((getattr(leg, "KERNEL", None), id(leg), np.asarray(leg.E).tobytes(),
                      np.asarray(leg.o).tobytes(), np.asarray(leg.c).tobytes(),
                      tuple(sorted(leg.params.items()))) for leg in robot.legs)
        return (legs, np.asarray(robot.strokes).tobytes(),
                tuple(sorted(robot.joint_limits.items())), bool(robot.assembly_criterion))
    except (AttributeError, TypeError):
        return None


def _points(P) -> np.ndarray:
    P = np.asarray(P, dtype=np.float64)
    return np.ascontiguousarray(P.reshape(-1, 3))


# --- entry points ------------------------------------------------------------------------------
def _solve_with(table, P):
    P = _points(P)
    n = len(P)
    q = np.empty((n, 3))
    J = np.empty((n, 3, 3))
    ok = np.empty(n, bool)
    reach = np.empty(n, bool)
    with _LOCK:
        _k_solve(P, *table.args, q, J, ok, reach)
    return q, J, ok, reach


def _singular_with(table, P):
    P = _points(P)
    n = len(P)
    dA = np.empty(n)
    dB = np.empty(n)
    leg_ok = np.empty((n, 3), bool)
    with _LOCK:
        _k_singular(P, *table.args, dA, dB, leg_ok)
    return dA, dB, leg_ok


def joint_coordinates(robot, P):
    """``(theta (N, 9), ok (N,))`` as :meth:`ParallelRobot.joint_coordinates` (each leg's
    ``inverse``), from the kernels when they cover the robot, else from the legs."""
    table = robot_table(robot)
    if table is None:
        return robot.joint_coordinates(P)
    P = _points(P)
    n = len(P)
    th = np.empty((n, 9))
    ok = np.empty(n, bool)
    with _LOCK:
        (_k_theta_par if n >= PARALLEL_MIN else _k_theta)(P, *table.args, th, ok)
    return th, ok


def solve_ik(robot, P):
    """``(q, J_h^-1, ok, reachable)`` as :meth:`ParallelRobot.solve_ik` plus the reachability of
    :meth:`inverse_kinematics`, or None when the kernels do not cover the robot."""
    table = robot_table(robot)
    return None if table is None else _solve_with(table, P)


def _masked(robot, P, want_j):
    table = robot_table(robot)
    if table is None:
        return None
    P = _points(P)
    n = len(P)
    shape = (n, 3, 3) if want_j else (n, 3, 1)
    data = np.empty(shape)
    mask = np.empty(shape, bool)
    with _LOCK:
        (_k_masked_par if n >= PARALLEL_MIN else _k_masked)(P, *table.args, want_j, data, mask)
    if not want_j:
        data, mask = data.reshape(n, 3), mask.reshape(n, 3)
    return np.ma.MaskedArray(data, mask=mask, copy=False)


def masked_ik(robot, P):
    """:meth:`inverse_kinematics` of (N, 3) points in one pass (None: use the numpy path)."""
    return _masked(robot, P, False)


def masked_inverse_jacobian(robot, P):
    """:meth:`inverse_jacobian` of (N, 3) points in one pass (None: use the numpy path)."""
    return _masked(robot, P, True)


def _mode(thr, psi):
    return (1 if thr is not None else 0) | (2 if psi is not None else 0)


def reachability(table, P, thr=None, psi=None):
    """:func:`workbench.analysis.workspace.evaluate_reachable` at points: (reach, psi_ok)."""
    P = _points(P)
    n = len(P)
    reach = np.empty(n, bool)
    psi_ok = np.empty(n, bool)
    p0, p1 = psi if psi is not None else (0.0, np.inf)
    with _LOCK:
        _k_reach(P, *table.args, float(thr or 0.0), float(p0), float(p1), _mode(thr, psi),
                 reach, psi_ok)
    return reach, psi_ok


def reachability_grid(table, axes, thr=None, psi=None):
    """The same on the grid ``axes`` (no (N, 3) array of points): bool arrays (nx, ny, nz)."""
    ax, ay, az = (np.ascontiguousarray(a, dtype=np.float64) for a in axes)
    shape = (len(ax), len(ay), len(az))
    reach = np.empty(shape, bool)
    psi_ok = np.empty(shape, bool)
    p0, p1 = psi if psi is not None else (0.0, np.inf)
    with _LOCK:
        _k_reach_grid(ax, ay, az, *table.args, float(thr or 0.0), float(p0), float(p1),
                      _mode(thr, psi), reach, psi_ok)
    return reach, psi_ok


MEASURE_FLOATS = ("inverse_condition", "inverse_condition_igm", "psi_min", "psi_max",
                  "manipulability", "detA", "detB")


def measures(table, P, psi):
    """Every field of :func:`workbench.analysis.maps.point_measures` at points."""
    P = _points(P)
    n = len(P)
    fl = np.empty((7, n))
    tr = np.empty((n, 3))
    bo = np.empty((6, n), bool)
    with _LOCK:
        _k_measures(P, *table.args, float(psi[0]), float(psi[1]), fl, tr, bo)
    out = {k: fl[i] for i, k in enumerate(MEASURE_FLOATS)}
    out["transmission"] = tr
    out["reachable"], out["igm"], out["psi_ok"] = bo[0], bo[1], bo[2]
    out["leg_ok"] = np.ascontiguousarray(bo[3:6].T)
    return out


def cube_measures(table, P):
    """What :func:`workbench.design.synthesis.check_cube` reads at points, in one pass:
    ``(q (N, 3), psi_lo (N,), psi_hi (N,), igm (N,), passive (N,))``, with ``passive`` the IGM
    real and every passive joint within its limits (strokes and assembly mode are not tested:
    the check applies the strokes itself, with its own slack)."""
    P = _points(P)
    n = len(P)
    T = table.T.copy()
    T[:, LO + 4] = -np.inf
    T[:, LO + 5] = np.inf
    T[0, HOME] = 0.0
    q = np.empty((n, 3))
    lohi = np.empty((n, 2))
    flags = np.empty((2, n), bool)
    with _LOCK:
        _k_cube(P, T, q, lohi, flags)
    return q, lohi[:, 0], lohi[:, 1], flags[0], flags[1]


def singularity(table, P):
    """:func:`workbench.analysis.singularities.singularity_functions`: (detA, detB, leg_ok)."""
    return _singular_with(table, P)


def bisect_singular(table, P0, P1, kind: int, steps: int):
    """:func:`workbench.analysis.singularities.find_crossings` in one kernel call."""
    P0, P1 = _points(P0), _points(P1)
    out = np.empty_like(P0)
    with _LOCK:
        _k_bisect_singular(P0, P1, int(kind), int(steps), *table.args, out)
    return out


def bisect_line(table, base, axis, h, target, steps, thr=None, psi=None):
    """Refined cut positions ``t`` in (0, h) along ``axis`` (workspace.line_crossings)."""
    base = _points(base)
    t = np.empty(len(base))
    p0, p1 = psi if psi is not None else (0.0, np.inf)
    with _LOCK:
        _k_bisect_line(base, int(axis), np.ascontiguousarray(h, dtype=np.float64),
                       np.ascontiguousarray(target, dtype=np.bool_), int(steps), *table.args,
                       float(thr or 0.0), float(p0), float(p1), _mode(thr, psi), t)
    return t


def bisect_segments(table, lo, hi, steps, thr=None, psi=None):
    """Bisection of segments from a good end ``lo`` to a bad end ``hi``: new (lo, hi)."""
    lo, hi = _points(lo).copy(), _points(hi).copy()
    p0, p1 = psi if psi is not None else (0.0, np.inf)
    with _LOCK:
        _k_bisect_segments(lo, hi, int(steps), *table.args, float(thr or 0.0), float(p0),
                           float(p1), _mode(thr, psi))
    return lo, hi


def verified_sides(table, C, a_lo, a_hi, steps, unit, lo_box, hi_box, thr=None, psi=None,
                   cap=-np.inf):
    """Per centre, the side found by bisection in [a_lo, a_hi] of cubes whose face samples
    ``c + a unit`` are all inside the box and good (``largest_cube``'s verified stage); a
    centre whose side cannot exceed ``cap`` stops early with some side ``<= cap``."""
    C = _points(C)
    out = np.empty(len(C))
    p0, p1 = psi if psi is not None else (0.0, np.inf)
    with _LOCK:
        _k_verified(C, float(a_lo), float(a_hi), int(steps), _points(unit),
                    np.ascontiguousarray(lo_box, dtype=np.float64),
                    np.ascontiguousarray(hi_box, dtype=np.float64), *table.args,
                    float(thr or 0.0), float(p0), float(p1), _mode(thr, psi), float(cap), out)
    return out


def chebyshev_nearest(C, S):
    """Max-norm distance of each point of C (M, 3) to the nearest point of S (K, 3), inf when S
    is empty: ``cKDTree(S).query(C, p=inf)[0]`` by brute force (exact, no tree to build)."""
    C = _points(C)
    S = _points(S)
    out = np.empty(len(C))
    with _LOCK:
        _k_cheb_nearest(C, S, out)
    return out


def blocks(Q, block):
    """Points grouped in cubes of side ``block``: (order, starts, lo, hi), the points
    ``order[starts[b]:starts[b+1]]`` in block b, whose bounding box is ``lo[b]``, ``hi[b]``."""
    Q = _points(Q)
    if not len(Q):
        return np.zeros(0, np.int64), np.zeros(1, np.int64), np.zeros((0, 3)), np.zeros((0, 3))
    lo = Q.min(axis=0)
    dims = np.maximum(np.floor((Q.max(axis=0) - lo) / block).astype(np.int64) + 1, 1)
    if float(np.prod(dims.astype(float))) > 4 * len(Q) + 4096:
        # sparse points over a large span: a sort of the cube keys instead
        cell = np.floor((Q - lo) / block)
        order = np.lexsort((cell[:, 2], cell[:, 1], cell[:, 0]))
        cs = cell[order]
        starts = np.r_[np.flatnonzero(np.r_[True, np.any(cs[1:] != cs[:-1], axis=1)]), len(Q)]
        Qs = Q[order]
        return (order, starts, np.minimum.reduceat(Qs, starts[:-1], axis=0),
                np.maximum.reduceat(Qs, starts[:-1], axis=0))
    order = np.empty(len(Q), np.int64)
    with _LOCK:
        starts, blo, bhi = _k_blocks(Q, lo, float(block), dims, order, np.empty(len(Q), np.int64))
    return order, starts, blo, bhi


def nearest_cascade(P, order, starts, B, R, need, bands_S, ub2, slack=0.0):
    """Squared distance, band and row (in its band) of the nearest point of each query in the
    first band that has one below its bound (see ``_k_nearest_cascade``; used by
    :func:`workbench.analysis.singularities.distance_map`). ``bands_S``: list of (K_j, 3)."""
    P = _points(P)
    parts, rows, offs = [], [], [0]
    for Sj in bands_S:
        Sj = _points(Sj)
        o = np.argsort(Sj[:, 0], kind="stable")
        parts.append(Sj[o])
        rows.append(o.astype(np.int64))
        offs.append(offs[-1] + len(Sj))
    S = np.ascontiguousarray(np.concatenate(parts)) if parts else np.zeros((0, 3))
    n = len(P)
    d2 = np.empty(n)
    band = np.empty(n, np.int64)
    idx = np.empty(n, np.int64)
    with _LOCK:
        _k_nearest_cascade(P, np.ascontiguousarray(order, np.int64),
                           np.ascontiguousarray(starts, np.int64), _points(B),
                           np.ascontiguousarray(R, np.float64),
                           np.ascontiguousarray(need, np.bool_), S,
                           np.ascontiguousarray(S[:, 0]), np.concatenate(rows) if rows else
                           np.zeros(0, np.int64), np.array(offs, np.int64),
                           np.ascontiguousarray(ub2, np.float64), float(slack), d2, band, idx)
    return d2, band, idx


def compile_all(robot) -> float:
    """Compile (or load from the disk cache) every kernel; returns the seconds it took.

    ``robot``: a robot the kernels cover (``.ci/setup`` passes the bundled Orthoglide); this
    module sits below the robots and does not load one itself."""
    import time

    t0 = time.perf_counter()
    table = robot_table(robot)
    P = np.zeros((2, 3))
    masked_ik(robot, P)
    masked_inverse_jacobian(robot, P)
    big = np.zeros((PARALLEL_MIN, 3))          # the parallel twins
    masked_ik(robot, big)
    masked_inverse_jacobian(robot, big)
    joint_coordinates(robot, P)
    joint_coordinates(robot, big)
    reachability(table, P, 0.1, (0.5, 2.0))
    reachability_grid(table, [np.zeros(1)] * 3, None, (0.5, 2.0))
    measures(table, P, (0.5, 2.0))
    cube_measures(table, P)
    bisect_singular(table, P, P + 1e-3, 0, 2)
    bisect_line(table, P, 0, np.ones(2), np.ones(2, bool), 2, None, (0.5, 2.0))
    bisect_segments(table, P, P + 1e-3, 2, None, (0.5, 2.0))
    verified_sides(table, P, 0.0, 0.1, 2, P, -np.ones(3), np.ones(3), None, (0.5, 2.0))
    chebyshev_nearest(P, P)
    blocks(P, 1.0)
    i2 = np.arange(2)
    nearest_cascade(P, i2, np.array([0, 2]), P[:1], np.ones((1, 1)), np.ones((1, 1), bool),
                    [P], np.array([np.inf]))
    return time.perf_counter() - t0
