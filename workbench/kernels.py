"""Fused numba kernels of the hot paths: the IGM with J_h^-1 (eq. 2, 3, 5, 6), the limits, the
closed-form singular values of J_h^-1, det A and det B of the velocity equation, and the
bisections that refine boundaries and singular loci.

Each kernel does, per platform position and in one pass, the arithmetic of the numpy path (the
code each leg type's closed form derives, :mod:`workbench.robots.closed_form`;
:meth:`ParallelRobot.within_limits`, :func:`workbench.linalg3.singular_values3`,
:func:`workbench.linalg3.det3`), in float64 and without fast-math, so the results agree with them
to rounding (tests/test_kernels.py checks 1e-12, unreachable poses and singular points
included). What it saves is memory traffic: no (N, 3, 3) temporaries, no second pass for the
limits, no Python loop over bisection steps.

Legs
----
The kernels know a leg only through its leg type's derived closed-form functions (``row``: the
actuator coordinate, its J_h^-1 row and the monotone arguments of the passive limits;
``theta``: every coordinate) and a per-leg row of numbers. The kernels that evaluate legs are
the text of :mod:`workbench.leg_kernels`, which :func:`leg_kernels` completes with a generated
dispatch over the registered leg types and compiles from a file in the cache folder named after
the sha256 of every source involved: numba's disk cache then belongs to one set and version of
leg types, and a leg type added as a plug-in is fast at once (compiled once, on first use),
without a line of kernel code.

A robot is described to the kernels by a table (:func:`robot_table`), one row per leg: its
kind (the leg type's index in the dispatch), its frame ``E = [e, f, g]``, the vector ``c - o``
from its rail origin to its attachment point (so legs on any rails are covered), its stroke,
its joint limits, the thresholds of its monotone limit tests (:func:`monotone_interval`) and
its closed form's constants ``K`` (the parameters and their combinations). Every bundled robot
is covered. A leg whose type sets ``FUSED = False``, whose closed form does not compile, or a
robot whose numpy path disagrees with the kernels on a seeded sample of poses (checked once per
geometry), gets ``None``: the callers then use the numpy path, with the same answers.

Compilation and threads
-----------------------
``cache=True`` keeps the compiled code on disk: the first calls with a new set of leg types
compile (measured: about 75 s of CPU for every kernel with the three bundled leg types in the
dispatch, once; ``tests/benchmarks/bench_speed.py`` prints it), later processes load them in
about 1 s. The kernels of the
analyses (grids, bisections, the cube's face checks, nearest points) run in parallel; the
public API's inverse kinematics and J_h^-1 run in parallel from :data:`PARALLEL_MIN` points (a
drag's few poses stay in the calling thread). They use numba's ``workqueue`` threading layer
unless ``NUMBA_THREADING_LAYER`` says otherwise: unlike GNU OpenMP it survives ``fork()``
(process pools of sweeps and figure rendering), and a lock serialises calls from several Python
threads (the workqueue layer is not re-entrant).

Geometry kernels
----------------
Besides the robot kernels, three exact geometric searches replace KD-tree queries that pruned
badly on their inputs: :func:`chebyshev_nearest` (the cube search: centres inside a shell of
samples, all nearly equidistant), :func:`blocks` and :func:`nearest_cascade` (the maps' distance
to the singular loci: a million grid queries, most far from the loci). They return the values
the KD-tree returns (tests/test_kernels.py compares them bit for bit).
"""

from __future__ import annotations

import hashlib
import math
import os
import sys
import threading
from pathlib import Path

import numpy as np
import numba
from numba import njit, prange

if "NUMBA_THREADING_LAYER" not in os.environ:
    numba.config.THREADING_LAYER = "workqueue"

__all__ = ["robot_table", "solve_ik", "masked_ik", "masked_inverse_jacobian", "reachability",
           "reachability_grid", "measures", "cube_measures", "singularity", "bisect_singular",
           "bisect_line", "bisect_segments", "forward", "verified_sides", "chebyshev_nearest", "blocks", "nearest_cascade",
           "compile_all", "disabled", "enabled"]

_LOCK = threading.RLock()
_JIT = dict(cache=True, fastmath=False, error_model="numpy", nogil=True)

