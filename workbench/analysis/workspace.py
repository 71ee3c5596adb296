"""Reachable workspace on a 3D grid, its volume, and the largest cube within the psi bounds.

Definitions
-----------
A platform position ``P`` is *reachable* when the inverse geometric model is real, every
actuator is inside its stroke and every passive joint inside its limits
(:meth:`ParallelRobot.within_limits`), and, optionally, ``1/kappa(J_h)`` is above a threshold.

The *velocity transmission factors* are the singular values of ``J_h`` (``v = J_h qdot``,
eq. 1), i.e. the inverses of the singular values of ``J_h^-1`` (eq. 5, 6). The Orthoglide's
design criterion (Chablat & Wenger 2003) asks for all of them in ``[psi_min, psi_max]`` over a
cube; :func:`run_workspace` reports the largest axis-aligned cube whose every point is reachable
and meets that criterion.

Accuracy
--------
* Volume: every grid line (along x, y and z) is cut where reachability changes between two
  nodes; each cut is refined by bisection on the reachability predicate, so every cell edge
  knows its inside fraction exactly (to ``step / 2^bisection_steps``). Per cell, the mean inside
  fraction of its 4 edges along one axis is the exact volume fraction for a planar boundary
  crossing those edges; the three axes are weighted by the square of how many of their edges are
  cut, which picks the axis most normal to the boundary (a stroke limit x = const is then exact
  from the x edges, where a one-axis line integral would see it only to one cell). Plain voxel
  counting and the three one-axis line integrals (their spread) are reported too.
* Cube: a chessboard distance transform of the grid gives the best node-centred cube. The side
  of a cube of centre c is twice the Chebyshev distance to the nearest bad point: with refined
  boundary points (their nearest one found by :func:`workbench.kernels.chebyshev_nearest`, or a
  p = inf KD-tree on the numpy path), densified along radial lines through the faces of the
  current cube, a lattice search moves the centre. Then, from several starts, a pattern search
  over 26 directions with the side found by bisection on a sampled check of the faces (9 x 9
  per face, edges and corners included) polishes it, and the final side is checked with 21 x 21
  samples per face (the interior is covered by the grid nodes). The result is a cube that passed
  the check, not an upper bound.

Both change by far less than 0.5 % when the step is halved (tests/test_workspace.py).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np

from workbench.analysis.contract import Cost, ItemCost
from workbench.errors import Cancelled
from workbench.linalg3 import CHUNK, singular_values3
from workbench.settings import less_than

#: ``psi_min < psi_max`` (the ``check`` of a settings class' ``psi_min`` field)
PSI_ORDERED = less_than("psi_max", "velocity transmission factor bounds [psi_min, psi_max]")

__all__ = ["WorkspaceSettings", "WorkspaceResult", "run_workspace", "default_box", "grid_axes",
           "evaluate_reachable", "reachable_predicate", "largest_cube", "line_crossings",
           "check_cancel"]


@dataclass(frozen=True)
class WorkspaceSettings:
    """Settings of the workspace analysis (study file table ``[analyses.workspace]``)."""

    box: tuple[tuple[float, float], tuple[float, float], tuple[float, float]] | None = field(
        default=None, metadata={
            "doc": "search box [[xmin, xmax], [ymin, ymax], [zmin, zmax]]; 'none' = derived from "
                   "the robot (bounding box of a coarse reachability scan, plus a margin)",
            "unit": "m", "ordered": True})
    step: float = field(default=0.01, metadata={
        "doc": "grid step of the 3D grid", "unit": "m", "positive": True})
    psi_min: float = field(default=0.5, metadata={
        "doc": "smallest allowed velocity transmission factor (singular value of J_h) in the cube",
        "unit": "1", "nonneg": True, "check": PSI_ORDERED})
    psi_max: float = field(default=2.0, metadata={
        "doc": "largest allowed velocity transmission factor (singular value of J_h) in the cube",
        "unit": "1", "positive": True})
    min_inverse_condition: float | None = field(default=None, metadata={
        "doc": "if set, a point belongs to the workspace only if 1/kappa(J_h) is at least this",
        "unit": "1", "min": 0.0, "max": 1.0})
    refine: bool = field(default=True, metadata={
        "doc": "refine the boundary by bisection along grid lines and the cube continuously "
               "(else plain voxel counting and the grid cube)", "unit": ""})
    bisection_steps: int = field(default=12, metadata={
        "doc": "bisection steps per boundary crossing (the crossing is then known to "
               "step / 2^n)", "unit": "", "min": 1, "max": 40})


# --- helpers shared with maps and singularities ---------------------------------------------
def check_cancel(cancel) -> None:
    """Raise :class:`Cancelled` when the ``cancel`` callback says so."""
    if cancel is not None and cancel():
        raise Cancelled("cancelled")


def _report(progress, fraction: float, message: str) -> None:
    if progress is not None:
        progress(float(min(max(fraction, 0.0), 1.0)), message)


def _settings_obj(cls, settings):
    if settings is None:
        return cls()
    if isinstance(settings, dict):
        return cls(**settings)
    return settings


_BOX_CACHE: dict = {}


def _kinematic_key(robot):
    """What reachability depends on (leg types, geometry, placements, strokes, limits, assembly
    criterion), as a hashable value; None when the robot is not built from a description."""
    d = getattr(robot, "description", None)
    if d is None:
        return None
    try:
        return (type(robot).__qualname__, d.kind, tuple(sorted(d.geometry.items())),
                tuple(sorted(d.strokes.items())), tuple(sorted(d.joint_limits.items())),
                tuple((leg.type, leg.label, np.asarray(leg.origin, float).tobytes(),
                       np.asarray(leg.direction, float).tobytes(),
                       np.asarray(leg.first_axis, float).tobytes(),
                       np.asarray(leg.attachment, float).tobytes(),
                       tuple(sorted(leg.params.items()))) for leg in d.legs),
                bool(getattr(robot, "assembly_criterion", True)),
                np.asarray(robot.strokes, float).tobytes())
    except (TypeError, AttributeError):
        return None


def default_box(robot, margin_steps: float = 1.0, resolution: int = 56) -> np.ndarray:
    """A search box holding the whole reachable workspace, derived from the robot.

    Scans a cube of half-size ``robot.reach_radius()`` (largest |stroke| + longest leg reach +
    largest rail offset, from the legs' declared parameter roles) on a coarse grid
    and returns the bounding box of the reachable nodes grown by ``margin_steps`` coarse steps
    (clipped to the scanned cube).

    Returns
    -------
    ndarray, shape (3, 2)
        ``[[xmin, xmax], [ymin, ymax], [zmin, zmax]]`` in m.
    """
    key = _kinematic_key(robot)
    if key is not None:
        key = (key, float(margin_steps), int(resolution))
        hit = _BOX_CACHE.get(key)
        if hit is not None:
            return hit.copy()
    box = _scan_box(robot, margin_steps, resolution)
    if key is not None:
        if len(_BOX_CACHE) > 256:
            _BOX_CACHE.clear()
        _BOX_CACHE[key] = box.copy()
    return box


def _scan_box(robot, margin_steps, resolution):
    R = robot.reach_radius()
    ax = np.linspace(-R, R, resolution)
    h = ax[1] - ax[0]
    P = np.stack(np.meshgrid(ax, ax, ax, indexing="ij"), -1).reshape(-1, 3)
    ok = evaluate_reachable(robot, P)
    if not ok.any():
        return np.array([[-R, R]] * 3)
    pts = P[ok]
    lo = np.maximum(pts.min(0) - margin_steps * h, -R)
    hi = np.minimum(pts.max(0) + margin_steps * h, R)
    return np.stack([lo, hi], -1)


def grid_axes(box, step: float) -> list[np.ndarray]:
    """Node coordinates along x, y, z: the box is covered with a whole number of steps of at most
    ``step`` (each axis keeps its end points exactly).

    Returns
    -------
    list of 3 ndarray
    """
    box = np.asarray(box, float)
    out = []
    for lo, hi in box:
        n = max(int(math.ceil((hi - lo) / step - 1e-9)), 1)
        out.append(np.linspace(lo, hi, n + 1))
    return out


def _grid_points(axes) -> np.ndarray:
    return np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)


def evaluate_reachable(robot, P: np.ndarray, min_inverse_condition: float | None = None,
                       psi: tuple[float, float] | None = None):
    """Reachability (and the psi criterion) at points, in cache-sized chunks.

    Parameters
    ----------
    robot : ParallelRobot
    P : ndarray, shape (N, 3)
    min_inverse_condition : float, optional
        Also require ``1/kappa(J_h) >= min_inverse_condition``.
    psi : (float, float), optional
        If given, also return the mask of reachable points whose velocity transmission factors
        (singular values of J_h) are all within ``[psi_min, psi_max]``.

    Returns
    -------
    reachable : ndarray of bool, shape (N,)
    psi_ok : ndarray of bool, shape (N,), only if ``psi`` is given
    """
    from workbench import kernels

    table = kernels.robot_table(robot)
    if table is not None:
        reach, psi_ok = kernels.reachability(table, P, min_inverse_condition, psi)
        return (reach, psi_ok) if psi is not None else reach
    return _evaluate_reachable_numpy(robot, P, min_inverse_condition, psi)


def _evaluate_reachable_numpy(robot, P, min_inverse_condition=None, psi=None):
    """:func:`evaluate_reachable` with the plain numpy formulas (the kernels' reference)."""
    n = len(P)
    reach = np.empty(n, bool)
    psi_ok = np.empty(n, bool) if psi is not None else None
    need_sv = psi is not None or min_inverse_condition is not None
    for k in range(0, n, CHUNK):
        Pk = P[k:k + CHUNK]
        q, Jinv, ok = robot.solve_ik(Pk)
        ok &= robot.within_limits(Pk, q)["all"]
        if need_sv:
            s = singular_values3(np.where(ok[:, None, None], robot.dimensionless(Jinv),
                                          np.eye(3)))
            if min_inverse_condition is not None:
                with np.errstate(divide="ignore", invalid="ignore"):
                    ok &= s[:, 2] >= min_inverse_condition * s[:, 0]
            if psi is not None:
                # sigma(J_h) = 1 / sigma(J_h^-1): psi_min <= 1/s_max and 1/s_min <= psi_max
                with np.errstate(invalid="ignore"):
                    good = (s[:, 0] * psi[0] <= 1.0) & (s[:, 2] * psi[1] >= 1.0)
                psi_ok[k:k + CHUNK] = ok & good
        reach[k:k + CHUNK] = ok
    return (reach, psi_ok) if psi is not None else reach


class _Predicate:
    """Reachability (or the psi criterion) as a callable; carries what the fused bisection
    kernels need (:func:`line_crossings`, :func:`largest_cube`)."""

    def __init__(self, robot, thr, psi):
        from workbench import kernels

        self.robot, self.thr, self.psi = robot, thr, psi
        self.table = kernels.robot_table(robot)

    def __call__(self, P):
        out = evaluate_reachable(self.robot, P, self.thr, self.psi)
        return out[1] if self.psi is not None else out

    def bisect_line(self, base, axis, h, target, steps):
        from workbench import kernels

        return kernels.bisect_line(self.table, base, axis, h, target, steps, self.thr, self.psi)

    def verified_sides(self, C, a_lo, a_hi, steps, unit, lo_box, hi_box, cap=-np.inf):
        from workbench import kernels

        return kernels.verified_sides(self.table, C, a_lo, a_hi, steps, unit, lo_box, hi_box,
                                      self.thr, self.psi, cap)

    def bisect_segments(self, lo, hi, steps):
        from workbench import kernels

        return kernels.bisect_segments(self.table, lo, hi, steps, self.thr, self.psi)


def reachable_predicate(robot, settings: WorkspaceSettings, which: str = "reachable"):
    """``f(P (N, 3)) -> bool (N,)``: reachability or the cube criterion ('psi')."""
    thr = settings.min_inverse_condition
    psi = (settings.psi_min, settings.psi_max) if which == "psi" else None
    return _Predicate(robot, thr, psi)


def _kernel_of(predicate):
    """The predicate's fused bisection, when it has one."""
    return predicate if getattr(predicate, "table", None) is not None else None


def line_crossings(F: np.ndarray, axes, axis: int, predicate, steps: int):
    """Cuts of the grid lines along ``axis`` where ``F`` changes, refined by bisection.

    Parameters
    ----------
    F : ndarray of bool, shape (nx, ny, nz)
    axes : list of 3 ndarray
    axis : int
    predicate : callable, (M, 3) -> bool (M,)
    steps : int
        Bisection steps.

    Returns
    -------
    idx : ndarray of int, shape (M, 3)
        Grid index of the lower node of each cut segment.
    t : ndarray, shape (M,)
        Position of the cut from the lower node, in (0, h_axis).
    points : ndarray, shape (M, 3)
        The refined boundary points.
    lower_inside : ndarray of bool, shape (M,)
        Whether the lower node is inside.
    """
    a = np.moveaxis(F, axis, -1)
    cut = a[..., :-1] != a[..., 1:]
    idx = np.argwhere(cut)                     # indices in the moved layout
    # back to (i, j, k) order
    order = list(range(3))
    moved = order[:axis] + order[axis + 1:] + [axis]
    ijk = np.empty_like(idx)
    ijk[:, moved] = idx
    lower_inside = F[tuple(ijk.T)]
    base = np.stack([axes[d][ijk[:, d]] for d in range(3)], -1) if len(ijk) else np.zeros((0, 3))
    h = np.diff(axes[axis])[ijk[:, axis]] if len(ijk) else np.zeros(0)
    fast = _kernel_of(predicate)
    if fast is not None and len(ijk):
        t = fast.bisect_line(base, axis, h, lower_inside, steps)
        pts = base.copy()
        pts[:, axis] += t
        return ijk, t, pts, lower_inside
    lo = np.zeros(len(ijk))
    hi = h.copy()
    for _ in range(steps if len(ijk) else 0):
        mid = 0.5 * (lo + hi)
        Pm = base.copy()
        Pm[:, axis] += mid
        same = predicate(Pm) == lower_inside
        lo = np.where(same, mid, lo)
        hi = np.where(same, hi, mid)
    t = 0.5 * (lo + hi)
    pts = base.copy()
    pts[:, axis] += t
    return ijk, t, pts, lower_inside


def _trapezoid_weights(x: np.ndarray) -> np.ndarray:
    w = np.empty_like(x)
    if len(x) == 1:
        return np.ones(1)
    d = np.diff(x)
    w[0] = 0.5 * d[0]
    w[-1] = 0.5 * d[-1]
    w[1:-1] = 0.5 * (d[:-1] + d[1:])
    return w


def _line_volume(F, axes, axis, crossings) -> float:
    """Volume from the reachable lengths of the lines along ``axis`` (trapezoid over the others)."""
    a = np.moveaxis(F, axis, -1)
    h = np.diff(axes[axis])
    full = (a[..., :-1] & a[..., 1:]).astype(float) @ h          # (.., ..) lengths, both in
    ijk, t, _, lower_inside = crossings
    part = np.where(lower_inside, t, h[ijk[:, axis]] - t)
    others = [d for d in range(3) if d != axis]
    np.add.at(full, (ijk[:, others[0]], ijk[:, others[1]]), part)
    w0 = _trapezoid_weights(axes[others[0]])
    w1 = _trapezoid_weights(axes[others[1]])
    return float(w0 @ full @ w1)


def _edge_fractions(F, axes, axis, crossings):
    """Inside fraction of every grid edge along ``axis`` and whether it is cut.

    Returns
    -------
    frac : ndarray, shape of ``F`` with ``axis`` one shorter
    cut : ndarray of bool, same shape
    """
    lo = np.take(F, np.arange(F.shape[axis] - 1), axis=axis)
    hi = np.take(F, np.arange(1, F.shape[axis]), axis=axis)
    frac = (lo & hi).astype(float)
    cut = lo != hi
    ijk, t, _, lower_inside = crossings
    h = np.diff(axes[axis])[ijk[:, axis]]
    frac[tuple(ijk.T)] = np.where(lower_inside, t, h - t) / h
    return frac, cut


def _cell_volume(F, axes, crossings) -> float:
    """Volume from the refined cuts of the 12 edges of every cell.

    For each cell and direction ``d``, the mean inside fraction of its 4 edges along ``d`` is the
    exact volume fraction when the boundary is a plane cutting those 4 edges; per cell the
    directions are weighted by the square of how many of their 4 edges are cut, which selects
    the direction most normal to the boundary (a face perpendicular to x is exact from the x
    edges, while the y and z edges would only see it to one cell).
    """
    num = 0.0
    den = 0.0
    for axis in range(3):
        frac, cut = _edge_fractions(F, axes, axis, crossings[axis])
        others = [d for d in range(3) if d != axis]
        f4 = 0.0
        c4 = 0
        for a0 in (slice(None, -1), slice(1, None)):
            for a1 in (slice(None, -1), slice(1, None)):
                sl = [slice(None)] * 3
                sl[others[0]] = a0
                sl[others[1]] = a1
                f4 = f4 + frac[tuple(sl)]
                c4 = c4 + cut[tuple(sl)].astype(np.int8)
        w = c4.astype(float) ** 2
        num = num + w * (0.25 * f4)
        den = den + w
        if axis == 0:
            plain = 0.25 * f4               # cells without cuts: every edge fraction is 0 or 1
    fc = np.where(den > 0, num / np.where(den > 0, den, 1.0), plain)
    cell = np.multiply.outer(np.multiply.outer(np.diff(axes[0]), np.diff(axes[1])),
                             np.diff(axes[2]))
    return float(np.sum(fc * cell))


# --- largest cube -----------------------------------------------------------------------------
def _face_grid(m: int) -> tuple[np.ndarray, np.ndarray]:
    """Unit face points and outward normals of the cube [-1/2, 1/2]^3: (6 m^2, 3) each."""
    u = np.linspace(-0.5, 0.5, m)
    U, V = (x.ravel() for x in np.meshgrid(u, u, indexing="ij"))
    pts, nrm = [], []
    for d in range(3):
        o = [e for e in range(3) if e != d]
        for sgn in (-1.0, 1.0):
            f = np.empty((len(U), 3))
            f[:, d] = 0.5 * sgn
            f[:, o[0]] = U
            f[:, o[1]] = V
            n = np.zeros((len(U), 3))
            n[:, d] = sgn
            pts.append(f)
            nrm.append(n)
    return np.concatenate(pts), np.concatenate(nrm)


def largest_cube(good: np.ndarray, axes, predicate=None, refine: bool = True,
                 boundary: np.ndarray | None = None, m: int = 31, steps: int = 12,
                 iterations: int = 2, verify_delta: float = 0.125):
    """Largest axis-aligned cube inside the set where ``good`` holds (and inside the grid box).

    See the module docstring: distance-transform start, Chebyshev-distance lattice search with
    densified boundary samples, then a verified multi-start pattern search and a final denser
    check. Every returned cube passed the face check with ``predicate``.

    Parameters
    ----------
    good : ndarray of bool, shape (nx, ny, nz)
        The criterion on the grid nodes (uniform steps per axis).
    axes : list of 3 ndarray
    predicate : callable, optional
        ``f(P (M, 3)) -> bool (M,)``, the same criterion at arbitrary points.
    refine : bool
    boundary : ndarray, shape (K, 3), optional
        Boundary points of the good set (computed when not given).

    Returns
    -------
    side : float
        m (0 when no node is good).
    centre : ndarray, shape (3,)
        m (NaN when no node is good).
    side_grid : float
        Side of the best node-centred cube whose nodes are all good.
    """
    from scipy import ndimage

    h = np.array([ax[1] - ax[0] if len(ax) > 1 else np.inf for ax in axes])
    hmin = float(np.min(h))
    if not good.any():
        return 0.0, np.full(3, np.nan), 0.0
    padded = np.pad(good, 1, constant_values=False)
    dist = ndimage.distance_transform_cdt(padded, metric="chessboard")[1:-1, 1:-1, 1:-1]
    r = dist.max() - 1
    cands = np.argwhere(dist == dist.max())
    centres = np.stack([[axes[d][c[d]] for d in range(3)] for c in cands]).astype(float)
    side_grid = 2.0 * r * hmin
    centre = centres[np.argmin(np.linalg.norm(centres - centres.mean(0), axis=1))]
    if not refine or predicate is None:
        return side_grid, centre, side_grid

    lo_box = np.array([ax[0] for ax in axes])
    hi_box = np.array([ax[-1] for ax in axes])
    if boundary is None:
        # a seed for the KD-tree only (the samples near the cube are densified below): cuts to
        # h/64 are plenty
        boundary = np.concatenate([line_crossings(good, axes, a, predicate, 6)[2]
                                   for a in range(3)])
    # bad nodes next to good ones are valid (conservative) samples too
    bad_near = ~good & (ndimage.binary_dilation(good, iterations=1))
    Pbad = np.stack([axes[d][i] for d, i in enumerate(np.nonzero(bad_near))], -1)
    samples = np.concatenate([boundary.reshape(-1, 3), Pbad])
    unit = np.unique(np.round(_face_grid(m)[0], 12), axis=0)
    off = np.stack(np.meshgrid(*([np.arange(-2, 3)] * 3), indexing="ij"), -1).reshape(-1, 3)

    from workbench import kernels

    def side_of(C, tree):
        # ``tree``: the sample points limiting the cube (None: none); the Chebyshev distance to
        # the nearest one by brute force in a kernel (the value a p = inf KD-tree query gives,
        # without building trees; the samples near a cube are nearly equidistant from its
        # centre, where a tree prunes badly)
        if tree is None:
            d = np.full(len(C), np.inf)
        elif kernels.enabled():
            d = kernels.chebyshev_nearest(C, tree)
        else:
            from scipy.spatial import cKDTree       # the reference (kernels.disabled())

            d = cKDTree(tree).query(C, p=np.inf, workers=-1)[0]
        dbox = np.minimum(C - lo_box, hi_box - C).min(axis=1)
        return 2.0 * np.maximum(np.minimum(d, dbox), 0.0)

    best_c = centre
    best_a = 0.0
    def near_tree(c, a):
        """The samples that can limit cubes near (c, a): a shell of 8 steps."""
        if not len(samples):
            return None
        d = np.max(np.abs(samples - c), axis=1)
        keep = (d <= 0.5 * a + 8.0 * hmin) & (d >= 0.5 * a - 8.0 * hmin)
        return np.ascontiguousarray(samples[keep]) if keep.any() else None

    for _ in range(iterations):
        full = samples if len(samples) else None
        best_a = float(side_of(best_c[None], full)[0]) * float(predicate(best_c[None])[0])
        tree_c = best_c
        tree = near_tree(best_c, best_a)
        delta = 2.0 * hmin
        while delta > hmin / 128:
            if np.max(np.abs(best_c - tree_c)) > 2.0 * hmin:
                tree_c = best_c
                tree = near_tree(best_c, best_a)
            C = best_c + delta * off
            a = side_of(C, tree) * predicate(C)
            k = int(np.argmax(a))
            if a[k] > best_a * (1 + 1e-12):
                best_a, best_c = float(a[k]), C[k]
            else:
                delta *= 0.5
        # densify: boundary along radial lines from the centre through an m x m grid on each
        # face, from 2 steps inside to 2 steps outside (radial, so that a cut found near an
        # edge or a corner lies strictly inside the cube in the Chebyshev metric)
        half = max(0.5 * best_a, hmin)
        lam_in = max(0.5, 1.0 - 2.0 * hmin / half)
        lam_out = 1.0 + 2.0 * hmin / half
        ray = best_a * unit if best_a > 0 else 2 * hmin * unit
        inner = best_c + lam_in * ray
        outer = best_c + lam_out * ray
        gi, go = predicate(inner), predicate(outer)
        new = [inner[~gi]]                     # bad points inside the cube: the cube must shrink
        cutm = gi & ~go
        lo_p, hi_p = inner[cutm], outer[cutm]
        fast = _kernel_of(predicate)
        if fast is not None:
            lo_p, hi_p = fast.bisect_segments(lo_p, hi_p, steps)
        for _ in range(0 if fast is not None else steps):
            mid = 0.5 * (lo_p + hi_p)
            g = predicate(mid)
            lo_p = np.where(g[:, None], mid, lo_p)
            hi_p = np.where(g[:, None], hi_p, mid)
        new.append(hi_p)
        # grid nodes inside the cube must all be good
        inside_nodes = [(ax >= best_c[d] - 0.5 * best_a) & (ax <= best_c[d] + 0.5 * best_a)
                        for d, ax in enumerate(axes)]
        sub = ~good[np.ix_(*inside_nodes)]
        if sub.any():
            idx = np.nonzero(sub)
            new.append(np.stack([axes[d][np.nonzero(inside_nodes[d])[0][idx[d]]]
                                 for d in range(3)], -1))
        new = np.concatenate(new)
        if not len(new):
            break
        samples = np.concatenate([samples, new])
        prev = best_a
        tree = samples
        if abs(float(side_of(best_c[None], tree)[0]) - prev) <= 1e-9 * max(prev, 1e-12) \
                and not (~gi).any():
            break
    # verified stage: for a centre, the side is found by bisection on the check of an
    # m_v x m_v sample of every face (edges and corners included), and the centre is moved by
    # a pattern search over the 26 neighbour directions (the side has sharp ridges: along the
    # Orthoglide's diagonal it falls with slope 2, across it with slope 0.2, and the edge
    # directions (1, -1, 0) are needed to climb across); every cube it returns passed the check
    # The search samples 9 x 9 points per face; the result is checked with 21 x 21 at the end.
    unit_s = np.unique(np.round(_face_grid(9)[0], 12), axis=0)     # edges and corners once
    unit_f = np.unique(np.round(_face_grid(21)[0], 12), axis=0)
    g26 = np.stack(np.meshgrid([-1, 0, 1], [-1, 0, 1], [-1, 0, 1], indexing="ij"), -1)
    g26 = g26.reshape(-1, 3)
    g26 = g26[np.any(g26 != 0, axis=1)].astype(float)
    dirs = g26 / np.linalg.norm(g26, axis=1)[:, None]

    def faces_good(C, a, unit_v):
        pts = C[:, None, :] + a[:, None, None] * unit_v[None]
        inside = np.all((pts >= lo_box - 1e-12) & (pts <= hi_box + 1e-12), axis=-1)
        g = predicate(pts.reshape(-1, 3)).reshape(inside.shape) & inside
        return g.all(axis=1)

    fast = _kernel_of(predicate)

    def verified(C, a_lo, a_hi, n, unit_v=unit_s, cap=-np.inf):
        # cap: only sides above it matter to the caller (the kernel may stop a centre early
        # with some side <= cap; the numpy reference bisects every centre to the end)
        if fast is not None:
            return fast.verified_sides(C, a_lo, a_hi, n, unit_v, lo_box, hi_box, cap)
        lo = np.full(len(C), a_lo)
        hi = np.full(len(C), a_hi)
        ok_lo = faces_good(C, lo, unit_v)
        lo = np.where(ok_lo, lo, 0.0)
        for _ in range(n):
            mid = 0.5 * (lo + hi)
            g = faces_good(C, mid, unit_v)
            lo = np.where(g, mid, lo)
            hi = np.where(g, hi, mid)
        return lo

    def search(c, a_best, delta, delta_end):
        last = -1
        while delta > delta_end:
            C = c + delta * dirs
            cap = a_best * (1 + 1e-9)
            a = verified(C, max(a_best - 2 * delta, 0.0), a_best + 2 * delta, 5, cap=cap)
            k = int(np.argmax(a))
            if a[k] > cap:
                a_best, c = float(a[k]), C[k]
                # a climb (two polls in a row gained along one direction): a pattern move on
                # along it, one centre at a time and with doubling steps while the side grows
                # (the 3PRRR's ridge from its distance-transform start took 80 polls of 26
                # centres at one step). A move by ``step`` changes the side by at most 2 step
                # (the cube at c holds the cube of side a - 2 step at c + step d,
                # |d|_inf <= 1): the window; the bisection keeps the poll's resolution
                step, n = 2.0 * delta, 6
                climb, last = k == last, k
                while climb and step <= 64.0 * delta:
                    c2 = c + step * dirs[k]
                    cap2 = a_best * (1 + 1e-9)
                    a2 = float(verified(c2[None], max(a_best - 2 * step, 0.0),
                                        a_best + 2 * step, n, cap=cap2)[0])
                    if not a2 > cap2:
                        break
                    a_best, c = a2, c2
                    step, n = 2.0 * step, n + 1
            else:
                delta *= 0.5
                last = -1
        return a_best, c, delta

    # several starts (the side has local maxima off the ridge): the KD-tree optimum, the
    # distance-transform centre and the centre of the tied distance-transform maxima, each
    # searched down to h/16; the best one is then refined to h/128
    results = []
    for c in (best_c, centre, centres.mean(0)):
        c = np.asarray(c, float)
        if any(np.max(np.abs(c - r[1])) < hmin / 8 for r in results):
            continue
        a0 = float(verified(c[None], 0.0, max(best_a, side_grid) * 1.02 + hmin, 20)[0])
        results.append(search(c, a0, verify_delta * hmin, hmin / 16))
    best_a, best_c, delta = max(results, key=lambda r: r[0])
    best_a, best_c, _ = search(best_c, best_a, delta, hmin / 128)
    # final check of the chosen cube with the denser face sample
    best_a = float(verified(best_c[None], 0.97 * best_a, best_a, 12, unit_f)[0])
    return float(best_a), np.asarray(best_c, float), side_grid


# --- result -----------------------------------------------------------------------------------
@dataclass
class WorkspaceResult:
    """Workspace of one robot.

    Attributes
    ----------
    axes : list of 3 ndarray
        Grid node coordinates (m).
    reachable : ndarray of bool, shape (nx, ny, nz)
    psi_ok : ndarray of bool, shape (nx, ny, nz)
        Reachable and all velocity transmission factors within ``[psi_min, psi_max]``.
    boundary_points : ndarray, shape (M, 3)
        Refined boundary points (cuts of the grid lines), m.
    volume : float
        m^3 (refined; equals ``volume_voxels`` when ``refine`` is off).
    volume_voxels : float
        Node count times the cell volume, m^3.
    volume_spread : float
        Largest difference between the x, y and z line estimates, m^3 (an error estimate).
    volume_psi : float
        Voxel volume of the nodes meeting the psi bounds, m^3.
    bbox : ndarray, shape (3, 2)
        Bounding box of the reachable set (nodes and refined boundary points), m.
    cube_side, cube_centre, cube_side_grid :
        Largest cube within the psi bounds (m), its centre (3,), the grid estimate.
    settings : dict
    """

    axes: list
    reachable: np.ndarray
    psi_ok: np.ndarray
    boundary_points: np.ndarray
    volume: float
    volume_voxels: float
    volume_spread: float
    volume_psi: float
    bbox: np.ndarray
    cube_side: float
    cube_centre: np.ndarray
    cube_side_grid: float
    settings: dict = field(default_factory=dict)
    timing: dict = field(default_factory=dict)

    @property
    def box(self) -> np.ndarray:
        return np.array([[ax[0], ax[-1]] for ax in self.axes])

    def scalars(self) -> dict:
        n = int(np.prod(self.reachable.shape))
        return json_plain({
            "volume": float(self.volume),
            "volume_voxels": float(self.volume_voxels),
            "volume_spread": float(self.volume_spread),
            "volume_psi": float(self.volume_psi),
            "bounding_box": {"min": [float(v) for v in self.bbox[:, 0]],
                             "max": [float(v) for v in self.bbox[:, 1]]},
            "cube": {"side": float(self.cube_side),
                     "centre": [float(v) for v in self.cube_centre],
                     "side_grid": float(self.cube_side_grid)},
            "grid": {"box": [[float(a), float(b)] for a, b in self.box],
                     "shape": [int(s) for s in self.reachable.shape],
                     "points": n,
                     "reachable_points": int(self.reachable.sum())},
            "settings": json_plain(self.settings),
            "timing": {k: float(v) for k, v in self.timing.items()},
        })

    def arrays(self) -> dict:
        return {"x": self.axes[0], "y": self.axes[1], "z": self.axes[2],
                "reachable": self.reachable, "psi_ok": self.psi_ok,
                "boundary_points": self.boundary_points}

    @classmethod
    def from_saved(cls, scalars: dict, arrays: dict) -> "WorkspaceResult":
        bb = scalars["bounding_box"]
        return cls(axes=[np.asarray(arrays[k], float) for k in ("x", "y", "z")],
                   reachable=np.asarray(arrays["reachable"], bool),
                   psi_ok=np.asarray(arrays["psi_ok"], bool),
                   boundary_points=np.asarray(arrays["boundary_points"], float).reshape(-1, 3),
                   volume=_f(scalars["volume"]), volume_voxels=_f(scalars["volume_voxels"]),
                   volume_spread=_f(scalars.get("volume_spread"), 0.0),
                   volume_psi=_f(scalars.get("volume_psi"), 0.0),
                   bbox=np.array(np.stack([bb["min"], bb["max"]], -1), dtype=float),
                   cube_side=_f(scalars["cube"]["side"]),
                   cube_centre=np.array(scalars["cube"]["centre"], dtype=float),
                   cube_side_grid=_f(scalars["cube"].get("side_grid", scalars["cube"]["side"])),
                   settings=dict(scalars.get("settings", {})),
                   timing=dict(scalars.get("timing", {})))


def json_plain(v):
    """JSON-ready copy: numpy scalars to Python, arrays to lists, NaN and inf to None (the
    scalars of a result, as results.json stores them)."""
    if isinstance(v, dict):
        return {k: json_plain(x) for k, x in v.items()}
    if isinstance(v, (list, tuple, np.ndarray)):
        return [json_plain(x) for x in v]
    if isinstance(v, (bool, np.bool_)):
        return bool(v)
    if isinstance(v, (np.floating, float)):
        return float(v) if math.isfinite(v) else None
    if isinstance(v, (np.integer, int)):
        return int(v)
    return v


def _f(v, default=float("nan")) -> float:
    """A saved float back (None stands for NaN)."""
    return default if v is None else float(v)


# --- the analysis -------------------------------------------------------------------------------
def run_workspace(robot, settings: WorkspaceSettings | None = None, progress=None,
                  cancel=None) -> WorkspaceResult:
    """Reachable workspace, volume, bounding box and largest cube within the psi bounds.

    Parameters
    ----------
    robot : ParallelRobot
    settings : WorkspaceSettings, optional
    progress : callable(fraction, message), optional
        Called after every chunk of the grid and every refinement stage.
    cancel : callable() -> bool, optional
        Checked between chunks; raises :class:`workbench.errors.Cancelled`.

    Returns
    -------
    WorkspaceResult
    """
    import time

    s = _settings_obj(WorkspaceSettings, settings)
    t0 = time.perf_counter()
    check_cancel(cancel)
    box = np.asarray(s.box, float) if s.box is not None else default_box(robot)
    axes = grid_axes(box, s.step)
    shape = tuple(len(a) for a in axes)
    n = int(np.prod(shape))
    psi = (s.psi_min, s.psi_max)
    from workbench import kernels

    table = kernels.robot_table(robot)
    if table is not None:
        # fused kernel straight on the grid axes (no (N, 3) array of points), in slabs of x
        F = np.empty(shape, bool)
        G = np.empty(shape, bool)
        slab = max(1, (CHUNK * 8) // max(shape[1] * shape[2], 1))
        for i in range(0, shape[0], slab):
            check_cancel(cancel)
            F[i:i + slab], G[i:i + slab] = kernels.reachability_grid(
                table, [axes[0][i:i + slab], axes[1], axes[2]], s.min_inverse_condition, psi)
            done = min(i + slab, shape[0]) * shape[1] * shape[2]
            _report(progress, 0.6 * done / n, f"workspace grid {done}/{n}")
    else:
        P = _grid_points(axes)
        reach = np.empty(n, bool)
        psi_ok = np.empty(n, bool)
        chunk = max(CHUNK * 8, shape[1] * shape[2])
        for k in range(0, n, chunk):
            check_cancel(cancel)
            reach[k:k + chunk], psi_ok[k:k + chunk] = evaluate_reachable(
                robot, P[k:k + chunk], s.min_inverse_condition, psi)
            _report(progress, 0.6 * min(k + chunk, n) / n,
                    f"workspace grid {min(k + chunk, n)}/{n}")
        del P
        F = reach.reshape(shape)
        G = psi_ok.reshape(shape)
    t_grid = time.perf_counter()
    cell = float(np.prod([a[1] - a[0] for a in axes]))
    volume_voxels = float(np.count_nonzero(F)) * cell
    volume_psi = float(np.count_nonzero(G)) * cell
    # bounding box of the reachable nodes, from the grid lines that hold one
    if F.any():
        bbox = np.empty((3, 2))
        for d in range(3):
            idx = np.flatnonzero(F.any(axis=tuple(e for e in range(3) if e != d)))
            bbox[d] = axes[d][idx[0]], axes[d][idx[-1]]
    else:
        bbox = np.full((3, 2), np.nan)
    boundary = np.zeros((0, 3))
    volume, spread = volume_voxels, 0.0
    if s.refine and F.any():
        pred = reachable_predicate(robot, s)
        vols, pts_all, crs = [], [], []
        for axis in range(3):
            check_cancel(cancel)
            cr = line_crossings(F, axes, axis, pred, s.bisection_steps)
            crs.append(cr)
            vols.append(_line_volume(F, axes, axis, cr))
            pts_all.append(cr[2])
            _report(progress, 0.6 + 0.1 * (axis + 1), f"boundary refinement along {'xyz'[axis]}")
        volume = _cell_volume(F, axes, crs)
        spread = float(np.max(vols) - np.min(vols))
        boundary = np.concatenate(pts_all)
        if len(boundary):
            bbox = np.stack([np.minimum(bbox[:, 0], boundary.min(0)),
                             np.maximum(bbox[:, 1], boundary.max(0))], -1)
    t_vol = time.perf_counter()
    check_cancel(cancel)
    side, centre, side_grid = largest_cube(G, axes, reachable_predicate(robot, s, "psi"),
                                           refine=s.refine, steps=s.bisection_steps)
    t_cube = time.perf_counter()
    _report(progress, 1.0, "workspace done")
    sd = asdict(s)
    sd["box"] = box.tolist()
    return WorkspaceResult(axes=axes, reachable=F, psi_ok=G, boundary_points=boundary,
                           volume=volume, volume_voxels=volume_voxels, volume_spread=spread,
                           volume_psi=volume_psi, bbox=bbox, cube_side=side,
                           cube_centre=np.asarray(centre, float), cube_side_grid=side_grid,
                           settings=sd,
                           timing={"grid": t_grid - t0, "refine": t_vol - t_grid,
                                   "cube": t_cube - t_vol, "total": t_cube - t0})


# --- analysis protocol (workbench.analysis.contract) ----------------------------------------
def declare_workspace(result: WorkspaceResult, settings=None):
    """Scalars and arrays of a :class:`WorkspaceResult` (see :mod:`workbench.analysis.contract`)."""
    from workbench.analysis.contract import AXES, Array, Declared, Scalar

    return Declared(
        scalars=(
            Scalar("volume", "m^3", "reachable workspace volume (boundary refined)", "higher",
                   summary=True),
            Scalar("volume_voxels", "m^3", "reachable volume from the voxel count"),
            Scalar("volume_spread", "m^3", "spread of the x, y and z line estimates of the volume"),
            Scalar("volume_psi", "m^3", "voxel volume within the ψ bounds", "higher"),
            Scalar("cube.side", "m", "side of the largest cube within the ψ bounds", "higher",
                   summary=True),
            Scalar("cube.side_grid", "m", "side of that cube on the grid (before refinement)"),
            Scalar("cube.centre", "m", "centre of the largest cube", components=AXES),
            Scalar("bounding_box.min", "m", "bounding box of the workspace, lower corner",
                   components=AXES),
            Scalar("bounding_box.max", "m", "bounding box of the workspace, upper corner",
                   components=AXES),
            Scalar("grid.points", "1", "grid nodes"),
            Scalar("grid.reachable_points", "1", "reachable grid nodes"),
        ),
        arrays=(
            Array("x", ("nx",), "m", "grid node x"),
            Array("y", ("ny",), "m", "grid node y"),
            Array("z", ("nz",), "m", "grid node z"),
            Array("reachable", ("nx", "ny", "nz"), "bool", "node reachable"),
            Array("psi_ok", ("nx", "ny", "nz"), "bool", "node reachable and within the ψ bounds"),
            Array("boundary_points", ("M", 3), "m", "boundary points refined by bisection",
                  columns=AXES),
        ))


def _run_protocol(robot, settings, inputs, progress=None, cancel=None) -> WorkspaceResult:
    return run_workspace(robot, settings, progress, cancel)


# --- cost (workbench.analysis.contract.Cost) ----------------------------------------------------
#: One grid node of the workspace search (measured: ItemCost).
COST_PER_NODE = ItemCost(kept=40.0, peak=120.0, seconds=1.2e-5)


def grid_node_count(extents, step: float) -> float:
    """Nodes of the grid :func:`grid_axes` lays over a box of these side lengths (m)."""
    n = 1.0
    for e in extents:
        n *= max(math.ceil(e / step - 1e-9), 1) + 1.0
    return n


def grid_nodes(settings: WorkspaceSettings, robot) -> float:
    """Nodes of the workspace grid of ``settings`` for ``robot``: of its ``box``, or of the
    scanned cube, or (when that one would be large) of :func:`default_box`."""
    step = float(settings.step)
    if settings.box is not None:
        return grid_node_count([float(hi - lo) for lo, hi in settings.box], step)
    # cheap upper bound first (the scanned cube); the derived box only when it matters
    n = grid_node_count([2 * robot.reach_radius()] * 3, step)
    if n * COST_PER_NODE.peak > 2e8:
        n = grid_node_count([float(hi - lo) for lo, hi in default_box(robot)], step)
    return n


def _cost(robot, settings, needs) -> list[Cost]:
    return [Cost("analyses.workspace.step", grid_nodes(settings, robot), "grid nodes",
                 COST_PER_NODE)]


def _analysis():
    from workbench.analysis.contract import Analysis

    return Analysis("workspace", WorkspaceSettings, (), _run_protocol, declare_workspace,
                    WorkspaceResult, "reachable workspace on a 3D grid, volume, largest cube "
                    "within the psi bounds",
                    imports=("scipy.ndimage",), cost=_cost)


ANALYSIS = _analysis()
