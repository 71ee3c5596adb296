"""The architecture protocol: a translational 3-DOF parallel robot made of three legs.

Every method is vectorised over N poses (arrays of shape (N, 3)). Two layers:

* array methods (``solve_ik``, ``inverse_jacobian_arrays``, ...) return plain arrays together
  with a boolean mask ``ok`` of the poses where the result is meaningful; they never raise
  for an unreachable pose (analyses use these);
* the public API (``inverse_kinematics``, ``forward_kinematics``, ``jacobian``,
  ``inverse_jacobian``) returns :class:`numpy.ma.MaskedArray` with unreachable rows masked.

Velocity equation: ``A v = B qdot`` (type-2 singularity: det A = 0; type-1: det B = 0) and
``J_h^-1 = B^-1 A`` (eq. 5, 6), ``v = J_h qdot`` (eq. 1).
"""

from __future__ import annotations

import numpy as np

from workbench import kernels as _kernels
from workbench.robots.description import RobotDescription
from workbench.robots.legs import Leg

#: poses per call of the fused forward kernel (its constraint arrays stay a few MB)
FORWARD_BLOCK = 1 << 16


def _mask_rows(a: np.ndarray, ok: np.ndarray) -> np.ma.MaskedArray:
    mask = np.broadcast_to((~ok).reshape((-1,) + (1,) * (a.ndim - 1)), a.shape)
    return np.ma.MaskedArray(np.where(mask, 0.0, a), mask=mask.copy())


def _as_points(points) -> tuple[np.ndarray, bool]:
    P = np.asarray(points, dtype=float)
    single = P.ndim == 1
    P = np.atleast_2d(P)
    if P.shape[-1] != 3 or P.ndim != 2:
        raise ValueError(f"expected points of shape (N, 3), got {np.shape(points)}")
    return P, single


def _registered(leg_type, leg) -> bool:
    try:
        return leg_type(leg.type_name) is type(leg)
    except KeyError:
        return False


def _leg_solve(leg, theta, r):
    """``[J; G] x = [r; 0]`` of one leg at its coordinates ``theta``: r (N, 3), x (N, n)
    (``J^-1 r`` for a leg without constraints)."""
    A = leg.square_jacobian(theta)
    rhs = np.zeros(r.shape[:-1] + (A.shape[1],), dtype=np.result_type(r, float))
    rhs[..., :r.shape[-1]] = r
    return np.linalg.solve(A, rhs[..., None])[..., 0]


def _newton_step(Jinv: np.ndarray, dq: np.ndarray, good: np.ndarray) -> np.ndarray:
    """``dP`` with ``J_h^-1 dP = dq`` per row, by the adjugate formula (0 where not ``good`` or
    singular)."""
    from workbench.linalg3 import adjugate3

    J = np.where(good[:, None, None], Jinv, np.eye(3))
    adj = adjugate3(J)
    det = np.einsum("ni,ni->n", J[:, 0, :], adj[:, :, 0])
    with np.errstate(divide="ignore", invalid="ignore"):
        step = np.einsum("nij,nj->ni", adj, dq) / det[:, None]
    return np.where(np.isfinite(step) & good[:, None], step, 0.0)


