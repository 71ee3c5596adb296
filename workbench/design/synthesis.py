"""Dimensional synthesis from a prescribed cubic workspace and velocity transmission bounds.

Given a cube (side ``a``, optionally its centre) and bounds ``[psi_min, psi_max]`` on the
velocity transmission factors (the singular values of J_h, ``v = J_h qdot``), find the leg
length(s) of an architecture such that the whole cube is reachable with every transmission
factor within bounds, the leg length as small as possible, then the actuator strokes that cover
the cube exactly.

Two paths, both ending with the same verification on a fine grid of the cube:

* **closed form** (Orthoglide, three equal legs, free centre): Chablat & Wenger (2003). Along the
  main diagonal ``P = t (1, 1, 1)`` with ``S = sqrt(L^2 - 2 t^2)`` the IGM (eq. 3) gives
  ``J_h^-1 = (1 + t/S) I - (t/S) 1 1^T``, symmetric, with eigenvalues ``1 - 2 t/S`` (along
  ``(1, 1, 1)``) and ``1 + t/S`` (twice); the transmission factors are their inverses. The
  psi bounds first fail on this diagonal, at ``t/S = r2`` on the positive side and
  ``t/S = -r1`` on the negative side, with ::

      r2 = min((1 - 1/psi_max) / 2, 1/psi_min - 1)
      r1 = min((1/psi_min - 1) / 2, 1 - 1/psi_max)

  and ``t = L r / sqrt(1 + 2 r^2)``. For [0.5, 2]: corners at ``-L/sqrt(6)`` and
  ``L/sqrt(18)``, so ``a = L (1/sqrt(6) + 1/sqrt(18))`` and ``L = 310.6 mm`` for ``a = 0.2 m``.
  The actuator coordinate ``q_i = x_i + sqrt(L^2 - x_j^2 - x_k^2) + l7`` grows with ``x_i``;
  over the cube ``[t1, t2]^3`` its extremes are ``t1 + sqrt(L^2 - 2 m^2) + l7`` with
  ``m = max(|t1|, |t2|)`` and ``t2 + L + l7`` (when the cube contains 0 in each coordinate).
* **numerical** (every architecture, or a prescribed centre): a homothety about the base frame
  origin scales every length of the robot file's geometry (kinds ``length``, ``number``,
  ``nonneg``) by ``s``; J_h is dimensionless, so the psi region scales by ``s`` and the largest
  psi cube side with it. With a free centre ``s = a / a0`` where ``a0`` is the largest psi cube
  of the base geometry (strokes released, :func:`workbench.analysis.workspace.run_workspace`);
  with a prescribed centre the smallest ``s`` whose cube passes a grid check is found by
  bracketing and bisection. With a free centre, when the verification lattice (passive joint
  limits and psi bounds, strokes released) does not hold the scaled cube, which happens where
  the psi region's boundary is curved (the elbow limits of PRRR legs), ``s`` grows about the
  same relative centre until it does, then is bisected to 1e-6. The strokes are the extremes of the IGM over a grid of the cube,
  polished by a bounded minimisation.

The verification evaluates reachability (IGM, strokes, passive joint limits) and the psi bounds
at every node of a ``grid``^3 lattice and a denser lattice of each face, with a relative slack
of 1e-7 on psi and 1e-9 m on the strokes (the optimum touches both bounds exactly). When the
closed form's cube fails this check (the psi bounds then bind off the diagonal) the ``auto``
method falls back to the numerical path.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from workbench.errors import InputError

#: geometry kinds that are lengths in metres (scaled by the homothety)
LENGTH_KINDS = ("length", "number", "nonneg")
#: relative slack on the psi bounds: the optimum touches them, and the closed-form singular
#: values (workbench.linalg3) lose about sqrt(eps) ~ 1e-8 where two singular values coincide,
#: as they do on the main diagonal
PSI_SLACK = 1e-7
STROKE_SLACK = 1e-9


@dataclass
class SynthesisResult:
    """What :func:`synthesize` returns (``to_json()`` is what the CLI prints)."""

    robot: str
    kind: str
    method: str
    geometry: dict
    strokes: dict
    cube_side: float
    cube_centre: np.ndarray
    psi_range: tuple[float, float]
    verification: dict
    description: object = field(repr=False, default=None)
    seconds: float = 0.0
    #: the unit of each actuator's stroke (SI: m, or rad for a rotary actuator)
    stroke_units: tuple = ("m", "m", "m")

    def to_json(self) -> dict:
        return {
            "robot": self.robot, "kind": self.kind, "method": self.method,
            "geometry": {k: float(v) for k, v in self.geometry.items()},
            "strokes": {k: [float(a), float(b)] for k, (a, b) in self.strokes.items()},
            "stroke_lengths": {k: float(b - a) for k, (a, b) in self.strokes.items()},
            "units": {"geometry": "m", "strokes": dict(zip(self.strokes, self.stroke_units)),
                      "cube": "m", "psi_range": "1"},
            "cube": {"side": float(self.cube_side),
                     "centre": [float(v) for v in self.cube_centre]},
            "psi_range": [float(self.psi_range[0]), float(self.psi_range[1])],
            "verification": self.verification,
            "seconds": round(self.seconds, 4),
        }


# --- closed form ---------------------------------------------------------------------------
def orthoglide_diagonal_bounds(psi_min: float, psi_max: float) -> tuple[float, float]:
    """``(a1, a2)`` with the critical diagonal points at ``-a1 L`` and ``a2 L`` (see module doc).

    For [0.5, 2]: ``a1 = 1/sqrt(6)``, ``a2 = 1/sqrt(18)``.
    """
    r2 = min((1.0 - 1.0 / psi_max) / 2.0, 1.0 / psi_min - 1.0)
    r1 = min((1.0 / psi_min - 1.0) / 2.0, 1.0 - 1.0 / psi_max)
    return r1 / math.sqrt(1 + 2 * r1 * r1), r2 / math.sqrt(1 + 2 * r2 * r2)


def orthoglide_closed_form(side: float, psi_min: float, psi_max: float, l7: float = 0.0):
    """Leg length, cube centre and strokes of the Orthoglide for a cube of side ``side``.

    Returns
    -------
    L : float
    centre : ndarray, shape (3,)
    stroke : (float, float)
        ``[q_min, q_max]`` of every actuator (the same by symmetry), m.
    """
    a1, a2 = orthoglide_diagonal_bounds(psi_min, psi_max)
    L = side / (a1 + a2)
    t1, t2 = -a1 * L, a2 * L
    m = max(abs(t1), abs(t2))
    n = 0.0 if t1 <= 0.0 <= t2 else min(abs(t1), abs(t2))
    q_lo = t1 + math.sqrt(L * L - 2 * m * m) + l7
    q_hi = t2 + math.sqrt(L * L - 2 * n * n) + l7
    return L, np.full(3, 0.5 * (t1 + t2)), (q_lo, q_hi)


# --- grids and checks ------------------------------------------------------------------------
def cube_points(centre, side: float, n: int, faces: int = 0) -> np.ndarray:
    """Nodes of an ``n``^3 lattice of the cube, plus ``faces``^2 nodes on each face, (N, 3)."""
    c = np.asarray(centre, float)
    u = np.linspace(-0.5, 0.5, n)
    G = np.stack(np.meshgrid(u, u, u, indexing="ij"), -1).reshape(-1, 3)
    parts = [G]
    if faces:
        f = np.linspace(-0.5, 0.5, faces)
        A, B = np.meshgrid(f, f, indexing="ij")
        A, B = A.ravel(), B.ravel()
        for ax in range(3):
            for sgn in (-0.5, 0.5):
                F = np.empty((len(A), 3))
                o = [k for k in range(3) if k != ax]
                F[:, ax] = sgn
                F[:, o[0]], F[:, o[1]] = A, B
                parts.append(F)
    return c + side * np.concatenate(parts)


def _factors(Jinv, ok):
    """1 / sigma_max and 1 / sigma_min of J_h^-1 (of the identity where ``ok`` is False)."""
    from workbench.linalg3 import singular_values3

    s = singular_values3(np.where(ok[:, None, None], Jinv, np.eye(3)))
    with np.errstate(divide="ignore"):
        return 1.0 / s[:, 0], 1.0 / s[:, 2]


def transmission_factors(robot, P: np.ndarray):
    """Smallest and largest transmission factor (singular values of J_h) and IGM mask."""
    _, Jinv, ok = robot.solve_ik(P)
    return (*_factors(robot.dimensionless(Jinv), ok), ok)


def cube_measures(robot, P: np.ndarray):
    """``(q, psi_lo, psi_hi, igm, passive)`` at points: the actuator values, 1 / sigma_max and
    1 / sigma_min of J_h^-1 (of the identity where the IGM is not real), the IGM mask and the
    IGM real with every passive joint within its limits. One fused kernel pass where
    :mod:`workbench.kernels` covers the robot, else :func:`_cube_measures_numpy` (the reference,
    equal to 1e-12)."""
    from workbench import kernels

    table = kernels.robot_table(robot)
    if table is not None:
        return kernels.cube_measures(table, P)
    return _cube_measures_numpy(robot, P)


def _cube_measures_numpy(robot, P: np.ndarray):
    """:func:`cube_measures` with the numpy formulas, in cache-sized chunks."""
    from workbench.linalg3 import CHUNK

    P = np.asarray(P, float).reshape(-1, 3)
    n = len(P)
    q = np.empty((n, 3))
    lo, hi = np.empty(n), np.empty(n)
    igm, passive = np.empty(n, bool), np.empty(n, bool)
    for k in range(0, n, CHUNK):
        sl = slice(k, k + CHUNK)
        Pk = P[sl]
        q[sl], Jinv, i_ = robot.solve_ik(Pk)
        lo[sl], hi[sl] = _factors(robot.dimensionless(Jinv), i_)
        igm[sl] = i_
        passive[sl] = i_ & robot.within_limits(Pk, q[sl])["passive"]
    return q, lo, hi, igm, passive


def check_cube(robot, centre, side: float, psi: tuple[float, float], grid: int = 41,
               faces: int = 101, strokes: bool = True) -> dict:
    """Every grid node of the cube reachable with every transmission factor in ``psi``.

    Parameters
    ----------
    strokes : bool
        Include the stroke limits (False: IGM and passive joint limits only).

    Returns
    -------
    dict
        ``passed``, ``points``, ``failed`` (count), ``psi_min_found``, ``psi_max_found`` over
        the cube, ``grid``, ``faces``.
    """
    P = cube_points(centre, side, grid, faces)
    good, lo, hi, igm = _good(robot, P, psi, strokes)
    return {"passed": bool(good.all()), "points": int(len(P)), "failed": int((~good).sum()),
            "psi_min_found": float(lo[igm].min()) if igm.any() else None,
            "psi_max_found": float(hi[igm].max()) if igm.any() else None,
            "grid": grid, "faces": faces}


def _good(robot, P, psi, strokes):
    """:func:`check_cube`'s criterion at points P: (good, psi_lo, psi_hi, igm)."""
    q, lo, hi, igm, reach = cube_measures(robot, P)
    if strokes:
        s = robot.strokes
        reach = reach & np.all((q >= s[:, 0] - STROKE_SLACK) & (q <= s[:, 1] + STROKE_SLACK),
                               axis=1)
    good = reach & (lo >= psi[0] * (1 - PSI_SLACK)) & (hi <= psi[1] * (1 + PSI_SLACK))
    return good, lo, hi, igm