#: batches of at least this many points use the parallel kernels (below, starting the threads
#: costs more than it saves)
PARALLEL_MIN = 20000
#: points per chunk of the map kernel (``leg_kernels._k_measures``): its scratch stays in L1
MEASURE_CHUNK = 128
#: distance shells of the candidates in the nearest-point kernel
NSHELL = 16
#: compiled leg-kernel files kept in the cache folder (the most recently used)
KEEP_COMPILED = 8


# --- the leg kernels, compiled per set of leg types ------------------------------------------------
TEMPLATE = Path(__file__).with_name("leg_kernels.py")


def _dispatch_source(classes, fns) -> str:
    """The generated tail of the leg-kernel text: the table layout and, per operation, the
    dispatch over the leg types (``kind`` = index in ``classes``)."""
    ncmax = max(c.CHAIN.n_coordinates for c in classes)
    npmax = max(f["n_passive"] for f in fns)
    nkmax = max(f["n_constants"] for f in fns)
    lim = 17
    thr = lim + 2 * ncmax
    ko = thr + 2 * npmax
    home = ko + nkmax
    out = ["", "", "# " + "-" * 94,
           "# generated by workbench.kernels from the registered leg types; do not edit",
           f"# leg types: {', '.join(c.type_name for c in classes)}",
           f"NCMAX, NPMAX, NKMAX = {ncmax}, {npmax}, {nkmax}",
           f"NKT, NTH = {max(1, nkmax)}, {max(1, 2 * npmax)}",
           f"KIND, E0, D0, ST, NC, ACT, LIM, THR, KO, HOME, LV, NT = 0, 1, 10, 13, 15, 16, "
           f"{lim}, {thr}, {ko}, {home}, {home + 1}, {home + 2}",
           f"LEG_TYPES = {tuple(c.type_name for c in classes)!r}",
           "# each type's derived row and theta functions (workbench.robots.closed_form), set by",
           "# workbench.kernels.leg_kernels after the import, before any kernel compiles:"]
    for k, (c, f) in enumerate(zip(classes, fns)):
        out.append(f"_row_{k} = _theta_{k} = None   # {c.type_name}: "
                   f"{f['row'].__module__}.{f['row'].__name__}, {f['theta'].__name__}")

    def dispatch(head, call):
        lines = ["", "", "@njit(**_JIT)", head]
        for k in range(len(classes) - 1):
            lines += [f"    if kind == {k}:", f"        return {call(k)}"]
        return lines + [f"    return {call(len(classes) - 1)}"]

    out += dispatch("def leg_point(kind, x, y, z, T, i, want_lim):",
                    lambda k: f"_leg_point(_row_{k}, _theta_{k}, x, y, z, T, i, want_lim)")
    out += dispatch("def leg_theta(kind, x, y, z, T, i, th, n, off):",
                    lambda k: f"_leg_theta(_theta_{k}, x, y, z, T, i, th, n, off)")
    out += dispatch("def leg_chunk(kind, X, k, T, i, W, L):",
                    lambda k: f"_chunk_leg(_row_{k}, X, k, T, i, W, L)")
    return "\n".join(out) + "\n"


_MODULES: dict = {}


def leg_kernels(classes):
    """The compiled leg kernels for a set of leg types (``ParallelRobot.fused_leg_types``: the
    registered ones): the text of :mod:`workbench.leg_kernels` followed by the generated
    dispatch, written to the cache folder under the sha256 of every source involved and
    imported from there (numba's disk cache then belongs to that set and version of leg types).
    Each leg type gives its derived functions (``derived_functions()``), set into the module
    (this module sits below the robots: they are handed over, not imported). A module object
    with the kernels, the layout constants and ``KINDS`` (leg class -> kind)."""
    from workbench.generated import cache_dir, import_file, write_module

    classes = tuple(c for c in classes if c.FUSED)
    fns = [c.derived_functions() for c in classes]
    key = tuple((c, f["sha"]) for c, f in zip(classes, fns))
    mod = _MODULES.get(key)
    if mod is not None:
        return mod
    text = TEMPLATE.read_text() + _dispatch_source(classes, fns)
    h = hashlib.sha256(text.encode())
    files = {sys.modules[f["row"].__module__].__file__ for f in fns}
    for f in fns:
        h.update(f["sha"].encode())
        # the module of the scalar helpers the derived code calls
        files |= {getattr(sys.modules.get(f["row"].__globals__.get("sqrt").__module__), "__file__",
                          "")} - {""}
    for name in sorted(files):
        h.update(Path(name).read_bytes())
    h.update(numba.__version__.encode())
    digest = h.hexdigest()[:24]
    folder = cache_dir() / "kernels"
    path = folder / f"leg_kernels_{digest}.py"
    if not path.is_file():
        write_module(path, text)
        _prune(folder, path)
    else:
        try:
            os.utime(path)
        except OSError:
            pass
    mod = import_file(path, f"workbench_generated_leg_kernels_{digest}")
    for k, f in enumerate(fns):
        setattr(mod, f"_row_{k}", f["row"])
        setattr(mod, f"_theta_{k}", f["theta"])
    mod.KINDS = {c: k for k, c in enumerate(classes)}
    _MODULES[key] = mod
    return mod


