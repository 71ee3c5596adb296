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

from workbench.robots.description import RobotDescription
from workbench.robots.legs import Leg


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


class ParallelRobot:
    """A translational parallel robot built from a :class:`RobotDescription`.

    Subclasses (one per architecture) set ``KIND``, ``GEOMETRY``, ``PASSIVE_JOINTS``,
    ``BODIES``, build ``self.legs`` and implement :meth:`_forward` (closed-form FK).

    Attributes
    ----------
    legs : tuple of Leg
        Legs a, b, c; leg i drives actuator q_{i+1}.
    description : RobotDescription
    """

    KIND = "abstract"
    TITLE = "parallel robot"
    GEOMETRY: dict = {}
    PASSIVE_JOINTS: tuple[str, ...] = ()
    BODIES: tuple[str, ...] = ()
    #: the leg that carries the platform in a tree model (Pinocchio/PyBullet)
    PLATFORM_LEG = 0
    #: leg classes of legs a, b, c (their ``LINKS`` say which bodies follow which length)
    LEG_TYPES: tuple = ()

    @classmethod
    def link_bodies(cls) -> dict:
        """Bodies that are links of the legs: name -> (geometry key of the length, body axis)."""
        return {f"{role}_{L}": (f"{key}{L}", axis)
                for L, leg in zip("abc", cls.LEG_TYPES) for role, (key, axis) in leg.LINKS.items()}

    def __init__(self, description: RobotDescription):
        self.description = description
        self.geometry = dict(description.geometry)
        self.legs: tuple[Leg, ...] = self._build_legs(self.geometry)
        self.bodies = description.bodies
        self.strokes = np.array([description.strokes[k] for k in ("q1", "q2", "q3")])
        self.joint_limits = dict(description.joint_limits)

    # --- to implement -------------------------------------------------------------------
    @classmethod
    def check_geometry(cls, geometry: dict) -> list[tuple[str, str]]:
        """Extra consistency checks: list of (key path, message)."""
        return []

    def _build_legs(self, geometry) -> tuple[Leg, ...]:
        raise NotImplementedError

    def _forward(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        raise NotImplementedError

    # --- names ---------------------------------------------------------------------------
    @property
    def name(self) -> str:
        return self.description.name

    @property
    def kind(self) -> str:
        return self.description.kind

    @property
    def joint_names(self) -> list[str]:
        """Names of the 9 leg coordinates, leg by leg: q_a, phi2a, phi3a, q_b, ..."""
        return [n for leg in self.legs for n in leg.joint_names]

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
                qi, row, _, oki = leg.ik_row(P)
                q[:, i] = qi
                Jinv[:, i, :] = row
                ok &= oki
        return q, Jinv, ok

    def velocity_matrices(self, P: np.ndarray):
        """``A v = B qdot``: A rows are the leg constraint directions, B diagonal.

        For a PRPaR leg the row is ``u^T`` (unit bar direction) and ``B_ii = u.e``; for a PRRR
        leg the row is ``e^T`` and ``B_ii = 1``.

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
        """All 9 leg coordinates (q, phi2, phi3 per leg) for platform positions.

        Returns
        -------
        theta : ndarray, shape (N, 9)
        ok : ndarray of bool, shape (N,)
        """
        thetas, oks = [], []
        with np.errstate(divide="ignore", invalid="ignore"):
            for leg in self.legs:
                th, _, ok = leg.inverse(P)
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
    def leg_slices(self) -> list[slice]:
        """Slice of each leg's coordinates in the stacked leg coordinates ``theta``."""
        out, k = [], 0
        for leg in self.legs:
            out.append(slice(k, k + leg.n_coordinates))
            k += leg.n_coordinates
        return out

    def joint_rates(self, theta: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Leg coordinate rates from the platform velocity: ``thetadot_i = J_i^-1 v``, (N, 9)."""
        out = []
        for i, leg in enumerate(self.legs):
            out.append(np.linalg.solve(leg.jacobian(theta[:, 3 * i:3 * i + 3]), v[..., None])[..., 0])
        return np.concatenate(out, -1)

    def joint_accelerations(self, theta, dtheta, a) -> np.ndarray:
        """``thetaddot_i = J_i^-1 (a - Jdot_i thetadot_i)``, shape (N, 9)."""
        out = []
        for i, leg in enumerate(self.legs):
            th, dth = theta[:, 3 * i:3 * i + 3], dtheta[:, 3 * i:3 * i + 3]
            rhs = a - leg.jacobian_dot_rate(th, dth)
            out.append(np.linalg.solve(leg.jacobian(th), rhs[..., None])[..., 0])
        return np.concatenate(out, -1)

    def motion(self, P, v, a):
        """Full joint-space motion for platform motion (x, v, a).

        Returns
        -------
        theta, dtheta, ddtheta : ndarray, shape (N, 9)
        ok : ndarray of bool, shape (N,)
        """
        theta, ok = self.joint_coordinates(P)
        th = np.where(ok[:, None], theta, 0.0)
        dth = self.joint_rates(th, v)
        ddth = self.joint_accelerations(th, dth, a)
        return theta, dth, ddth, ok

    def within_limits(self, P: np.ndarray, q: np.ndarray | None = None):
        """Masks of the limits at each pose.

        Returns
        -------
        dict
            ``igm`` (IGM real), ``stroke`` (every actuator in its stroke), ``passive``
            (every passive joint in its limits), ``all``.
        """
        theta, igm = self.joint_coordinates(P)
        if q is None:
            q = theta[:, [0, 3, 6]]
        with np.errstate(invalid="ignore"):
            stroke = np.all((q >= self.strokes[:, 0]) & (q <= self.strokes[:, 1]), axis=1)
            passive = np.ones(len(P), bool)
            for i, leg in enumerate(self.legs):
                passive &= leg.passive_in_limits(theta[:, 3 * i:3 * i + 3], self.joint_limits)
        stroke &= igm
        passive &= igm
        return {"igm": igm, "stroke": stroke, "passive": passive, "all": igm & stroke & passive}

    def body_frames(self, theta: np.ndarray) -> dict:
        """Every body frame from the leg coordinates (see :mod:`workbench.robots.legs`).

        The platform and payload frames sit at P (from the platform leg), world-aligned.

        Returns
        -------
        dict of str to (R (N, 3, 3), origin (N, 3))
        """
        out = {}
        for i, leg in enumerate(self.legs):
            out.update(leg.body_frames(theta[:, 3 * i:3 * i + 3]))
        leg = self.legs[self.PLATFORM_LEG]
        i = self.PLATFORM_LEG
        P = leg.point(theta[:, 3 * i:3 * i + 3])
        I = np.broadcast_to(np.eye(3), (len(P), 3, 3))
        out["platform"] = (I, P)
        out["payload"] = (I, P)
        return out

    def body_com_positions(self, theta: np.ndarray) -> dict:
        """Centre of mass of every body in world coordinates, dict of (N, 3)."""
        frames = self.body_frames(theta)
        return {k: o + R @ self.bodies[k].com for k, (R, o) in frames.items()}

    def constraint_residual(self, theta: np.ndarray) -> np.ndarray:
        """The 6 loop-closure equations Gamma (eq. 9, 10, re-derived), shape (N, 6).

        ``Gamma = [P_a(theta_a) - P_b(theta_b); P_a(theta_a) - P_c(theta_c)]``.
        """
        Pa = self.legs[0].point(theta[:, 0:3])
        Pb = self.legs[1].point(theta[:, 3:6])
        Pc = self.legs[2].point(theta[:, 6:9])
        return np.concatenate([Pa - Pb, Pa - Pc], -1)

    def constraint_jacobian(self, theta: np.ndarray) -> np.ndarray:
        """dGamma/dtheta, shape (N, 6, 9)."""
        n = len(theta)
        Ja = self.legs[0].jacobian(theta[:, 0:3])
        Jb = self.legs[1].jacobian(theta[:, 3:6])
        Jc = self.legs[2].jacobian(theta[:, 6:9])
        G = np.zeros((n, 6, 9))
        G[:, 0:3, 0:3] = Ja
        G[:, 0:3, 3:6] = -Jb
        G[:, 3:6, 0:3] = Ja
        G[:, 3:6, 6:9] = -Jc
        return G

    def forward_arrays(self, q: np.ndarray):
        """Closed-form forward geometric model in the reference assembly mode, Newton-polished.

        Returns
        -------
        P : ndarray, shape (N, 3)
        ok : ndarray of bool, shape (N,)
        """
        P, ok = self._forward(q)
        # two Newton steps on the IGM residual bring the closed form to machine precision
        Pw = np.where(ok[:, None], P, 0.0)
        for _ in range(2):
            qc, Jinv, okc = self.solve_ik(Pw)
            good = ok & okc
            Jinv_s = np.where(good[:, None, None], Jinv, np.eye(3))
            dq = np.where(good[:, None], q - qc, 0.0)
            Pw = Pw + np.linalg.solve(Jinv_s, dq[..., None])[..., 0]
        _, _, okf = self.solve_ik(Pw)
        A, _, _ = self.velocity_matrices(Pw)
        ok = ok & okf & (np.linalg.det(A) > 0)
        return np.where(ok[:, None], Pw, np.nan), ok

    # --- public API (masked arrays) ------------------------------------------------------
    def inverse_kinematics(self, points) -> np.ma.MaskedArray:
        """Actuator coordinates q (N, 3) for platform positions (N, 3); unreachable rows masked.

        A pose is reachable when the IGM is real and the actuators and passive joints are
        within their limits.
        """
        P, single = _as_points(points)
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

        kappa(J_h) = kappa(J_h^-1) = sigma_max / sigma_min; inf at a singular pose. Computed in
        cache-sized chunks: the temporaries of the closed forms stay in cache.
        """
        from workbench.linalg3 import CHUNK, condition_number3

        P, single = _as_points(points)
        n = len(P)
        c = np.empty(n)
        ok = np.empty(n, bool)
        for k in range(0, n, CHUNK):
            _, Jinv, okk = self.solve_ik(P[k:k + CHUNK])
            c[k:k + CHUNK] = condition_number3(Jinv)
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