def cube_holds(robot, centre, side: float, psi: tuple[float, float], grid: int = 41,
               faces: int = 101, strokes: bool = True) -> bool:
    """``check_cube(...)["passed"]``, on the same points, in stages that stop at the first
    failure: every fourth node of each face grid, then the other face nodes, then the
    lattice inside (a cube that does not fit nearly always fails on its faces, so a failed
    check costs a small part of the full one)."""
    P = cube_points(centre, side, grid, faces)
    n_in = grid ** 3
    if faces:
        i, j = np.divmod(np.arange(faces * faces), faces)
        coarse = np.flatnonzero((i % 4 == 0) & (j % 4 == 0))
        first = (n_in + faces * faces * np.arange(6)[:, None] + coarse[None]).ravel()
        rest = np.ones(len(P), bool)
        rest[first] = False
        rest[:n_in] = False
        stages = [first, np.flatnonzero(rest), np.arange(n_in)]
    else:
        stages = [np.arange(len(P))]
    for idx in stages:
        if not _good(robot, P[idx], psi, strokes)[0].all():
            return False
    return True


def stroke_extremes(robot, centre, side: float, grid: int = 21) -> np.ndarray:
    """``[[q_min, q_max]] * 3`` of the IGM over the cube: grid search, then a bounded polish."""
    from scipy.optimize import minimize

    c = np.asarray(centre, float)
    P = cube_points(c, side, grid, faces=2 * grid + 1)
    q, _, ok = robot.solve_ik(P)
    if not ok.all():
        raise InputError("the inverse geometric model has no real solution somewhere in the cube")
    bounds = [(c[k] - side / 2, c[k] + side / 2) for k in range(3)]
    out = np.empty((3, 2))
    for i in range(3):
        for j, sgn in enumerate((1.0, -1.0)):
            k = int(np.argmin(sgn * q[:, i]))

            def f(x, i=i, sgn=sgn):
                qq, _, okk = robot.solve_ik(x[None])
                return sgn * qq[0, i] if okk[0] else np.inf

            r = minimize(f, P[k], method="L-BFGS-B", bounds=bounds,
                         options={"ftol": 1e-15, "gtol": 1e-12})
            out[i, j] = sgn * min(r.fun, sgn * q[k, i]) if np.isfinite(r.fun) else q[k, i]
    return out