def _prune(folder: Path, keep: Path) -> None:
    """Remove the compiled leg-kernel files beyond the KEEP_COMPILED most recent."""
    try:
        files = sorted(folder.glob("leg_kernels_*.py"), key=lambda p: p.stat().st_mtime,
                       reverse=True)
        for old in files[KEEP_COMPILED:]:
            if old == keep:
                continue
            old.unlink(missing_ok=True)
            for cached in (folder / "__pycache__").glob(f"{old.stem}.*"):
                cached.unlink(missing_ok=True)
    except OSError:
        pass


# --- robot tables ------------------------------------------------------------------------------
class RobotTable:
    """Kernel argument of one robot: one row per leg (kind, frame, limits, thresholds,
    constants; the layout of :mod:`workbench.leg_kernels`) and the compiled module (by name: a
    table sent to another process finds the module there again)."""

    __slots__ = ("T", "key", "module_name", "classes")

    def __init__(self, T, mod):
        self.T = T
        self.key = T.tobytes()
        self.module_name = mod.__name__
        self.classes = tuple(mod.KINDS)

    @property
    def mod(self):
        mod = sys.modules.get(self.module_name)
        if mod is None:
            mod = leg_kernels(self.classes)
        return mod

    def __getstate__(self):
        return (self.T, self.key, self.module_name, self.classes)

    def __setstate__(self, state):
        self.T, self.key, self.module_name, self.classes = state

    @property
    def args(self):
        return (self.T,)


#: outcome of the agreement check per table content, the newest :data:`VALID_KEPT` kept (a
#: sweep builds a robot per variant: an unbounded cache grew ~1.7 kB a variant in its workers)
_VALID: dict = {}
VALID_KEPT = 256


def remember(cache: dict, key, value, kept: int | None = None):
    """``cache[key] = value``, the oldest entries dropped past ``kept`` (default
    :data:`VALID_KEPT`); returns ``value``."""
    kept = VALID_KEPT if kept is None else kept
    while len(cache) >= max(1, kept):
        cache.pop(next(iter(cache)))
    cache[key] = value
    return value


def _finv(f, u):
    return {"asin": math.sin, "acos": math.cos, "atan": math.tan}[f](u)


