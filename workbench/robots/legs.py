"""The leg protocol, vectorised over N poses; everything but a leg type's closed-form inverse is
computed from its declared kinematic chain.

Conventions (SI units, radians)
-------------------------------
Each leg ``i`` sits on a rail of origin ``o`` and unit direction ``e`` (world coordinates; rails
need not be orthogonal nor pass through the origin) with a right-handed leg frame
``E = [e, f, g]`` (columns; ``f`` the file's ``first_axis``, ``g = e x f``). The platform keeps
its orientation; ``P`` is the platform reference point (tool centre point). Leg ``i`` meets the
platform at ``C = P + c`` (``c``: the attachment point) and its slider joint centre is at
``B = o + q e``. Points are handled in leg coordinates of ``C - o = P + c - o``; the paper's
offset is ``l7 = (c - o) . e`` (eq. 2, 3: ``q = P.e + sqrt(l4^2 - (P.f)^2 - (P.g)^2) + l7`` on
the Orthoglide, where ``o`` and ``c`` lie on the rail).

A leg type is one declaration file in :mod:`workbench.robots.legtypes` (found by the registry:
adding a file adds the type). It declares

* ``CHAIN``: its joints, bodies, closures and platform end (:mod:`workbench.robots.chain`); the
  body frames, ``point``, ``jacobian``, ``jacobian_dot_rate``, the line drawing, the body roles,
  the link bodies, the number of leg coordinates and the joint names all follow from it here;
* ``PARAMS``: its geometry parameters (the robot file's [geometry] keys);
* its closed-form inverse: ``inverse``, ``ik_row``, ``ik_row_dot``, ``velocity_row`` and
  ``fk_constraint`` (what the actuator alone says about P), with ``CONSTRAINT`` naming the kind
  ``fk_constraint`` returns and ``KERNEL`` the fused numba closed form of :mod:`workbench.kernels`
  that reproduces its inverse (None: the numpy path; the kernels check they agree).

Joint names: leg coordinate ``name`` of leg ``L`` is ``name_L`` when actuated (``q_a``), else
``nameL`` (``phi2a``: the keys of the joint-limit table).
"""

from __future__ import annotations

import numpy as np

from workbench.robots.chain import Chain, Numeric