# --- the homothety family ------------------------------------------------------------------
def _length_values(desc) -> list:
    """|value| of every geometry parameter whose declared role is a length, m."""
    from workbench.robots.legs import LENGTH_ROLES

    roles = desc.parameter_roles()
    return [abs(float(v)) for k, v in desc.geometry.items() if roles.get(k) in LENGTH_ROLES]


def _sphere_radius(leg) -> float:
    """The radius of the sphere a leg's actuator value puts the platform on (``fk_constraint``)."""
    con = leg.fk_constraint(np.zeros(1))
    return float(con[2]) if con is not None and con[0] == "sphere" else float("nan")


def _scaled_description(desc, cls, s: float, strokes=None, release: bool = False, only=None):
    """The description with every length of the geometry (the parameters whose declared role
    is a length, or those in ``only``) scaled by ``s``."""
    from workbench.robots.description import deep_merge, parse_robot
    from workbench.robots.legs import LENGTH_ROLES

    roles = desc.parameter_roles()
    as_file = desc.to_dict()["geometry"]
    g = {}
    for k, v in desc.geometry.items():
        scaled = roles.get(k) in LENGTH_ROLES and (only is None or k in only)
        g[k] = float(v) * s if scaled else as_file[k]
    raw = deep_merge(desc.raw, {"geometry": g})
    if only is None and isinstance(desc.raw.get("legs"), dict):
        # a homothety moves the rails and the attachment points too
        legs = {}
        for name, leg in desc.raw["legs"].items():
            legs[name] = {k: [float(c) * s for c in leg[k]]
                          for k in ("rail_origin", "attachment") if k in leg}
        raw = deep_merge(raw, {"legs": legs})
    if strokes is not None:
        # as the file writes them: m, or degrees for a rotary actuator
        raw = deep_merge(raw, {"actuators": desc.strokes_for_file(strokes)})
    elif release:
        reach = 4 * max(abs(float(v)) for k, v in g.items()
                        if roles.get(k) in LENGTH_ROLES)
        raw = deep_merge(raw, {"actuators": {
            k: ([-360.0, 360.0] if kind == "revolute" else [a - reach, b + reach])
            for (k, (a, b)), kind in zip(desc.strokes.items(), desc.actuator_kinds())}})
    return parse_robot(raw, desc.source)