def monotone_interval(form, lo, hi):
    """The interval of the monotone argument ``t`` in which a coordinate lies in ``[lo, hi]``.

    ``form``: the coordinate's limit form (:mod:`workbench.robots.closed_form`): ``(f, a, c,
    range lo, range hi)``, the coordinate ``a + c f(t)`` with ``f`` asin, acos or atan, or
    ``(None, ..., range lo, range hi)`` for a coordinate without a monotone form.

    Returns
    -------
    (tlo, thi)
        ``t`` within them (``-inf`` / ``inf``: that side never binds; ``inf`` / ``-inf``:
        never met; NaN: decided exactly, by the closed form, e.g. a limit close to where
        ``tan`` blows up).
    """
    f, a, c, rlo, rhi = form
    inf, nan = math.inf, math.nan
    if f is None:
        if rlo is not None and lo <= rlo and hi >= rhi:
            return -inf, inf
        return nan, nan
    if c == 0:
        return (-inf, inf) if lo <= a <= hi else (inf, -inf)
    u_lo, u_hi = (lo - a) / c, (hi - a) / c
    if c < 0:
        u_lo, u_hi = u_hi, u_lo
    flo, fhi = (x * math.pi for x in {"asin": (-0.5, 0.5), "acos": (0.0, 1.0),
                                      "atan": (-0.5, 0.5)}[f])
    # f(t) >= u_lo and f(t) <= u_hi, each side on t through the inverse of f
    sides = []
    for u, lower in ((u_lo, True), (u_hi, False)):
        if (lower and u <= flo) or (not lower and u >= fhi):
            sides.append(None)                       # always met
        elif (lower and u > fhi) or (not lower and u < flo):
            sides.append(False)                      # never met
        elif f == "atan" and min(u - flo, fhi - u) < 1e-6:
            sides.append(nan)                        # tan blows up: decide exactly
        else:
            sides.append(_finv(f, u))
    increasing = f != "acos"
    (s_lo, s_hi) = sides if increasing else sides[::-1]
    # increasing: t >= finv(u_lo), t <= finv(u_hi); decreasing: t <= cos(u_lo), t >= cos(u_hi)
    if s_lo is False or s_hi is False:
        return inf, -inf
    return (-inf if s_lo is None else s_lo), (inf if s_hi is None else s_hi)


def _build_table(robot) -> RobotTable | None:
    legs = getattr(robot, "legs", ())
    if len(legs) != 3:
        return None
    try:
        mod = leg_kernels(robot.fused_leg_types())
    except Exception:            # noqa: BLE001 - a leg type whose code does not load here
        return None
    T = np.zeros((3, mod.NT))
    strokes = np.asarray(robot.strokes, float)
    limits = robot.joint_limits
    for i, leg in enumerate(legs):
        kind = mod.KINDS.get(type(leg))
        if kind is None or not getattr(leg, "FUSED", False):
            return None
        try:
            E = np.asarray(leg.E, float)
            d = np.asarray(leg.c, float) - np.asarray(leg.o, float)
            K = np.asarray(leg.K, float)
            forms = leg.derived["limits"](K)
        except (AttributeError, TypeError, ValueError):
            return None
        if E.shape != (3, 3) or d.shape != (3,):
            return None
        act = leg.actuated_coordinates[0]
        T[i, mod.KIND] = kind
        T[i, mod.E0:mod.E0 + 9] = E.reshape(9)
        T[i, mod.D0:mod.D0 + 3] = d
        T[i, mod.ST:mod.ST + 2] = strokes[i]
        T[i, mod.NC] = leg.n_coordinates
        T[i, mod.ACT] = act
        T[i, mod.LIM:mod.THR] = np.tile([-np.inf, np.inf], mod.NCMAX)
        T[i, mod.THR:mod.KO] = np.tile([-np.inf, np.inf], mod.NPMAX)
        passive = [m for m in range(leg.n_coordinates) if m != act]
        for m, name in enumerate(leg.joint_names):
            if m != act:
                T[i, mod.LIM + 2 * m:mod.LIM + 2 * m + 2] = limits.get(name, (-np.pi, np.pi))
        for p, (m, form) in enumerate(zip(passive, forms)):
            lo, hi = T[i, mod.LIM + 2 * m], T[i, mod.LIM + 2 * m + 1]
            T[i, mod.THR + 2 * p:mod.THR + 2 * p + 2] = monotone_interval(form, lo, hi)
        T[i, mod.KO:mod.KO + len(K)] = K
        T[i, mod.LV] = leg.lever
    from workbench.linalg3 import det3
    A0, _, ok0 = robot.velocity_matrices(np.array([robot.HOME], float))
    d0 = float(det3(A0)[0]) if ok0[0] else 0.0
    sign = 1.0 if d0 > 0 else -1.0 if d0 < 0 else np.nan     # NaN: nothing shares it
    T[:, mod.HOME] = sign if robot.assembly_criterion else 0.0   # 0: not applied
    return RobotTable(np.ascontiguousarray(T), mod)