class ParallelRobot:
    """A translational parallel robot built from a :class:`RobotDescription`.

    One class for every architecture: the description lists the legs (type and placement),
    each leg type's declaration (:mod:`workbench.robots.legtypes`) gives its chain and
    closed-form inverse, and the forward model is
    assembled from what each actuator alone says about the platform point (a sphere for a
    parallelogram leg, a plane for a decoupled leg; :meth:`forward_arrays`).

    Attributes
    ----------
    legs : tuple of Leg
        Legs a, b, c; leg i drives actuator q_{i+1}.
    description : RobotDescription
    """

    #: the leg that carries the platform in a tree model (Pinocchio/PyBullet)
    PLATFORM_LEG = 0

    def __init__(self, description: RobotDescription):
        from workbench.robots.registry import leg_type

        self.description = description
        self.geometry = dict(description.geometry)
        self.legs: tuple[Leg, ...] = tuple(
            leg_type(p.type)(p.label, p.frame, p.params, p.origin, p.attachment)
            for p in description.legs)
        self.bodies = description.bodies
        self.strokes = np.array([description.strokes[f"q{k + 1}"] for k in range(len(self.legs))])
        self.joint_limits = dict(description.joint_limits)

    def __getstate__(self):
        # a leg of a registered type travels by its name: another process's registry finds
        # it again (a plug-in's module need not be importable there by its name)
        from workbench.robots.registry import leg_type

        state = dict(self.__dict__)
        state.pop("_kernel_table", None)        # a cache, rebuilt where it is needed
        state["legs"] = tuple(
            ("registered", leg.type_name, leg.__getstate__())
            if _registered(leg_type, leg) else ("object", leg) for leg in self.legs)
        return state

    def __setstate__(self, state):
        from workbench.robots.registry import leg_type

        legs = []
        for entry in state["legs"]:
            if entry[0] == "registered":
                cls = leg_type(entry[1])
                leg = cls.__new__(cls)
                leg.__setstate__(entry[2])
                legs.append(leg)
            else:
                legs.append(entry[1])
        self.__dict__.update(state)
        self.legs = tuple(legs)

    @staticmethod
    def fused_leg_types() -> tuple:
        """Every registered leg type the fused kernels may compile (``FUSED``), in the
        registry's order: the dispatch of :func:`workbench.kernels.leg_kernels`."""
        from workbench.robots.registry import leg_type, leg_types

        return tuple(leg_type(t) for t in leg_types() if leg_type(t).FUSED)

    def reach_radius(self) -> float:
        """A radius (m) about the world origin that holds every reachable platform position.

        Over the legs driven along their rail (prismatic actuators): the largest stroke end,
        plus the longest leg reach (the parameters declared with the role ``"reach"``,
        :attr:`Leg.reach`), plus the largest rail offset (the paper's l7,
        :attr:`Leg.rail_offset`). A leg with a rotary actuator (its joint at the rail origin
        ``o``) holds its platform joint within its reach of ``o``: ``|P| <= |o - c| +
        reach``. Every leg bounds the platform: the smallest of these radii."""
        radii = []
        pris = [i for i, leg in enumerate(self.legs) if leg.actuator_kind == "prismatic"]
        if pris:
            radii.append(float(np.max(np.abs(self.strokes[pris]))
                               + max(self.legs[i].reach for i in pris)
                               + max(abs(self.legs[i].rail_offset) for i in pris)))
        radii += [float(np.linalg.norm(leg.o - leg.c) + leg.reach) for leg in self.legs
                  if leg.actuator_kind == "revolute"]
        return min(radii)

    @property
    def levers(self) -> np.ndarray:
        """Each actuator's lever (:attr:`Leg.lever`: 1 for a prismatic actuator, the declared
        arm of a revolute one), shape (3,): the dimensionless J_h^-1 is ``levers[:, None] *
        J_h^-1``."""
        got = self.__dict__.get("_levers")
        if got is None:
            got = self.__dict__["_levers"] = np.array([leg.lever for leg in self.legs])
            got.flags.writeable = False
        return got

    def dimensionless(self, Jinv: np.ndarray) -> np.ndarray:
        """J_h^-1 (N, 3, 3) with each row times its actuator's lever (:attr:`levers`): the
        matrix of the transmission factors and the condition number, without units for any
        kind of actuator. The same array when every lever is 1 (prismatic actuators)."""
        lv = self.levers
        if np.all(lv == 1.0):
            return Jinv
        return Jinv * lv[:, None]

    def link_bodies(self) -> dict:
        """Bodies that are links of the legs: name -> (geometry key of the length, body axis)."""
        return self.description.link_bodies()

    # --- names ---------------------------------------------------------------------------
    @property
    def name(self) -> str:
        return self.description.name

    @property
    def kind(self) -> str:
        return self.description.kind

    @property
    def joint_names(self) -> list[str]:
        """Names of every leg coordinate, leg by leg: q_a, phi2a, phi3a, q_b, ... (the columns
        of ``theta``; :attr:`leg_slices` gives each leg's)."""
        return [n for leg in self.legs for n in leg.joint_names]

    @property
    def actuator_kinds(self) -> tuple[str, ...]:
        """The kind of each actuator q1, q2, q3: ``"prismatic"`` or ``"revolute"``
        (:attr:`Leg.actuator_kind`); a robot may mix them."""
        return tuple(leg.actuator_kind for leg in self.legs)

    def actuator_units(self, quantity: str) -> tuple[str, ...]:
        """The SI unit of an actuator quantity for each actuator q1, q2, q3 (``"q"``, ``"qd"``,
        ``"qdd"``, ``"stroke"``, ``"effort"``, ...: :func:`workbench.robots.units.actuator_unit`),
        e.g. ``("N", "N*m", "N")`` for the efforts of a robot with a rotary second actuator."""
        return tuple(leg.unit(quantity) for leg in self.legs)

    def actuator_unit(self, quantity: str) -> str:
        """One unit for an actuator quantity of every actuator: theirs when they share it,
        else the distinct ones joined by " or " (:func:`workbench.robots.units.common_unit`)."""
        from workbench.robots.units import common_unit

        return common_unit(self.actuator_units(quantity))

    @property
    def body_names(self) -> list[str]:
        return [n for leg in self.legs for n in leg.body_names] + ["platform", "payload"]

    # --- array layer ---------------------------------------------------------------------
    def solve_ik(self, P: np.ndarray):
        """Inverse geometric model (eq. 2 or 3) and J_h^-1 (eq. 5 or 6).

        Parameters
        ----------
        P : ndarray, shape (N, 3)

        Returns
        -------
        q : ndarray, shape (N, 3)
        Jinv : ndarray, shape (N, 3, 3)
            ``dq/dP``.
        ok : ndarray of bool, shape (N,)
            IGM real (no limit checks).
        """
        n = len(P)
        q = np.empty((n, 3))
        Jinv = np.empty((n, 3, 3))
        ok = np.ones(n, bool)
        with np.errstate(divide="ignore", invalid="ignore"):
            for i, leg in enumerate(self.legs):
                qi, row, oki = leg.ik_row(P)
                q[:, i] = qi
                Jinv[:, i, :] = row
                ok &= oki
        return q, Jinv, ok

    def velocity_matrices(self, P: np.ndarray):
        """``A v = B qdot``: A rows are the leg constraint directions, B diagonal.

        Each leg gives its row (``Leg.velocity_row``, from its row ``r`` of J_h^-1): ``r^T /
        |r|`` and ``B_ii = 1 / |r|`` (a parallelogram leg: ``u^T``, the unit bar direction, and
        ``u.e``; a decoupled leg: ``e^T`` and 1).

        Returns
        -------
        A : ndarray, shape (N, 3, 3)
        B : ndarray, shape (N, 3, 3)
        ok : ndarray of bool, shape (N,)
        """
        n = len(P)
        A = np.empty((n, 3, 3))
        B = np.zeros((n, 3, 3))
        ok = np.ones(n, bool)
        with np.errstate(divide="ignore", invalid="ignore"):
            for i, leg in enumerate(self.legs):
                A[:, i, :], B[:, i, i], oki = leg.velocity_row(P)
                ok &= oki
        return A, B, ok

    def inverse_jacobian_dot_v(self, P: np.ndarray, v: np.ndarray) -> np.ndarray:
        """``(d/dt J_h^-1) v``, shape (N, 3), so that ``qddot = J_h^-1 a + (J_h^-1)' v``."""
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.stack([leg.ik_row_dot(P, v) for leg in self.legs], -1)

    def joint_coordinates(self, P: np.ndarray):
        """All leg coordinates (q, phi2, phi3 per leg of the bundled types) for platform
        positions.

        Returns
        -------
        theta : ndarray, shape (N, n_theta)
            ``n_theta``: the sum of the legs' ``n_coordinates`` (9 for three 3-coordinate legs).
        ok : ndarray of bool, shape (N,)
        """
        thetas, oks = [], []
        with np.errstate(divide="ignore", invalid="ignore"):
            for leg in self.legs:
                th, ok = leg.inverse(P)
                thetas.append(th)
                oks.append(ok)
        return np.concatenate(thetas, -1), np.logical_and.reduce(oks)

    def passive_joint_values(self, theta: np.ndarray) -> dict:
        """Passive joint angles of the first pose of ``theta`` (N, n_theta), rad, by name
        (``phi2a``, ``phi3a``, ...: the names of the joint-limit table)."""
        out = {}
        for sl, leg in zip(self.leg_slices, self.legs):
            th = theta[0, sl]
            for j, name in enumerate(leg.joint_names):
                if j not in leg.actuated_coordinates:
                    out[name] = float(th[j])
        return out

    @property
    def actuator_indices(self) -> list[int]:
        """Index in ``theta`` of each actuator coordinate q1, q2, q3."""
        return [s.start + leg.actuated_coordinates[0] for s, leg in zip(self.leg_slices, self.legs)]

    @property
    def leg_slices(self) -> list[slice]:
        """Slice of each leg's coordinates in the stacked leg coordinates ``theta``."""
        out, k = [], 0
        for leg in self.legs:
            out.append(slice(k, k + leg.n_coordinates))
            k += leg.n_coordinates
        return out

    def joint_rates(self, theta: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Leg coordinate rates from the platform velocity, (N, n_theta): ``[J_i; G_i]
        thetadot_i = [v; 0]`` (``J_i^-1 v`` for a leg without constraints)."""
        return np.concatenate([_leg_solve(leg, theta[:, s], v)
                               for s, leg in zip(self.leg_slices, self.legs)], -1)

    def joint_accelerations(self, theta, dtheta, a) -> np.ndarray:
        """``[J_i; G_i] thetaddot_i = [a - Jdot_i thetadot_i; 0]`` (the constraints are linear),
        shape (N, n_theta)."""
        return np.concatenate([
            _leg_solve(leg, theta[:, s], a - leg.jacobian_dot_rate(theta[:, s], dtheta[:, s]))
            for s, leg in zip(self.leg_slices, self.legs)], -1)

    def motion(self, P, v, a):
        """Full joint-space motion for platform motion (x, v, a).

        Returns
        -------
        theta, dtheta, ddtheta : ndarray, shape (N, n_theta)
        ok : ndarray of bool, shape (N,)
        """
        theta, ok = self.joint_coordinates(P)
        # unreachable rows are evaluated at the home pose's coordinates (a regular
        # configuration: zero angles can be singular for a leg) and then set to NaN
        home = self.__dict__.get("_home_theta")
        if home is None:
            home = self.__dict__["_home_theta"] = self.joint_coordinates(
                np.array([self.HOME], float))[0][0]
        th = np.where(ok[:, None], theta, home)
        dth = self.joint_rates(th, v)
        ddth = self.joint_accelerations(th, dth, a)
        if not ok.all():
            dth = np.where(ok[:, None], dth, np.nan)
            ddth = np.where(ok[:, None], ddth, np.nan)
        return theta, dth, ddth, ok

    def within_limits(self, P: np.ndarray, q: np.ndarray | None = None):
        """Masks of the limits at each pose.

        Returns
        -------
        dict
            ``igm`` (IGM real), ``stroke`` (every actuator in its stroke), ``passive``
            (every passive joint in its limits), ``assembly`` (det A of the sign it has at the
            home pose: see :meth:`same_assembly_as_home`), ``all``.
        """
        theta, igm = self.joint_coordinates(P)
        if q is None:
            q = theta[:, self.actuator_indices]
        with np.errstate(invalid="ignore"):
            stroke = np.all((q >= self.strokes[:, 0]) & (q <= self.strokes[:, 1]), axis=1)
            passive = np.ones(len(P), bool)
            for s, leg in zip(self.leg_slices, self.legs):
                passive &= leg.passive_in_limits(theta[:, s], self.joint_limits)
        stroke &= igm
        passive &= igm
        assembly = igm & self.same_assembly_as_home(P)
        return {"igm": igm, "stroke": stroke, "passive": passive, "assembly": assembly,
                "all": igm & stroke & passive & assembly}

    #: Platform position the robot is assembled in (m); its assembly mode is the reference.
    HOME = (0.0, 0.0, 0.0)

    #: whether poses must share the home pose's assembly mode (False counts both modes, e.g.
    #: to compare with a closed-form solid that does)
    assembly_criterion = True

    def same_assembly_as_home(self, P: np.ndarray) -> np.ndarray:
        """Poses on the home side of the parallel singularity, shape (N,) bool.

        With the IGM branch fixed (the working mode), the robot moves continuously only where
        det A keeps the sign it has at :attr:`HOME`: a pose with det A of the other sign (or 0)
        lies beyond a parallel singularity (type 2, det A = 0) and cannot be reached from the
        home pose without crossing it, so it is not in the workspace. A is the matrix of
        ``A v = B qdot`` (:meth:`velocity_matrices`).
        """
        from workbench.linalg3 import det3

        if not self.assembly_criterion:
            return np.ones(len(np.atleast_2d(P)), bool)
        home = getattr(self, "_home_det_sign", None)
        if home is None:
            A0, _, ok0 = self.velocity_matrices(np.array([self.HOME], float))
            d0 = float(det3(A0)[0]) if ok0[0] else 0.0
            home = self._home_det_sign = (1.0 if d0 > 0 else -1.0 if d0 < 0 else 0.0)
        A, _, ok = self.velocity_matrices(np.asarray(P, float))
        with np.errstate(invalid="ignore"):
            return ok & (det3(A) * home > 0)

    def body_frames(self, theta: np.ndarray) -> dict:
        """Every body frame from the leg coordinates (see :mod:`workbench.robots.legs`).

        The platform and payload frames sit at P (from the platform leg), world-aligned.

        Returns
        -------
        dict of str to (R (N, 3, 3), origin (N, 3))
        """
        out = {}
        sl = self.leg_slices
        for s, leg in zip(sl, self.legs):
            out.update(leg.body_frames(theta[:, s]))
        leg = self.legs[self.PLATFORM_LEG]
        P = leg.point(theta[:, sl[self.PLATFORM_LEG]])
        I = np.broadcast_to(np.eye(3), (len(P), 3, 3))
        out["platform"] = (I, P)
        out["payload"] = (I, P)
        return out

    def body_com_positions(self, theta: np.ndarray) -> dict:
        """Centre of mass of every body in world coordinates, dict of (N, 3)."""
        frames = self.body_frames(theta)
        return {k: o + R @ self.bodies[k].com for k, (R, o) in frames.items()}

    def constraint_residual(self, theta: np.ndarray) -> np.ndarray:
        """The loop-closure equations Gamma (eq. 9, 10, re-derived), then the legs' own
        constraints (:class:`workbench.robots.chain.Constraint`), shape (N, 3 (n_legs - 1) + m).

        ``Gamma = [P_a(theta_a) - P_b(theta_b); P_a(theta_a) - P_c(theta_c); G_i theta_i ...]``.
        """
        sl = self.leg_slices
        Pa = self.legs[0].point(theta[:, sl[0]])
        rows = [Pa - leg.point(theta[:, s]) for leg, s in zip(self.legs[1:], sl[1:])]
        rows += [leg.constraint_residual(theta[:, s]) for leg, s in zip(self.legs, sl)
                 if len(leg.CONSTRAINT_MATRIX)]
        return np.concatenate(rows, -1)

    @property
    def n_constraints(self) -> int:
        """Rows of :meth:`constraint_residual`: the platform closures and the legs' own."""
        return 3 * (len(self.legs) - 1) + sum(len(leg.CONSTRAINT_MATRIX) for leg in self.legs)

    def constraint_jacobian(self, theta: np.ndarray) -> np.ndarray:
        """dGamma/dtheta, shape (N, n_constraints, n_theta)."""
        n = len(theta)
        sl = self.leg_slices
        Ja = self.legs[0].jacobian(theta[:, sl[0]])
        G = np.zeros((n, self.n_constraints, sl[-1].stop))
        for k, (leg, s) in enumerate(zip(self.legs[1:], sl[1:])):
            G[:, 3 * k:3 * k + 3, sl[0]] = Ja
            G[:, 3 * k:3 * k + 3, s] = -leg.jacobian(theta[:, s])
        r = 3 * (len(self.legs) - 1)
        for leg, s in zip(self.legs, sl):
            m = len(leg.CONSTRAINT_MATRIX)
            if m:
                G[:, r:r + m, s] = leg.CONSTRAINT_MATRIX
                r += m
        return G

    def _forward(self, q: np.ndarray):
        """Closed-form forward geometric model from the legs' constraints.

        Each actuator value alone puts the platform point on a plane (decoupled leg:
        ``e . P = d``) or a sphere (parallelogram leg: ``|P - m| = l4``). The planes and the
        differences of the spheres' equations to the first sphere's are linear: two of them
        give a line ``P0 + t n``, which meets the first sphere in two points, mirror images
        through the span of the sphere centres (with three spheres, the plane of the centres).
        The reference assembly mode is the root on the side of that span opposite to where the
        parallelogram legs' rails point (``(P - P_mid) . sum(e_i) < 0``): the Orthoglide's
        platform on the origin side of the plane of the slider centres, a linear delta's
        platform below its carriages (det A keeps its sign in this mode). Decoupled legs
        only (three planes): one linear solve. A leg type without a closed-form constraint
        makes the whole model fall back to a Newton solve from the reference pose P = 0.
        """
        cons = self._fk_constraints(q)
        if cons is None:
            return self._forward_newton(q)
        planes, spheres, sdir = cons
        with np.errstate(divide="ignore", invalid="ignore"):
            if not spheres:
                A = np.stack([p[0] for p in planes], 1)
                b = np.stack([p[1] for p in planes], 1)
                det = np.linalg.det(A)
                ok = np.abs(det) > 1e-12
                P = np.linalg.solve(np.where(ok[:, None, None], A, np.eye(3)), b[..., None])[..., 0]
                return np.where(ok[:, None], P, 0.0), ok
            m1, r1 = spheres[0]
            rows = [p[0] for p in planes]
            rhs = [p[1] for p in planes]
            for m, r in spheres[1:]:
                rows.append(2.0 * (m - m1))
                rhs.append(r1 * r1 - r * r + np.einsum("ni,ni->n", m, m)
                           - np.einsum("ni,ni->n", m1, m1))
            A = np.stack(rows, 1)                                    # (N, 2, 3)
            b = np.stack(rhs, 1)                                     # (N, 2)
            nvec = np.cross(A[:, 0], A[:, 1])
            nn = np.einsum("ni,ni->n", nvec, nvec)
            AAt = A @ np.swapaxes(A, 1, 2)
            ok = nn > 1e-24
            AAt = np.where(ok[:, None, None], AAt, np.eye(2))
            # the 2 x 2 system by Cramer's rule (its determinant is |n|^2 > 0 where ok)
            a00, a01, a11 = AAt[:, 0, 0], AAt[:, 0, 1], AAt[:, 1, 1]
            det2 = a00 * a11 - a01 * a01
            y0 = (a11 * b[:, 0] - a01 * b[:, 1]) / det2
            y1 = (a00 * b[:, 1] - a01 * b[:, 0]) / det2
            P0 = A[:, 0] * y0[:, None] + A[:, 1] * y1[:, None]
            d = P0 - m1
            t_mid = -np.einsum("ni,ni->n", nvec, d) / nn
            Pm = P0 + t_mid[:, None] * nvec
            h2 = (r1 * r1 - np.einsum("ni,ni->n", Pm - m1, Pm - m1)) / nn
            ok &= h2 >= 0
            h = np.sqrt(np.where(ok, h2, 0.0))
            side = nvec @ sdir
            sgn = np.where(side > 0, -1.0, 1.0)
            P = Pm + (sgn * h)[:, None] * nvec
        ok &= np.all(np.isfinite(P), axis=1)
        return np.where(ok[:, None], P, 0.0), ok

    def _fk_constraints(self, q: np.ndarray):
        """The legs' constraints at actuator values q (N, 3) (``Leg.fk_constraint``): planes
        ``[(normal (N, 3), offset (N,))]``, spheres ``[(centre (N, 3), radius)]`` and the sum
        of the sphere legs' rail directions (the side of the reference assembly mode); None
        when a leg has no closed-form constraint."""
        n = len(q)
        planes, spheres, sdir = [], [], np.zeros(3)
        for i, leg in enumerate(self.legs):
            con = leg.fk_constraint(q[:, i])
            if con is None:
                return None
            if con[0] == "plane":
                planes.append((np.broadcast_to(con[1], (n, 3)), con[2]))
            else:
                spheres.append((con[1], con[2]))
                sdir = sdir + leg.e
        return planes, spheres, sdir

    def _forward_newton(self, q: np.ndarray, steps: int = 40):
        """Forward model by Newton's method on the IGM from the reference pose P = 0."""
        P = np.zeros((len(q), 3))
        for _ in range(steps):
            qc, Jinv, ok = self.solve_ik(P)
            Jinv_s = np.where(ok[:, None, None], Jinv, np.eye(3))
            P = P + np.where(ok[:, None], np.linalg.solve(Jinv_s, (q - qc)[..., None])[..., 0], 0)
        qc, _, ok = self.solve_ik(P)
        ok &= np.all(np.abs(qc - q) < 1e-9, axis=1)
        return np.where(ok[:, None], P, 0.0), ok

    def forward_arrays(self, q: np.ndarray):
        """Forward geometric model in the reference assembly mode (:meth:`_forward`),
        Newton-polished; a pose is kept when the IGM at it gives back q (to 1e-9 m).

        Where the fused kernels cover the robot, the legs' constraints are evaluated here
        (:meth:`_fk_constraints`, blocks of :data:`FORWARD_BLOCK` poses) and the rest runs in
        one pass per pose on every core (:func:`workbench.kernels.forward`: the closed form,
        the IGM, the polish and the check, the same steps as here). Otherwise in cache-sized
        chunks (:data:`workbench.linalg3.CHUNK` poses): the closed form's temporaries stay in
        cache, and each Newton step solves its 3 x 3 system by the adjugate formula.

        Returns
        -------
        P : ndarray, shape (N, 3)
        ok : ndarray of bool, shape (N,)
        """
        from workbench.linalg3 import CHUNK

        q = np.asarray(q, float).reshape(-1, 3)
        n = len(q)
        P = np.empty((n, 3))
        ok = np.empty(n, bool)
        fused = _kernels.robot_table(self) is not None      # three legs the kernels cover
        step = FORWARD_BLOCK if fused else CHUNK
        for s in range(0, n, step):
            sl = slice(s, min(n, s + step))
            cons = self._fk_constraints(q[sl]) if fused else None
            out = None if cons is None else _kernels.forward(self, q[sl], *cons)
            P[sl], ok[sl] = self._forward_polished(q[sl]) if out is None else out
        return P, ok

    def _igm(self, P):
        """``(q, J_h^-1, ok)`` of :meth:`solve_ik`, from the fused kernels when they cover the
        robot (they reproduce it: :func:`workbench.kernels.robot_table` checks them)."""
        out = _kernels.solve_ik(self, P)
        return self.solve_ik(P) if out is None else out[:3]

    def _forward_polished(self, q: np.ndarray):
        """:meth:`_forward` and Newton steps on the IGM residual (at most two): a row whose
        residual is within rounding (8 ulp of its actuator values), from the closed form or
        after a step, is done, since one more step could only move it by rounding; the IGM of
        its last pose is the check (back to q within 1e-9 m)."""
        P, ok = self._forward(q)
        Pw = np.where(ok[:, None], P, 0.0)
        qc, Jinv, okc = self._igm(Pw)
        tiny = 8.0 * np.finfo(float).eps * (1.0 + np.abs(q)).max(axis=1)
        with np.errstate(invalid="ignore"):
            res = np.abs(qc - q).max(axis=1)
        # a closed-form pose already within rounding is done (the IGM there is its check)
        done = res <= tiny
        ok &= okc | ~done
        more = ok & ~done
        todo = np.flatnonzero(more)
        qc, Jinv, okc = qc[more], Jinv[more], okc[more]
        for _ in range(2):
            if not len(todo):
                break
            good = ok[todo] & okc
            Pw[todo] = Pw[todo] + _newton_step(Jinv, np.where(good[:, None], q[todo] - qc, 0.0),
                                               good)
            qc, Jinv, okc = self._igm(Pw[todo])
            with np.errstate(invalid="ignore"):
                res = np.abs(qc - q[todo]).max(axis=1)
            ok[todo] &= okc & (res < 1e-9)
            more = ok[todo] & ~(res <= tiny[todo])
            todo, qc, Jinv, okc = todo[more], qc[more], Jinv[more], okc[more]
        return np.where(ok[:, None], Pw, np.nan), ok

    # --- public API (masked arrays) ------------------------------------------------------
    def inverse_kinematics(self, points) -> np.ma.MaskedArray:
        """Actuator coordinates q (N, 3) for platform positions (N, 3); unreachable rows masked.

        A pose is reachable when the IGM is real and the actuators and passive joints are
        within their limits.
        """
        P, single = _as_points(points)
        out = _kernels.masked_ik(self, P)          # fused kernel; None: not covered
        if out is None:
            q, _, ok = self.solve_ik(P)
            ok &= self.within_limits(P, q)["all"]
            out = _mask_rows(q, ok)
        return out[0] if single else out

    def forward_kinematics(self, q) -> np.ma.MaskedArray:
        """Platform positions (N, 3) for actuator coordinates (N, 3); rows without an assembly
        in the reference working and assembly modes are masked."""
        Q, single = _as_points(q)
        P, ok = self.forward_arrays(Q)
        out = _mask_rows(P, ok)
        return out[0] if single else out

    def inverse_jacobian(self, points) -> np.ma.MaskedArray:
        """J_h^-1 = dq/dP, shape (N, 3, 3) (eq. 5, 6); rows with a non-real IGM masked."""
        P, single = _as_points(points)
        out = _kernels.masked_inverse_jacobian(self, P)   # fused kernel; None: not covered
        if out is None:
            _, Jinv, ok = self.solve_ik(P)
            out = _mask_rows(Jinv, ok)
        return out[0] if single else out

    def jacobian(self, points) -> np.ma.MaskedArray:
        """J_h, with v = J_h qdot (eq. 1), shape (N, 3, 3); singular or unreachable rows masked."""
        P, single = _as_points(points)
        _, Jinv, ok = self.solve_ik(P)
        det = np.linalg.det(np.where(ok[:, None, None], Jinv, np.eye(3)))
        ok &= np.abs(det) > 1e-12
        J = np.linalg.inv(np.where(ok[:, None, None], Jinv, np.eye(3)))
        out = _mask_rows(J, ok)
        return out[0] if single else out

    def condition_number(self, points) -> np.ma.MaskedArray:
        """2-norm condition number of J_h, shape (N,) (closed form, :mod:`workbench.linalg3`).

        kappa(J_h) = kappa(J_h^-1) = sigma_max / sigma_min of the dimensionless J_h^-1 (a rotary
        actuator's row times its lever, :meth:`dimensionless`; J_h^-1 itself for prismatic
        actuators); inf at a singular pose. Computed in
        cache-sized chunks: the temporaries of the closed forms stay in cache.
        """
        from workbench.linalg3 import CHUNK, condition_number3

        P, single = _as_points(points)
        n = len(P)
        c = np.empty(n)
        ok = np.empty(n, bool)
        for k in range(0, n, CHUNK):
            _, Jinv, okk = self.solve_ik(P[k:k + CHUNK])
            c[k:k + CHUNK] = condition_number3(self.dimensionless(Jinv))
            ok[k:k + CHUNK] = okk
        out = np.ma.MaskedArray(np.where(ok, c, 0.0), mask=~ok)
        return out[0] if single else out

    def actuator_velocities(self, points, v) -> np.ndarray:
        """qdot = J_h^-1 v, shape (N, 3)."""
        P, _ = _as_points(points)
        _, Jinv, _ = self.solve_ik(P)
        return (Jinv @ np.atleast_2d(v)[..., None])[..., 0]

    def actuator_accelerations(self, points, v, a) -> np.ndarray:
        """qddot = J_h^-1 a + (J_h^-1)' v, shape (N, 3)."""
        P, _ = _as_points(points)
        v, a = np.atleast_2d(v), np.atleast_2d(a)
        _, Jinv, _ = self.solve_ik(P)
        return (Jinv @ a[..., None])[..., 0] + self.inverse_jacobian_dot_v(P, v)

    def __repr__(self) -> str:
        return f"<{type(self).__name__} {self.name!r} kind={self.kind!r}>"