def _numerical(desc, cls, side, centre, psi, progress, verify_grid: int = 41):
    from workbench.analysis.workspace import WorkspaceSettings, run_workspace
    from workbench.robots import build_robot

    if centre is None:
        base = build_robot(_scaled_description(desc, cls, 1.0, release=True))
        progress(0.1, "largest psi cube of the base geometry")
        lengths = _length_values(desc)
        ws = run_workspace(base, WorkspaceSettings(step=max(lengths) / 25, psi_min=psi[0],
                                                   psi_max=psi[1]))
        if not ws.cube_side > 0:
            raise InputError(f"the base geometry of {desc.name!r} has no point with every "
                             f"transmission factor in [{psi[0]}, {psi[1]}]")
        s0 = side / ws.cube_side
        c0 = np.asarray(ws.cube_centre, float)
        faces = 2 * verify_grid + 19

        def holds(s):  # the scaled cube on the verification lattice (strokes released)
            r = build_robot(_scaled_description(desc, cls, s, release=True))
            return cube_holds(r, s * c0, side, psi, grid=verify_grid, faces=faces,
                              strokes=False)

        if holds(s0):
            return s0, s0 * c0
        # the workspace analysis' cube is checked on its own face samples: where the boundary
        # is curved (a passive joint limit of a PRRR elbow) the fine lattice can find corners
        # of it outside; grow the scale about the same relative centre until the lattice
        # holds, then bisect (nested cubes: holds(s) is monotone in s)
        lo, hi, k = s0, s0 * 1.01, 0
        while not holds(hi):
            progress(0.3, "scale up until the verification lattice holds")
            lo, hi, k = hi, hi * 1.02, k + 1
            if k > 100:
                raise InputError(f"no scale of {desc.name!r} holds a cube of side {side} m "
                                 f"with transmission factors in [{psi[0]}, {psi[1]}] on the "
                                 "verification lattice")
        while hi - lo > 1e-6 * hi:
            progress(0.5, "bisection on the scale")
            mid = 0.5 * (lo + hi)
            if holds(mid):
                hi = mid
            else:
                lo = mid
        return hi, hi * c0

    c = np.asarray(centre, float)

    def feasible(s):
        r = build_robot(_scaled_description(desc, cls, s, release=True))
        return cube_holds(r, c, side, psi, grid=15, faces=31, strokes=False)

    lo = hi = side / max(1e-9, _max_extent(desc, cls))
    k = 0
    while not feasible(hi):
        lo, hi = hi, hi * 1.25
        k += 1
        if k > 60:
            raise InputError(f"no scale of {desc.name!r} holds a cube of side {side} m at "
                             f"{list(c)} with transmission factors in [{psi[0]}, {psi[1]}]")
    if lo == hi:
        lo = hi / 1.25
    for _ in range(40):
        progress(0.1 + 0.02 * _, "bisection on the scale")
        mid = 0.5 * (lo + hi)
        if feasible(mid):
            hi = mid
        else:
            lo = mid
        if hi - lo < 1e-7 * hi:
            break
    return hi, c