def _numpy_reference(robot, P):
    q, J, ok = robot.solve_ik(P)
    reach = ok & robot.within_limits(P, q)["all"]
    A, B, okv = robot.velocity_matrices(P)
    with np.errstate(divide="ignore", invalid="ignore"):
        leg_ok = np.stack([leg.inverse(P)[1] for leg in robot.legs], -1)
    return q, J, ok, reach, leg_ok


def _agrees(robot, table) -> bool:
    """The kernels reproduce this robot's numpy formulas on a seeded sample of poses."""
    R = robot.reach_radius()
    P = np.random.default_rng(20261216).uniform(-R, R, (256, 3))
    P[0] = 0.0
    q, J, ok, reach, leg_ok = _numpy_reference(robot, P)
    kq, kJ, kok, kreach = _solve_with(table, P)
    dA, dB, kleg = _singular_with(table, P)
    th, th_ok = robot.joint_coordinates(P)
    kth = np.empty((len(P), robot.leg_slices[-1].stop))
    kth_ok = np.empty(len(P), bool)
    table.mod._k_theta(P, *table.args, kth, kth_ok)
    good = ok[:, None]
    with np.errstate(invalid="ignore"):
        scale = np.where(good[..., None], 1.0 + np.abs(J), 1.0)
        return bool(np.array_equal(ok, kok) and np.array_equal(reach, kreach)
                    and np.array_equal(th_ok, kth_ok)
                    and np.all(np.where(th_ok[:, None], np.abs(th - kth)
                                        <= 1e-12 * (1.0 + np.abs(th)), True))
                    and np.array_equal(leg_ok, kleg)
                    and np.all(np.abs(np.where(good, q - kq, 0.0))
                               <= 1e-12 * np.where(good, 1.0 + np.abs(q), 1.0))
                    and np.all(np.abs(np.where(good[..., None], J - kJ, 0.0)) <= 1e-12 * scale))


# --- geometry kernels (no robot) ----------------------------------------------------------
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
            valid = remember(_VALID, key, _agrees(robot, table))
        if not valid:
            table = None
    if sig is not None:
        robot.__dict__["_kernel_table"] = (sig, table)
    return table


def _signature(robot):
    """What :func:`_build_table` reads of a robot, as a comparable value (None: unknown)."""
    try:
        legs = tuple((type(leg), getattr(leg, "FUSED", None), id(leg),
                      np.asarray(leg.E).tobytes(), np.asarray(leg.o).tobytes(),
                      np.asarray(leg.c).tobytes(), tuple(sorted(leg.params.items())))
                     for leg in robot.legs)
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
        table.mod._k_solve(P, *table.args, q, J, ok, reach)
    return q, J, ok, reach


def _singular_with(table, P):
    P = _points(P)
    n = len(P)
    dA = np.empty(n)
    dB = np.empty(n)
    leg_ok = np.empty((n, 3), bool)
    with _LOCK:
        # a drag's status asks for 7 points at every mouse move: no threads for so few
        kernel = table.mod._k_singular_par if n >= PARALLEL_MIN else table.mod._k_singular
        kernel(P, *table.args, dA, dB, leg_ok)
    return dA, dB, leg_ok


def joint_coordinates(robot, P):
    """``(theta (N, 9), ok (N,))`` as :meth:`ParallelRobot.joint_coordinates` (each leg's
    ``inverse``), from the kernels when they cover the robot, else from the legs."""
    table = robot_table(robot)
    if table is None:
        return robot.joint_coordinates(P)
    P = _points(P)
    n = len(P)
    th = np.empty((n, robot.leg_slices[-1].stop))
    ok = np.empty(n, bool)
    with _LOCK:
        kernel = table.mod._k_theta_par if n >= PARALLEL_MIN else table.mod._k_theta
        kernel(P, *table.args, th, ok)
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
        kernel = table.mod._k_masked_chunks_par if n >= PARALLEL_MIN else table.mod._k_masked_chunks
        kernel(P, *table.args, want_j, data, mask)
    if not want_j:
        data, mask = data.reshape(n, 3), mask.reshape(n, 3)
    return np.ma.MaskedArray(data, mask=mask, copy=False)


def masked_ik(robot, P):
    """:meth:`inverse_kinematics` of (N, 3) points in one pass (None: use the numpy path)."""
    return _masked(robot, P, False)