class Leg:
    """Common interface of a leg; a leg type declares ``CHAIN``, ``PARAMS`` and its inverse.

    Parameters
    ----------
    label : str
        ``"a"``, ``"b"`` or ``"c"``.
    frame : array-like, shape (3, 3)
        Columns e, f, g of the leg frame in world coordinates.
    params : dict
        The leg's geometry parameters (names of ``PARAMS``).
    origin, attachment : array-like, shape (3,)
        Rail origin ``o`` and attachment point ``c``.
    """

    type_name = "leg"
    #: the kinematic chain (the one declaration of the leg's structure)
    CHAIN: Chain | None = None
    #: the fused closed form of :mod:`workbench.kernels` for this leg's inverse, or None (numpy
    #: path): "sphere" (``|C - B| = l4``, the parallelogram leg's IGM; parameter ``l4``) or
    #: "planar2r" (a planar 2R arm on the slider; ``l3``, ``l4``, ``elbow``), both for the leg
    #: coordinates (q, phi2, phi3); the kernels check once per geometry that they reproduce the
    #: leg's own formulas
    KERNEL: str | None = None
    #: kind of :meth:`fk_constraint` ("sphere", "plane") or None (no closed form: Newton)
    CONSTRAINT: str | None = None
    #: name of this leg's own singularity (``{L}``: the leg label), for maps and reports
    serial_singularity = "leg {L}"
    #: geometry parameters: name -> spec (``key``: the [geometry] key, ``{L}`` the leg label;
    #: ``kind``: length, number or sign; optional ``default``; ``doc``)
    PARAMS: dict = {}

    # derived from CHAIN when a leg type is declared (__init_subclass__)
    #: the bodies of this leg type (roles; body names are ``role_label``)
    BODY_ROLES: tuple[str, ...] = ()
    #: link bodies: role -> (length parameter, body-frame axis along which the link runs)
    LINKS: dict = {}
    n_coordinates = 0
    actuated_coordinates: tuple = ()
    #: ``G`` of the chain's constraints ``G theta = 0``, shape (m, n_coordinates) (m = 0: none)
    CONSTRAINT_MATRIX: np.ndarray = np.zeros((0, 0))

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        chain = cls.__dict__.get("CHAIN")
        if chain is not None:
            if chain.n_independent != 3 or len(chain.actuated) != 1:
                raise TypeError(
                    f"leg type {cls.__name__} ({cls.__module__}): its chain declares "
                    f"{chain.n_coordinates} coordinates, {len(chain.constraints)} constraints "
                    f"and {len(chain.actuated)} actuated; a leg of a translational platform "
                    "has 3 independent coordinates (coordinates less constraints) with 1 "
                    "actuated: declare a Constraint for each coordinate beyond 3 (as "
                    "legtypes/prrr_hinge.py does for its platform hinge), or give a joint that "
                    "follows the others its value as their combination (as legtypes/prpar.py "
                    "does for the parallelogram)")
            cls.BODY_ROLES = chain.roles
            cls.LINKS = chain.links()
            cls.n_coordinates = chain.n_coordinates
            cls.actuated_coordinates = tuple(chain.actuated)
            cls.CONSTRAINT_MATRIX = chain.constraint_matrix()
            cls.CONSTRAINT_MATRIX.flags.writeable = False

    def __init__(self, label: str, frame, params: dict, origin=(0.0, 0.0, 0.0),
                 attachment=(0.0, 0.0, 0.0)):
        self.label = label
        self.E = np.asarray(frame, dtype=float)
        self.e, self.f, self.g = self.E[:, 0], self.E[:, 1], self.E[:, 2]
        #: rail origin o (world, m): the slider joint centre at q = 0 is ``B = o + q e``
        self.o = np.asarray(origin, dtype=float)
        #: attachment point c (platform frame = world axes, m): the leg meets the platform at
        #: ``C = P + c``
        self.c = np.asarray(attachment, dtype=float)
        self.params = dict(params)
        for k, v in self.params.items():
            setattr(self, k, float(v))
        self.joint_names = self.coordinate_names(label)
        self.body_names = tuple(f"{role}_{label}" for role in self.BODY_ROLES)
        self.chain = Numeric(self.CHAIN, self.params, self.E, self.o)

    @classmethod
    def coordinate_names(cls, label: str) -> tuple[str, ...]:
        """The robot's names of this leg's coordinates (``q_a``, ``phi2a``, ...)."""
        act = cls.CHAIN.actuated
        return tuple(f"{c}_{label}" if k in act else f"{c}{label}"
                     for k, c in enumerate(cls.CHAIN.coordinates))

    @property
    def l7(self) -> float:
        """The paper's actuator offset: ``q = P.e + l7 + ...`` (eq. 2, 3), ``(c - o).e``, m."""
        return float((self.c - self.o) @ self.e)

    # --- helpers -------------------------------------------------------------------------
    def local(self, P):
        """Platform positions (N, 3) -> leg-frame components of ``C - o = P + c - o``."""
        return (P + (self.c - self.o)) @ self.E

    def world(self, p_local):
        """Leg-frame components (..., 3) -> world vectors."""
        return p_local @ self.E.T

    def slider_position(self, q):
        """Slider joint centre ``B = o + q e``, shape (N, 3), for actuator coordinates q (N,)."""
        return q[:, None] * self.e + self.o

    def fk_constraint(self, q):
        """What the actuator value alone says about P, for the forward model.

        Returns
        -------
        ("sphere", centre (N, 3), radius) or ("plane", normal (3,), offset (N,)) or None
            ``|P - centre| = radius`` or ``normal . P = offset``; None: no closed form (the
            robot solves by Newton).
        """
        return None

    def passive_in_limits(self, theta, limits):
        """Whether the passive joints of this leg are within their limits.

        Parameters
        ----------
        theta : ndarray, shape (N, n_coordinates)
        limits : dict
            ``{"phi2a": (lo, hi), ...}`` in rad; a joint without an entry is limited to
            ``[-pi, pi]``.

        Returns
        -------
        ndarray of bool, shape (N,)
        """
        ok = np.ones(len(theta), bool)
        for j, key in enumerate(self.joint_names):
            if j not in self.actuated_coordinates:
                lo, hi = limits.get(key, (-np.pi, np.pi))
                ok &= (theta[:, j] >= lo) & (theta[:, j] <= hi)
        return ok

    # --- from the chain ------------------------------------------------------------------
    def point(self, theta):
        """Platform point ``P = C - c`` from leg coordinates (N, n_coordinates), shape (N, 3)."""
        return self.chain.end(theta) - self.c

    def jacobian(self, theta):
        """Leg Jacobian dP/dtheta, shape (N, 3, n_coordinates)."""
        return self.chain.jacobian(theta)

    def jacobian_dot_rate(self, theta, dtheta):
        """``Jdot(theta, dtheta) @ dtheta``, shape (N, 3)."""
        return self.chain.jacobian_dot_rate(theta, dtheta)

    def square_jacobian(self, theta, J=None):
        """``[J; G]``: the leg Jacobian over the constraint rows, shape (N, n, n) (``J`` alone
        for a leg without constraints): ``[J; G] thetadot = [v; 0]``."""
        J = self.jacobian(theta) if J is None else J
        G = self.CONSTRAINT_MATRIX
        if not len(G):
            return J
        return np.concatenate([J, np.broadcast_to(G, (len(J),) + G.shape)], 1)

    def constraint_residual(self, theta):
        """``G theta`` of the chain's constraints (angles wrapped to [-pi, pi)), (N, m)."""
        r = np.asarray(theta) @ self.CONSTRAINT_MATRIX.T
        angle = np.array([c.angle for c in self.CHAIN.constraints], bool)
        r[:, angle] = (r[:, angle] + np.pi) % (2 * np.pi) - np.pi
        return r

    def body_frames(self, theta):
        """Body frames of this leg: body name -> (R (N, 3, 3) body-to-world, origin (N, 3))."""
        L = self.label
        return {f"{role}_{L}": f for role, f in self.chain.frames(theta)[0].items()}

    def skeleton(self, theta):
        """Line drawing of the leg, for views and report pictures
        (:meth:`workbench.robots.chain.Numeric.skeleton`).

        Returns
        -------
        segments : ndarray, shape (N, S, 2, 3)
            Every link as a segment (bars, short sides, links), link bodies first.
        joints : ndarray, shape (N, J, 3)
            Joint centres at the segments' ends.
        C : ndarray, shape (N, 3)
            The leg's joint centre on the platform.
        """
        return self.chain.skeleton(theta)
