r"""Closed-form inverse dynamics by the Lagrange equations with multipliers (paper eq. 7-10).

Generalised coordinates
-----------------------
The 9 leg coordinates ``theta = [q_a, phi2a, phi3a, q_b, phi2b, phi3b, q_c, phi2c, phi3c]``
(``robot.joint_coordinates``; ``q_a, q_b, q_c`` are the actuator coordinates q1, q2, q3). Each
leg is an open chain in its own three coordinates; the platform and the payload ride on leg a
(``robot.PLATFORM_LEG``).

Constraints (eq. 9, 10 re-derived)
----------------------------------
The legs must meet at one platform point: with ``P_i(theta_i)`` the platform point that leg i
alone would place (:meth:`Leg.point`),

``Gamma(theta) = [P_a(theta_a) - P_b(theta_b); P_a(theta_a) - P_c(theta_c)] = 0``  (6 equations),

``Gamma_theta = dGamma/dtheta = [[J_a, -J_b, 0], [J_a, 0, -J_c]]`` (6 x 9) with the leg Jacobians
``J_i = dP_i/dtheta_i`` (``robot.constraint_residual``, ``robot.constraint_jacobian``). Written
out for the Orthoglide, ``P_a - P_b`` has the components of eq. 9 (the paper's print mixes the
rows and the l4/l3 indices; e.g. its Gamma_3 has ``l_{3b}`` for ``l_{4b}`` in eq. 10).

Lagrange equations with multipliers (eq. 7)
-------------------------------------------
``L = T - V`` summed over every moving body (sliders, proximal and distal links and both bars of
each parallelogram, the PRRR links, the platform and the payload), with

``T_b = 1/2 m_b |v_cb|^2 + 1/2 w_b^T I_b w_b``,  ``V_b = m_b g e_z . c_b``  (g = 9.81 m/s^2, gravity
along -z),

``c_b`` the centre of mass, ``v_cb = J_vb thetadot``, ``w_b = J_wb thetadot`` (body Jacobians
w.r.t. theta), ``I_b = R_b I_b^body R_b^T`` the world inertia about the centre of mass. For one
rigid body the Euler-Lagrange expression is, exactly,

``d/dt dL_b/dthetadot - dL_b/dtheta = J_vb^T m_b (a_cb + g e_z) + J_wb^T (I_b wdot_b + w_b x I_b w_b)``

(the Newton-Euler form of Lagrange's equations: ``d/dt dT/dthetadot - dT/dtheta`` equals the body
Jacobians' transpose applied to the rate of change of linear and angular momentum, and
``dV/dtheta = J_vb^T m_b g e_z``). This module evaluates that right-hand side
``tau(theta, thetadot, thetaddot)`` (shape (N, 9)) from hand-derived body Jacobians and
accelerations, leg type by leg type (below), and solves, per sample,

``[S  Gamma_theta^T] [F; lambda] = tau``,  ``S = dtheta/dq^T`` selector (9 x 3, ones at q_a, q_b, q_c),

a 9 x 9 linear system (batched). ``F = [F_q1, F_q2, F_q3]`` are the actuator forces (N) and
``lambda`` (6, N) the multipliers: ``lambda[0:3]`` is the force (world axes) that the platform joint
of leg a transmits to close the loop with leg b, ``lambda[3:6]`` with leg c (the sign convention of
eq. 7 with ``Q = S F`` moved to the right-hand side).

Body kinematics per leg type (world axes; ``E = [e, f, g]`` the leg frame)
-------------------------------------------------------------------------
PRPaR leg ``(q, phi2, phi3)``, ``C = P_i + r e``:

=========== ======== =================================== ===============================
body        origin    angular velocity w                  origin Jacobian J_o (q, phi2, phi3)
=========== ======== =================================== ===============================
slider      B         0                                   [e, 0, 0]
proximal    B         phi2' f                             [e, 0, 0]
bar1, bar2  C +- w/2 f phi2' f + phi3' g2, g2 = R_f(phi2) g  J_i (leg Jacobian)
distal      C         phi2' f                             J_i
=========== ======== =================================== ===============================

with ``wdot = phi2'' f + phi3'' g2 + phi3' phi2' (f x g2)`` for the bars, and origin accelerations
``qddot e`` (B) and ``J_i thetaddot_i + Jdot_i thetadot_i`` (= the platform acceleration, C).

PRRR leg ``(q, phi2, phi3)``: slider (B, w = 0), link3 (origin B, ``w = phi2' e``), link4 (origin
``K = B + l3 (c2 f + s2 g)``, ``w = (phi2' + phi3') e``, ``J_o = [e, l3 (-s2 f + c2 g), 0]``,
``a_K = qddot e + l3 (-s2 f + c2 g) phi2'' - l3 (c2 f + s2 g) phi2'^2``).

Platform and payload: origin ``P = P_a(theta_a)``, world-aligned, ``w = 0``, ``J_o = J_a``.

For every body, with ``r = R_b com_b``: ``J_v = J_o - [r]_x J_w``, ``a_c = a_o + wdot x r + w x (w x r)``.

The frames and centres of mass agree with :meth:`ParallelRobot.body_frames` (tested).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

from workbench.errors import Cancelled, InputError

GRAVITY = 9.81
E_Z = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True)
class DynamicsSettings:
    """Settings of the inverse dynamics (study file table ``[analyses.dynamics]``)."""

    gravity: float = field(default=GRAVITY, metadata={
        "doc": "gravitational acceleration, along -z", "unit": "m/s^2"})
    chunk: int = field(default=8192, metadata={
        "doc": "samples computed per vectorised block (progress and cancel between blocks)",
        "unit": ""})

    def validate(self, source: str = "dynamics") -> None:
        if not (isinstance(self.gravity, (int, float)) and np.isfinite(self.gravity)):
            raise InputError(f"expected a finite number in m/s^2, got {self.gravity!r}", source,
                             "gravity")
        if not (isinstance(self.chunk, int) and self.chunk >= 1):
            raise InputError(f"expected a positive integer, got {self.chunk!r}", source, "chunk")

    def to_dict(self) -> dict:
        return asdict(self)


# --- small vector helpers --------------------------------------------------------------------
# A Jacobian is kept as a tuple of its three columns (one per leg coordinate), each None (zero),
# a constant (3,) vector or an (N, 3) array: most columns of the body Jacobians are zero or
# constant, and skipping them is the main cost saving. A rotation is kept the same way (columns).
def _cross(a, b):
    """Row-wise cross product of (N, 3) arrays (either may be a (3,) vector)."""
    a = np.broadcast_to(a, np.broadcast_shapes(np.shape(a), np.shape(b)))
    b = np.broadcast_to(b, a.shape)
    out = np.empty(a.shape)
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    out[..., 0] = a1 * b2 - a2 * b1
    out[..., 1] = a2 * b0 - a0 * b2
    out[..., 2] = a0 * b1 - a1 * b0
    return out


def _dot(col, vec):
    """Row-wise ``col . vec`` for a column (3,) or (N, 3) and vec (N, 3), shape (N,)."""
    if col.ndim == 1:
        return vec @ col
    return np.einsum("ni,ni->n", col, vec)


def _columns_matrix(cols, n):
    """Stack columns (None, (3,) or (N, 3)) into an (N, 3, 3) matrix."""
    return np.stack([np.zeros((n, 3)) if c is None else np.broadcast_to(c, (n, 3))
                     for c in cols], -1)


def _bcast(v, n):
    return np.broadcast_to(v, (n, 3))


@dataclass
class BodyMotion:
    """Kinematics of one body with respect to its leg's three coordinates.

    Attributes
    ----------
    Rc : tuple of 3 arrays
        Columns of the body-to-world rotation, each (3,) (constant) or (N, 3).
    origin : ndarray, shape (N, 3)
    Jo : tuple of 3
        Columns of d(origin)/d(theta_leg): None (zero), (3,) or (N, 3).
    ao : ndarray, shape (N, 3)
        Origin acceleration.
    Jw : tuple of 3 or None
        Columns of the angular-velocity Jacobian (None: the body translates).
    w, wdot : ndarray, shape (N, 3) or None
    """

    Rc: tuple
    origin: np.ndarray
    Jo: tuple
    ao: np.ndarray
    Jw: tuple | None = None
    w: np.ndarray | None = None
    wdot: np.ndarray | None = None

    @property
    def R(self) -> np.ndarray:
        """Body-to-world rotation, shape (N, 3, 3)."""
        return _columns_matrix(self.Rc, len(self.origin))

    def jacobians(self):
        """``(J_o, J_w)`` as (N, 3, 3) arrays (J_w zero for a translating body)."""
        n = len(self.origin)
        Jw = self.Jw if self.Jw is not None else (None, None, None)
        return _columns_matrix(self.Jo, n), _columns_matrix(Jw, n)


def _prpar_motion(leg, th, dth, ddth):
    """Body motions of a PRPaR leg (see the module docstring)."""
    q, phi2, phi3 = th[:, 0], th[:, 1], th[:, 2]
    d2, d3 = dth[:, 1], dth[:, 2]
    dd2, dd3 = ddth[:, 1], ddth[:, 2]
    e, f, g = leg.e, leg.f, leg.g
    B = leg.slider_position(q)
    J = leg.jacobian(th)
    P = leg.point(th)
    aP = np.einsum("nij,nj->ni", J, ddth) + leg.jacobian_dot_rate(th, dth)
    C = P + leg.r * e
    # R_y = E R_y(phi2) = [c2 e - s2 g, f, s2 e + c2 g]; R_bar = R_y R_z(phi3) (explicit columns)
    c2, s2 = np.cos(phi2)[:, None], np.sin(phi2)[:, None]
    c3, s3 = np.cos(phi3)[:, None], np.sin(phi3)[:, None]
    g1 = c2 * e - s2 * g
    g2 = s2 * e + c2 * g
    Ry = (g1, f, g2)
    Rbar = (c3 * g1 + s3 * f, -s3 * g1 + c3 * f, g2)
    Jo_B = (e, None, None)
    aB = ddth[:, 0:1] * e
    JP = (e, np.ascontiguousarray(J[:, :, 1]), np.ascontiguousarray(J[:, :, 2]))
    Jw_f = (None, f, None)
    w_f = d2[:, None] * f
    wd_f = dd2[:, None] * f
    Jw_bar = (None, f, g2)
    w_bar = w_f + d3[:, None] * g2
    wd_bar = wd_f + dd3[:, None] * g2 + (d3 * d2)[:, None] * _cross(f, g2)
    half = 0.5 * leg.w * f
    L = leg.label
    return {
        f"slider_{L}": BodyMotion((leg.e, leg.f, leg.g), B, Jo_B, aB),
        f"proximal_{L}": BodyMotion(Ry, B, Jo_B, aB, Jw_f, w_f, wd_f),
        f"bar1_{L}": BodyMotion(Rbar, C + half, JP, aP, Jw_bar, w_bar, wd_bar),
        f"bar2_{L}": BodyMotion(Rbar, C - half, JP, aP, Jw_bar, w_bar, wd_bar),
        f"distal_{L}": BodyMotion(Ry, C, JP, aP, Jw_f, w_f, wd_f),
    }, (P, JP, aP)


def _prrr_motion(leg, th, dth, ddth):
    """Body motions of a PRRR leg (see the module docstring)."""
    q, phi2, phi3 = th[:, 0], th[:, 1], th[:, 2]
    d2, d3 = dth[:, 1], dth[:, 2]
    dd2, dd3 = ddth[:, 1], ddth[:, 2]
    e, f, g = leg.e, leg.f, leg.g
    c2, s2 = np.cos(phi2)[:, None], np.sin(phi2)[:, None]
    B = leg.slider_position(q)
    radial = c2 * f + s2 * g
    tangent = -s2 * f + c2 * g
    K = B + leg.l3 * radial
    Jo_B = (e, None, None)
    aB = ddth[:, 0:1] * e
    Jo_K = (e, leg.l3 * tangent, None)
    aK = aB + leg.l3 * (tangent * dd2[:, None] - radial * (d2 * d2)[:, None])
    Jw3 = (None, e, None)
    Jw4 = (None, e, e)
    w3, wd3 = d2[:, None] * e, dd2[:, None] * e
    w4, wd4 = (d2 + d3)[:, None] * e, (dd2 + dd3)[:, None] * e
    # E R_x(a) = [e, c f + s g, -s f + c g]
    R3 = (e, radial, tangent)
    c23, s23 = np.cos(phi2 + phi3)[:, None], np.sin(phi2 + phi3)[:, None]
    R4 = (e, c23 * f + s23 * g, -s23 * f + c23 * g)
    J = leg.jacobian(th)
    P = leg.point(th)
    aP = np.einsum("nij,nj->ni", J, ddth) + leg.jacobian_dot_rate(th, dth)
    JP = (e, np.ascontiguousarray(J[:, :, 1]), np.ascontiguousarray(J[:, :, 2]))
    L = leg.label
    return {
        f"slider_{L}": BodyMotion((leg.e, leg.f, leg.g), B, Jo_B, aB),
        f"link3_{L}": BodyMotion(R3, B, Jo_B, aB, Jw3, w3, wd3),
        f"link4_{L}": BodyMotion(R4, K, Jo_K, aK, Jw4, w4, wd4),
    }, (P, JP, aP)


#: leg type name -> body-motion kernel; a new leg type registers its kernel here
LEG_KERNELS = {"PRPaR": _prpar_motion, "PRRR": _prrr_motion}

_WORLD = (np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0]), np.array([0.0, 0.0, 1.0]))


def body_motions(robot, theta, dtheta, ddtheta):
    """Kinematics of every moving body, with Jacobians w.r.t. its leg's coordinates.

    Parameters
    ----------
    robot : ParallelRobot
    theta, dtheta, ddtheta : ndarray, shape (N, 9)

    Returns
    -------
    dict of str to (int, BodyMotion)
        Body name -> (leg index whose coordinates it depends on, motion).
    """
    out = {}
    for i, leg in enumerate(robot.legs):
        sl = slice(3 * i, 3 * i + 3)
        try:
            kernel = LEG_KERNELS[leg.type_name]
        except KeyError:
            raise NotImplementedError(f"no dynamics kernel for leg type {leg.type_name!r}") from None
        bodies, (P, JP, aP) = kernel(leg, theta[:, sl], dtheta[:, sl], ddtheta[:, sl])
        for k, m in bodies.items():
            out[k] = (i, m)
        if i == robot.PLATFORM_LEG:
            for k in ("platform", "payload"):
                out[k] = (i, BodyMotion(_WORLD, P, JP, aP))
    return out


def generalized_forces(robot, theta, dtheta, ddtheta, gravity: float = GRAVITY):
    """``tau = d/dt dL/dthetadot - dL/dtheta`` of the unconstrained legs, shape (N, 9).

    Sum over bodies of ``J_v^T m (a_c + g e_z) + J_w^T (I wdot + w x I w)`` (module docstring),
    evaluated as the wrench at the body origin: with ``f = m (a_c + g e_z)`` and
    ``J_v = J_o - [r]_x J_w``, ``J_v^T f + J_w^T n = J_o^T f + J_w^T (n + r x f)``. Bodies that
    share an origin Jacobian or an angular-velocity Jacobian (the two bars of a parallelogram,
    the platform and the payload) have their wrenches summed before the projection.
    """
    n = len(theta)
    tau = np.zeros((n, 9))
    ge = gravity * E_Z
    # id(Jacobian) -> [Jacobian columns, leg index, summed force or moment]
    forces: dict[int, list] = {}
    moments: dict[int, list] = {}

    def add(store, J, i, vec):
        slot = store.get(id(J))
        if slot is None:
            store[id(J)] = [J, i, vec]
        else:
            slot[2] = slot[2] + vec

    for name, (i, bm) in body_motions(robot, theta, dtheta, ddtheta).items():
        b = robot.bodies[name]
        has_I = bool(np.any(b.inertia))
        if b.mass == 0.0 and not has_I:
            continue
        if bm.Jw is None:
            # translating body: the centre of mass moves with the origin
            add(forces, bm.Jo, i, b.mass * (bm.ao + ge))
            continue
        w, wd = bm.w, bm.wdot
        moment = None
        if b.mass != 0.0:
            if np.any(b.com):
                r = sum(c * b.com[k] for k, c in enumerate(bm.Rc) if b.com[k] != 0.0)
                r = np.broadcast_to(r, (n, 3))
                ac = bm.ao + _cross(wd, r) + _cross(w, _cross(w, r))
                f = b.mass * (ac + ge)
                moment = _cross(r, f)
            else:
                f = b.mass * (bm.ao + ge)
            add(forces, bm.Jo, i, f)
        if has_I:
            # Euler's equation in body axes: I wdot_b + w_b x I w_b, then back to world axes
            wb = np.stack([_dot(c, w) for c in bm.Rc], -1)
            wdb = np.stack([_dot(c, wd) for c in bm.Rc], -1)
            I = b.inertia
            nb = wdb @ I.T + _cross(wb, wb @ I.T)
            nI = sum(np.multiply.outer(nb[:, k], c) if c.ndim == 1 else c * nb[:, k:k + 1]
                     for k, c in enumerate(bm.Rc))
            moment = nI if moment is None else moment + nI
        if moment is not None:
            add(moments, bm.Jw, i, moment)
    for store in (forces, moments):
        for J, i, vec in store.values():
            for k, col in enumerate(J):
                if col is not None:
                    tau[:, 3 * i + k] += _dot(col, vec)
    return tau


def actuator_selector(robot) -> np.ndarray:
    """S, shape (9, 3): column k has a one at the coordinate of actuator q_{k+1}."""
    S = np.zeros((9, 3))
    for i in range(len(robot.legs)):
        S[3 * i, i] = 1.0
    return S


#: samples per vectorised block: blocks that stay in the CPU cache run about twice as fast
DEFAULT_CHUNK = 8192


def _inverse_dynamics_block(robot, theta, dtheta, ddtheta, gravity):
    tau = generalized_forces(robot, theta, dtheta, ddtheta, gravity)
    G = robot.constraint_jacobian(theta)
    n = len(theta)
    M = np.empty((n, 9, 9))
    M[:, :, 0:3] = actuator_selector(robot)
    M[:, :, 3:9] = np.swapaxes(G, 1, 2)
    sol = np.linalg.solve(M, tau[..., None])[..., 0]
    return sol[:, 0:3], sol[:, 3:9]


def inverse_dynamics(robot, theta, dtheta, ddtheta, gravity: float = GRAVITY,
                     chunk: int = DEFAULT_CHUNK):
    """Actuator forces and multipliers for a joint-space motion.

    Solves ``[S  Gamma_theta^T] [F; lambda] = tau`` (a batch of 9 x 9 systems) with ``tau`` from
    :func:`generalized_forces`.

    Parameters
    ----------
    robot : ParallelRobot
    theta, dtheta, ddtheta : ndarray, shape (N, 9)
        A motion that satisfies the loop closures.
    gravity : float
    chunk : int
        Samples per vectorised block.

    Returns
    -------
    F : ndarray, shape (N, 3)
        F_q1, F_q2, F_q3, N.
    lam : ndarray, shape (N, 6)
        Multipliers lambda_1..6 (constraint forces), N.
    """
    theta, dtheta, ddtheta = (np.asarray(x, dtype=float) for x in (theta, dtheta, ddtheta))
    n = len(theta)
    if n <= chunk:
        return _inverse_dynamics_block(robot, theta, dtheta, ddtheta, gravity)
    F = np.empty((n, 3))
    lam = np.empty((n, 6))
    for k0 in range(0, n, chunk):
        sl = slice(k0, min(n, k0 + chunk))
        F[sl], lam[sl] = _inverse_dynamics_block(robot, theta[sl], dtheta[sl], ddtheta[sl], gravity)
    return F, lam


def inverse_dynamics_cartesian(robot, P, v, a, gravity: float = GRAVITY):
    """Actuator forces for a platform motion (positions, velocities, accelerations (N, 3)).

    Returns
    -------
    F : ndarray, shape (N, 3)
    lam : ndarray, shape (N, 6)
    ok : ndarray of bool, shape (N,)
        Poses where the inverse geometric model is real (F is NaN elsewhere).
    """
    theta, dth, ddth, ok = robot.motion(P, v, a)
    th = np.where(ok[:, None], theta, 0.0)
    F, lam = inverse_dynamics(robot, th, dth, ddth, gravity)
    F[~ok] = np.nan
    lam[~ok] = np.nan
    return F, lam, ok


def _cumulative_integral(y, t):
    """Cumulative integral of y (N, k) over t (N,), starting at 0 (Simpson when possible)."""
    from scipy import integrate

    if len(t) < 3:
        return np.concatenate([np.zeros((1,) + y.shape[1:]),
                               integrate.cumulative_trapezoid(y, t, axis=0)])
    return integrate.cumulative_simpson(y, x=t, axis=0, initial=0.0)


@dataclass
class DynamicsResult:
    """Inverse dynamics along a trajectory.

    Attributes
    ----------
    t : ndarray, shape (N,)
    F : ndarray, shape (N, 3)
        Actuator forces F_q1..3, N.
    lam : ndarray, shape (N, 6)
        Lagrange multipliers (constraint forces), N.
    power : ndarray, shape (N, 3)
        ``F_i qdot_i``, W.
    energy : ndarray, shape (N, 3)
        Cumulative integral of the power, J.
    """

    t: np.ndarray
    F: np.ndarray
    lam: np.ndarray
    power: np.ndarray
    energy: np.ndarray
    robot_name: str = ""
    settings: dict = field(default_factory=dict)
    total_moving_mass: float = 0.0

    ARRAYS = ("t", "F", "lam", "power", "energy")

    def scalars(self) -> dict:
        """Per actuator ``q1..q3``: ``peak_force`` (max |F|, N), ``rms_force`` (N),
        ``peak_power`` (max |F qdot|, W), ``energy`` (net work of the actuator, J),
        ``energy_abs`` (integral of |F qdot|, J); ``peak_multiplier`` (max |lambda_k|, N) for
        ``lambda1..6``; totals."""
        acts = ("q1", "q2", "q3")
        from scipy import integrate

        absP = np.abs(self.power)
        e_abs = (integrate.simpson(absP, x=self.t, axis=0) if len(self.t) > 2
                 else np.zeros(3))
        T = float(self.t[-1] - self.t[0]) if len(self.t) > 1 else 0.0
        if len(self.t) > 2 and T > 0:
            rms = np.sqrt(integrate.simpson(self.F ** 2, x=self.t, axis=0) / T)
        else:
            rms = np.sqrt(np.mean(self.F ** 2, axis=0))
        return {
            "robot": self.robot_name,
            "total_moving_mass": float(self.total_moving_mass),
            "peak_force": dict(zip(acts, map(float, np.abs(self.F).max(axis=0)))),
            "rms_force": dict(zip(acts, map(float, rms))),
            "peak_power": dict(zip(acts, map(float, absP.max(axis=0)))),
            "energy": dict(zip(acts, map(float, self.energy[-1]))),
            "energy_abs": dict(zip(acts, map(float, e_abs))),
            "peak_multiplier": {f"lambda{k + 1}": float(v)
                                for k, v in enumerate(np.abs(self.lam).max(axis=0))},
            "max_peak_force": float(np.abs(self.F).max()),
            "total_energy": float(self.energy[-1].sum()),
            "settings": dict(self.settings),
        }

    def arrays(self) -> dict:
        return {k: np.asarray(getattr(self, k)) for k in self.ARRAYS}

    @classmethod
    def from_saved(cls, scalars: dict, arrays: dict) -> "DynamicsResult":
        return cls(**{k: np.asarray(arrays[k]) for k in cls.ARRAYS},
                   robot_name=scalars.get("robot", ""), settings=dict(scalars.get("settings", {})),
                   total_moving_mass=float(scalars.get("total_moving_mass", 0.0)))


def run_dynamics(robot, trajectory_result, settings: DynamicsSettings | None = None,
                 progress=None, cancel=None) -> DynamicsResult:
    """Closed-form inverse dynamics of ``robot`` along a trajectory.

    Parameters
    ----------
    robot : ParallelRobot
    trajectory_result : TrajectoryResult
        From :func:`workbench.analysis.trajectory.run_trajectory` with the same robot.
    settings : DynamicsSettings, optional
    progress, cancel : callables, optional

    Returns
    -------
    DynamicsResult
    """
    settings = settings or DynamicsSettings()
    settings.validate()
    tr = trajectory_result
    theta, dth, ddth = tr.theta, tr.dtheta, tr.ddtheta
    if theta is None or theta.shape[1] != 9:
        raise InputError("the trajectory has no joint motion (use run_trajectory)", "dynamics")
    n = len(theta)
    F = np.empty((n, 3))
    lam = np.empty((n, 6))
    for k0 in range(0, n, settings.chunk):
        if cancel and cancel():
            raise Cancelled("dynamics cancelled")
        sl = slice(k0, min(n, k0 + settings.chunk))
        F[sl], lam[sl] = _inverse_dynamics_block(robot, theta[sl], dth[sl], ddth[sl],
                                                  settings.gravity)
        if progress:
            progress(sl.stop / n, "inverse dynamics")
    power = F * tr.qd
    energy = _cumulative_integral(power, tr.t)
    return DynamicsResult(t=np.asarray(tr.t), F=F, lam=lam, power=power, energy=energy,
                          robot_name=robot.name, settings=settings.to_dict(),
                          total_moving_mass=float(sum(b.mass for b in robot.bodies.values())))


__all__ = ["DynamicsSettings", "DynamicsResult", "run_dynamics", "inverse_dynamics",
           "inverse_dynamics_cartesian", "generalized_forces", "body_motions", "actuator_selector",
           "LEG_KERNELS", "GRAVITY"]