def masked_inverse_jacobian(robot, P):
    """:meth:`inverse_jacobian` of (N, 3) points in one pass (None: use the numpy path)."""
    return _masked(robot, P, True)


def forward(robot, q, planes, spheres, sdir):
    """:meth:`ParallelRobot._forward_polished` of (N, 3) actuator values in one pass, from the
    legs' constraints at them (``ParallelRobot._fk_constraints``): ``(P, ok)``, or None when the
    kernels do not cover the robot."""
    table = robot_table(robot)
    if table is None:
        return None
    q = _points(q)
    n = len(q)
    PL = np.empty((len(planes), n, 4))
    for k, (normal, offset) in enumerate(planes):
        PL[k, :, :3] = normal
        PL[k, :, 3] = offset
    SP = np.empty((len(spheres), n, 4))
    for k, (centre, radius) in enumerate(spheres):
        SP[k, :, :3] = centre
        SP[k, :, 3] = radius
    P = np.empty((n, 3))
    ok = np.empty(n, bool)
    with _LOCK:
        kernel = table.mod._k_forward_par if n >= PARALLEL_MIN else table.mod._k_forward
        kernel(q, PL, SP, np.asarray(sdir, dtype=np.float64), *table.args, P, ok)
    return P, ok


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
        # a drag's clamp asks for a few points at a time: threads only for many
        kernel = table.mod._k_reach_par if n >= PARALLEL_MIN else table.mod._k_reach
        kernel(P, *table.args, float(thr or 0.0), float(p0), float(p1), _mode(thr, psi),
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
        table.mod._k_reach_grid(ax, ay, az, *table.args, float(thr or 0.0), float(p0), float(p1),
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
        table.mod._k_measures(P, *table.args, float(psi[0]), float(psi[1]), fl, tr, bo)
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
    mod = table.mod
    T = table.T.copy()
    T[:, mod.ST] = -np.inf
    T[:, mod.ST + 1] = np.inf
    T[:, mod.HOME] = 0.0
    q = np.empty((n, 3))
    lohi = np.empty((n, 2))
    flags = np.empty((2, n), bool)
    with _LOCK:
        table.mod._k_cube(P, T, q, lohi, flags)
    return q, lohi[:, 0], lohi[:, 1], flags[0], flags[1]


def singularity(table, P):
    """:func:`workbench.analysis.singularities.singularity_functions`: (detA, detB, leg_ok)."""
    return _singular_with(table, P)


def bisect_singular(table, P0, P1, kind: int, steps: int):
    """:func:`workbench.analysis.singularities.find_crossings` in one kernel call."""
    P0, P1 = _points(P0), _points(P1)
    out = np.empty_like(P0)
    with _LOCK:
        table.mod._k_bisect_singular(P0, P1, int(kind), int(steps), *table.args, out)
    return out


def bisect_line(table, base, axis, h, target, steps, thr=None, psi=None):
    """Refined cut positions ``t`` in (0, h) along ``axis`` (workspace.line_crossings)."""
    base = _points(base)
    t = np.empty(len(base))
    p0, p1 = psi if psi is not None else (0.0, np.inf)
    with _LOCK:
        table.mod._k_bisect_line(base, int(axis), np.ascontiguousarray(h, dtype=np.float64),
                       np.ascontiguousarray(target, dtype=np.bool_), int(steps), *table.args,
                       float(thr or 0.0), float(p0), float(p1), _mode(thr, psi), t)
    return t


def bisect_segments(table, lo, hi, steps, thr=None, psi=None):
    """Bisection of segments from a good end ``lo`` to a bad end ``hi``: new (lo, hi)."""
    lo, hi = _points(lo).copy(), _points(hi).copy()
    p0, p1 = psi if psi is not None else (0.0, np.inf)
    with _LOCK:
        table.mod._k_bisect_segments(lo, hi, int(steps), *table.args, float(thr or 0.0), float(p0),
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
        table.mod._k_verified(C, float(a_lo), float(a_hi), int(steps), _points(unit),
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
    robot.forward_arrays(P)                    # the forward kernel and its parallel twin
    robot.forward_arrays(big)
    singularity(table, P)
    singularity(table, big)
    reachability(table, P, 0.1, (0.5, 2.0))
    reachability(table, big, 0.1, (0.5, 2.0))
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