def _max_extent(desc, cls) -> float:
    return max(_length_values(desc)) * 4


# --- entry point ----------------------------------------------------------------------------
def synthesize(robot, side: float, psi: tuple[float, float], centre=None,
               method: str = "auto", progress=None, base_dir: Path | None = None,
               verify_grid: int = 41) -> SynthesisResult:
    """Leg lengths and strokes for a cube of side ``side`` with transmission factors in ``psi``.

    Parameters
    ----------
    robot : str, Path or RobotDescription
        Robot file or bundled name (or a validated description, e.g. a study's robot with its
        overrides): its architecture, its proportions (numerical path) and every other field
        (bodies, joint limits) of the robot written.
    side : float
        Cube side, m.
    psi : (float, float)
        ``(psi_min, psi_max)``, ``0 < psi_min < 1 < psi_max``.
    centre : array-like, shape (3,), optional
        Prescribed cube centre, m (default: the best one).
    method : {"auto", "closed-form", "numerical"}
    verify_grid : int
        Nodes per cube edge of the verification lattice (faces: ``2 verify_grid + 19``).

    Returns
    -------
    SynthesisResult
        ``verification["passed"]`` says whether the fine-grid check holds.
    """
    from workbench.robots import build_robot, load_description
    from workbench.robots.description import RobotDescription

    t0 = time.perf_counter()
    report = progress or (lambda f, m: None)
    psi = (float(psi[0]), float(psi[1]))
    if not (side > 0 and math.isfinite(side)):
        raise InputError(f"expected a positive cube side in m, got {side!r}", "--cube")
    if not (0 < psi[0] < 1 < psi[1]) or not all(map(math.isfinite, psi)):
        raise InputError(f"expected 0 < psi_min < 1 < psi_max, got [{psi[0]}, {psi[1]}]", "--psi")
    if method not in ("auto", "closed-form", "numerical"):
        raise InputError(f"expected auto, closed-form or numerical, got {method!r}", "--method")
    desc = robot if isinstance(robot, RobotDescription) else load_description(robot, None,
                                                                              base_dir)
    cls = build_robot
    base = build_robot(desc)
    # the closed form: three legs whose actuator puts the platform on a sphere about the slider
    # (declared CONSTRAINT, e.g. a parallelogram leg) whose radius is the leg's reach, of one
    # reach, on mutually orthogonal rails
    E = np.array([leg.e for leg in base.legs]) if all(hasattr(leg, "e") for leg in base.legs) \
        else None
    closed_ok = (centre is None and all(getattr(leg, "CONSTRAINT", None) == "sphere"
                                        and _sphere_radius(leg) == leg.reach
                                        for leg in base.legs)
                 and E is not None and np.allclose(E @ E.T, np.eye(3), atol=1e-12)
                 and len({round(leg.reach, 12) for leg in base.legs}) == 1)
    if method == "closed-form" and not closed_ok:
        raise InputError("the closed form is for the Orthoglide (3PRPaR, equal legs) with a free "
                         "cube centre; use --method numerical", "--method")
    use_closed = closed_ok and method != "numerical"
    only = None
    if use_closed:
        L, c, _ = orthoglide_closed_form(side, *psi)
        s = L / base.legs[0].reach
        # the leg length (its reach, the sphere's radius) is the only kinematic parameter
        only = tuple(k for keys in desc.leg_reach_keys().values() for k in keys)
        how = "closed form (Chablat & Wenger 2003: critical points on the main diagonal)"
    else:
        s, c = _numerical(desc, cls, side, centre, psi, report, verify_grid)
        how = "numerical (homothety of the robot file's geometry, psi cube search)"
    report(0.8, "strokes")
    if use_closed:
        l7 = np.array([leg.rail_offset for leg in base.legs])
        _, _, (qa, qb) = orthoglide_closed_form(side, *psi)
        strokes = np.column_stack([qa + l7, qb + l7])
    else:
        scaled = build_robot(_scaled_description(desc, cls, s, release=True))
        strokes = stroke_extremes(scaled, c, side)
    strokes = np.column_stack([np.floor(strokes[:, 0] * 1e9) / 1e9,
                               np.ceil(strokes[:, 1] * 1e9) / 1e9])
    final_desc = _scaled_description(desc, cls, s, strokes=strokes, only=only)
    final = build_robot(final_desc)
    report(0.9, "verification on a fine grid of the cube")
    ver = check_cube(final, c, side, psi, grid=verify_grid, faces=2 * verify_grid + 19)
    if use_closed and method == "auto" and not ver["passed"]:
        return synthesize(robot, side, psi, centre, "numerical", progress, base_dir, verify_grid)
    report(1.0, "done")
    return SynthesisResult(
        robot=desc.source if isinstance(robot, RobotDescription) else str(robot),
        kind=desc.kind, method=how, geometry=dict(final_desc.geometry),
        strokes={k: tuple(v) for k, v in final_desc.strokes.items()}, cube_side=float(side),
        cube_centre=np.asarray(c, float), psi_range=psi, verification=ver,
        description=final_desc, seconds=time.perf_counter() - t0,
        stroke_units=tuple(final.actuator_units("stroke")))


def robot_file_text(result: SynthesisResult) -> str:
    """TOML of the synthesised robot: the base file with its geometry and strokes replaced."""
    from workbench.studies import tomlwrite

    d = result.description
    raw = dict(d.raw)
    raw["geometry"] = {k: float(v) if not isinstance(v, int) else v for k, v in d.raw.get(
        "geometry", {}).items()}
    raw["geometry"].update({k: (float(v) if not isinstance(v, int) else v)
                            for k, v in d.geometry.items() if k in raw["geometry"]})
    raw["actuators"] = d.strokes_for_file()
    if "name" in raw:
        raw["name"] = f"{raw['name']} (synthesised: {result.cube_side * 1e3:g} mm cube)"
    header = [f"Synthesised by `workbench synthesize` from {d.source}: cube side "
              f"{result.cube_side!r} m, centre {[float(v) for v in result.cube_centre]} m,",
              f"transmission factors in [{result.psi_range[0]}, {result.psi_range[1]}]; "
              f"method: {result.method}.",
              f"Fine-grid check: {result.verification['failed']} of "
              f"{result.verification['points']} points outside the bounds.", ""]
    return tomlwrite.dumps(raw, None, header)
