"""A leg type's kinematic chain, declared once as data, and its numeric evaluation.

A leg type declares its chain (:class:`Chain`) and nothing else about its structure: the body
frames, the URDF tree, the Pinocchio and PyBullet models and the symbolic Lagrange derivation
are all generated from the same declaration.

The chain starts at the leg's **rail frame** (origin ``o``, rotation ``E = [e, f, g]``: the rail
direction, the file's ``first_axis`` and their cross product). Each :class:`Joint` moves its
child body relative to its parent body::

    X_child = X_parent * Trans(origin) * Motion(axis, value) * Trans(child_offset)

* ``origin``: where the joint sits, in the parent body's frame;
* ``axis``: unit joint axis in the parent body's frame (after ``origin``), one of the frame axes
  or their negatives;
* ``Motion``: a rotation by ``value`` about ``axis`` (revolute) or a translation ``value *
  axis`` (prismatic);
* ``value``: the joint value as a linear combination of the leg coordinates,
  ``{coordinate name: coefficient}`` (a parallelogram's second bar and its distal link turn by
  the same coordinate as the first bar, so the tree has more joints than the leg coordinates);
* ``child_offset``: from the joint frame to the child's body frame, in the joint frame (a body
  frame need not sit on its joint: the bars of a parallelogram keep theirs at the platform end).

Lengths are :data:`Length` values: a number (m) or a sum of ``(coefficient, parameter)`` terms
naming the leg type's geometry parameters, e.g. ``((0.5, "w"),)`` for ``w/2``.

Closures (:class:`Closure`) are the points where the tree must meet itself (a parallelogram's
second bar on its distal link) and :class:`End` is where the leg meets the platform: a point of
a body (the leg's attachment point ``C = P + c``), the axis of the leg's last revolute joint in
that body's frame and the value of that joint (the platform keeps its orientation).

A leg has three independent coordinates (the platform point moves in space) plus one for each
declared :class:`Constraint`: a linear relation ``sum(coefficient * coordinate) = 0`` (modulo
2 pi for angles) that the tree does not hold by itself, e.g. a platform hinge declared as a
coordinate of its own, whose value the others fix (``legtypes/prrr_hinge.py``). The solvers
then invert the square ``[J; G]`` (leg Jacobian over the constraint rows) instead of ``J``.

:class:`Numeric` evaluates a chain for one leg (its parameters and rail placement), vectorised
over N poses: the body frames, the platform point, the leg Jacobian ``dC/dtheta`` (revolute
joint: ``coefficient * a x (C - p)``, prismatic: ``coefficient * a``, ``a`` the world axis and
``p`` the joint centre), ``Jdot(theta, dtheta) dtheta`` (the acceleration of C at zero
coordinate accelerations, by the forward recursion of velocities and accelerations along the
bodies) and the line drawing of the leg (:meth:`Numeric.skeleton`).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np

from workbench.linalg3 import cross as _cross

#: a length: a number (m) or ``((coefficient, parameter name), ...)`` summed
Length = object

_AXES = {"x": 0, "y": 1, "z": 2}


@dataclass(frozen=True)
class Joint:
    """One joint of a leg's tree (see the module docstring)."""

    name: str                      # leg-local name; the robot's joint is ``name`` + leg label
    type: str                      # "prismatic" or "revolute"
    parent: str                    # parent body role, or "rail" (the leg's fixed rail frame)
    child: str                     # child body role
    axis: tuple                    # unit axis in the parent body frame, e.g. (0, 0, 1)
    value: dict                    # {coordinate: coefficient}
    origin: tuple = (0.0, 0.0, 0.0)
    child_offset: tuple = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class Body:
    """A body of the leg: its role and, for a link, the length parameter and body-frame axis
    along which the link runs from the body origin (for bodies described relative to a link)."""

    role: str
    link: tuple | None = None      # (length parameter, axis index 0/1/2)


@dataclass(frozen=True)
class Closure:
    """A point of ``child`` (``point``, in its body frame) that must coincide with a point of
    ``parent`` (``parent_point``, in the parent's body frame; by default its origin)."""

    name: str
    parent: str
    child: str
    point: tuple                   # in the child's body frame
    why: str = ""
    parent_point: tuple = (0.0, 0.0, 0.0)   # in the parent's body frame


@dataclass(frozen=True)
class Constraint:
    """A linear relation between leg coordinates that the tree does not hold by itself:
    ``sum(value[c] * c) = 0`` (modulo 2 pi when ``angle``)."""

    name: str
    value: dict                    # {coordinate: coefficient}
    why: str = ""
    angle: bool = True


@dataclass(frozen=True)
class End:
    """Where the leg meets the platform."""

    body: str
    point: tuple                   # C in the body frame
    hinge: tuple                   # axis of the last revolute joint, in the body frame
    value: dict                    # that joint's value: {coordinate: coefficient}


@dataclass(frozen=True)
class Chain:
    """A leg type's kinematic chain."""

    coordinates: tuple             # leg coordinate names, theta order; the actuated one first
    actuated: tuple                # indices of the driven coordinates
    bodies: tuple                  # Body, in tree order
    joints: tuple                  # Joint, parents before children
    end: End
    closures: tuple = field(default_factory=tuple)
    constraints: tuple = field(default_factory=tuple)     # Constraint

    @property
    def roles(self) -> tuple:
        return tuple(b.role for b in self.bodies)

    @property
    def n_coordinates(self) -> int:
        return len(self.coordinates)

    def links(self) -> dict:
        """role -> (length parameter, body-frame axis) of the bodies that are links."""
        return {b.role: b.link for b in self.bodies if b.link is not None}

    @property
    def n_independent(self) -> int:
        """Independent coordinates: the coordinates less the constraints."""
        return self.n_coordinates - len(self.constraints)

    def constraint_matrix(self) -> np.ndarray:
        """``G`` of the constraints ``G theta = 0``, shape (len(constraints), n_coordinates)."""
        return np.array([self.coefficients(c.value) for c in self.constraints],
                        dtype=float).reshape(len(self.constraints), self.n_coordinates)

    def coefficients(self, value: dict) -> np.ndarray:
        """A joint value's coefficients over the leg coordinates, shape (n_coordinates,)."""
        row = np.zeros(self.n_coordinates)
        for name, c in value.items():
            row[self.coordinates.index(name)] += float(c)
        return row


def length(v, params: dict) -> float:
    """A :data:`Length` evaluated with the leg's parameters."""
    if isinstance(v, (int, float)):
        return float(v)
    return float(sum(c * params[p] for c, p in v))


def vector(v, params: dict) -> np.ndarray:
    """A 3-vector of :data:`Length` values evaluated with the leg's parameters."""
    return np.array([length(x, params) for x in v], dtype=float)


def _axis_rotation(axis: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Rotations by ``t`` (N,) about the unit ``axis`` (3,), shape (N, 3, 3) (Rodrigues)."""
    c, s = np.cos(t), np.sin(t)
    K = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    return (np.eye(3) + s[:, None, None] * K + (1.0 - c)[:, None, None] * (K @ K))


def frames(chain: Chain, params: dict, E, o, theta) -> tuple[dict, dict]:
    """Every body frame of one leg, vectorised (:meth:`Numeric.frames`).

    Parameters
    ----------
    chain : Chain
    params : dict
        The leg's geometry parameters.
    E : array-like, shape (3, 3)
        Rail frame rotation (columns e, f, g).
    o : array-like, shape (3,)
        Rail origin.
    theta : ndarray, shape (N, n_coordinates)

    Returns
    -------
    dict of role to (R (N, 3, 3), origin (N, 3))
        Body-to-world rotation and body frame origin.
    joints : dict of joint name to (R (N, 3, 3), origin (N, 3))
        The joint frames (after the joint's motion, before ``child_offset``).
    """
    return Numeric(chain, params, E, o).frames(theta)


@functools.lru_cache(maxsize=4096)
def _nonzero_of(raw: bytes) -> tuple:
    v = np.frombuffer(raw, dtype=float)
    return tuple((int(m), float(v[m])) for m in np.flatnonzero(v))


def _nonzero(v) -> tuple:
    """``((index, value), ...)`` of a constant vector's non-zero entries, found once per vector
    (a drag evaluates the same few axes and offsets at every mouse move)."""
    return _nonzero_of(np.ascontiguousarray(v, dtype=float).tobytes())


def _apply(R, v):
    """``R @ v`` for rotations R (N, 3, 3) and a constant vector v (3,), by v's non-zero
    components (a frame axis costs no multiplication)."""
    out = None
    for m, vm in _nonzero(v):
        col = R[:, :, m] if vm == 1.0 else -R[:, :, m] if vm == -1.0 else vm * R[:, :, m]
        out = col if out is None else out + col
    return np.zeros(R.shape[:2], R.dtype) if out is None else out


def combination(theta, coeffs):
    """A joint value ``theta @ coeffs`` (N,), summed over the non-zero coefficients only, in
    index order (``phi2 + phi3`` exactly; the numpy dynamics and the kernels sum the same way)."""
    out = None
    for k, ck in _nonzero(coeffs):
        term = theta[:, k] if ck == 1.0 else ck * theta[:, k]
        out = term if out is None else out + term
    return np.zeros(len(theta), theta.dtype) if out is None else out


def rotate(R, axis, t):
    """``R @ Rot(axis, t)`` for rotations R (N, 3, 3), angles t (N,): about a frame axis
    ``+-e_i`` two columns turn (``col_j' = c col_j + s col_k``, ``col_k' = c col_k - s col_j``
    with ``(i, j, k)`` cyclic and ``s`` the signed sine); any other axis by Rodrigues."""
    nz = _nonzero(axis)
    if len(nz) != 1 or abs(nz[0][1]) != 1.0:
        return R @ _axis_rotation(axis, t)
    i, sign = nz[0]
    j, k = (i + 1) % 3, (i + 2) % 3
    c, s = np.cos(t)[:, None], (sign * np.sin(t))[:, None]
    cj, ck = R[:, :, j], R[:, :, k]
    out = np.empty(R.shape, np.result_type(R, t))
    out[:, :, i] = R[:, :, i]
    out[:, :, j] = c * cj + s * ck
    out[:, :, k] = c * ck - s * cj
    return out


@dataclass(frozen=True)
class _Step:
    joint: Joint
    axis: np.ndarray               # in the parent body frame
    origin: np.ndarray
    offset: np.ndarray
    coeffs: np.ndarray             # (n_coordinates,)


class Numeric:
    """A chain evaluated for one leg: its parameters and rail placement (``E``, ``o``).

    Everything is vectorised over N poses ``theta`` of shape (N, n_coordinates) and computed
    from the declaration alone; the numbers are those of the closed forms (tests/test_chain.py).
    """

    def __init__(self, chain: Chain, params: dict, E, o):
        self.chain = chain
        self.E = np.asarray(E, dtype=float)
        self.o = np.asarray(o, dtype=float)
        self.steps = tuple(_Step(j, np.asarray(j.axis, float), vector(j.origin, params),
                                 vector(j.child_offset, params), chain.coefficients(j.value))
                           for j in chain.joints)
        self.end_point = vector(chain.end.point, params)
        hang = {j.child: j for j in chain.joints}
        path, body = [], chain.end.body
        while body != "rail":                  # the joints from the rail to the platform body
            path.append(hang[body].name)
            body = hang[body].parent
        self.path = frozenset(path)
        self._params = dict(params)
        self._drawing = None                   # the line drawing's plan, made when first drawn
        self._last = None                      # (key, result) of the last few-pose walk

    # --- frames -----------------------------------------------------------------------------
    def _walk(self, theta, only=None):
        """Body frames, joint frames and world joint axes (axis before the joint's motion), of
        every joint or of the joints named in ``only``. Complex ``theta`` is kept complex
        (complex-step derivatives of the frames).

        A rotation about a frame axis turns two columns of the parent's rotation (no 3x3
        products); a body-frame vector is applied by its non-zero components only."""
        theta = np.asarray(theta)
        if not np.iscomplexobj(theta):
            theta = theta.astype(float, copy=False)
        n = len(theta)
        # a drag asks for the frames, then the drawing, of the same pose: the last few-pose
        # walk is kept (read-only arrays, so no caller can change the kept copy)
        key = (theta.tobytes(), theta.dtype.str, only) if n <= 4 else None
        if key is not None and self._last is not None and self._last[0] == key:
            return self._last[1]
        result = self._walk_all(theta, only, n)
        if key is not None:
            for d in result:
                for v in d.values():
                    for a in (v if isinstance(v, tuple) else (v,)):
                        if isinstance(a, np.ndarray) and a.flags.writeable:
                            a.flags.writeable = False
            self._last = (key, result)
        return result

    def _walk_all(self, theta, only, n):
        out = {"rail": (np.broadcast_to(self.E, (n, 3, 3)), np.broadcast_to(self.o, (n, 3)))}
        joints, axes = {}, {}
        for st in self.steps:
            j = st.joint
            if only is not None and j.name not in only:
                continue
            R, p = out[j.parent]
            a = _apply(R, st.axis)
            val = combination(theta, st.coeffs)
            if st.origin.any():
                p = p + _apply(R, st.origin)
            if j.type == "prismatic":
                p = p + val[:, None] * a
            elif j.type == "revolute":
                R = rotate(R, st.axis, val)
            else:
                raise ValueError(f"joint {j.name!r}: unknown type {j.type!r}")
            joints[j.name] = (R, p)
            axes[j.name] = a
            out[j.child] = (R, p + _apply(R, st.offset) if st.offset.any() else p)
        del out["rail"]
        return out, joints, axes

    def frames(self, theta) -> tuple[dict, dict]:
        """``(bodies, joints)``: role -> (R, origin) and joint name -> (R, origin) (see
        :func:`frames`)."""
        bodies, joints, _ = self._walk(theta)
        return bodies, joints

    def _end(self, bodies):
        R, o = bodies[self.chain.end.body]
        return o + _apply(R, self.end_point) if self.end_point.any() else o

    def end(self, theta) -> np.ndarray:
        """The leg's platform joint centre ``C``, shape (N, 3)."""
        return self._end(self._walk(theta, self.path)[0])

    # --- derivatives ------------------------------------------------------------------------
    def jacobian(self, theta) -> np.ndarray:
        """``dC/dtheta``, shape (N, 3, n_coordinates).

        The lever arms ``C - p`` are summed from the body-frame offsets along the path (from the
        platform back to the rail), not as differences of world positions: their rounding is
        that of the link lengths, not of the distance to the world origin."""
        theta = np.asarray(theta)
        bodies, joints, axes = self._walk(theta, self.path)
        R, _ = bodies[self.chain.end.body]
        r = _apply(R, self.end_point)                   # C - (origin of the current body)
        J = np.zeros(r.shape[:1] + (3, self.chain.n_coordinates), dtype=r.dtype)
        for st in reversed(self.steps):
            name = st.joint.name
            if name not in self.path:
                continue
            Rj = joints[name][0]
            if st.offset.any():
                r = r + _apply(Rj, st.offset)           # C - p (the joint centre)
            a = axes[name]
            col = a if st.joint.type == "prismatic" else _cross(a, r)
            for k, ck in _nonzero(st.coeffs):
                J[:, :, k] += ck * col
            Rp = bodies[st.joint.parent][0] if st.joint.parent != "rail" else self.E
            if st.origin.any():
                r = r + _apply(Rp, st.origin)           # C - (origin of the parent body)
            if st.joint.type == "prismatic":
                r = r + combination(theta, st.coeffs)[:, None] * a
        return J

    def jacobian_dot_rate(self, theta, dtheta) -> np.ndarray:
        """``Jdot(theta, dtheta) @ dtheta``: the acceleration of C when the coordinates move at
        the rates ``dtheta`` (N, n_coordinates) with zero accelerations, shape (N, 3).

        Forward recursion along the path to the platform body: angular velocity ``w``, angular
        acceleration ``al``, velocity ``v`` and acceleration ``acc`` of each body origin."""
        bodies, joints, axes = self._walk(theta, self.path)
        dtheta = np.asarray(dtheta)
        n = len(dtheta)
        zero = np.zeros((n, 3), dtype=np.result_type(dtheta, bodies[self.chain.end.body][1]))
        state = {"rail": (zero, zero, zero, zero)}            # w, al, v, acc of the origin
        origin = dict({"rail": np.broadcast_to(self.o, (n, 3))},
                      **{r: o for r, (_, o) in bodies.items()})
        for st in self.steps:
            j = st.joint
            if j.name not in self.path:
                continue
            w, al, v, acc = state[j.parent]
            a = axes[j.name]
            s = combination(dtheta, st.coeffs)[:, None]
            p = joints[j.name][1]
            r = p - origin[j.parent]
            wr = _cross(w, r)
            vp = v + wr                                # the parent's point at the joint centre
            ap = acc + _cross(al, r) + _cross(w, wr)
            if j.type == "prismatic":                  # the centre slides along a at rate s
                vp = vp + s * a
                ap = ap + 2.0 * _cross(w, s * a)
            else:
                al = al + _cross(w, s * a)
                w = w + s * a
            d = origin[j.child] - p
            wd = _cross(w, d)
            state[j.child] = (w, al, vp + wd, ap + _cross(al, d) + _cross(w, wd))
        w, al, _, acc = state[self.chain.end.body]
        d = self._end(bodies) - origin[self.chain.end.body]
        return acc + _cross(al, d) + _cross(w, _cross(w, d))

    # --- drawing ----------------------------------------------------------------------------
    def _drawing_plan(self, tol=1e-12):
        """Which points of which bodies the line drawing joins (fixed by the declaration).

        Each body's points: the centre of the joint it hangs on, the centres of the revolute
        joints hanging on it, its closure and platform points and, for a link, both ends of the
        link. Coincident points of one body are one point; the joints of the drawing are
        identified across bodies by name. A body whose points are collinear is one segment
        between its extreme points (a link: oriented along the link); otherwise it is drawn as
        a star from the joint it hangs on. Link bodies come first, then the others, tree order.
        """
        params = self._params
        alias = {}

        def root(k):
            while k in alias:
                k = alias[k]
            return k

        def add(pts, key, x):
            for k0, x0 in pts:
                if np.all(np.abs(x0 - x) <= tol):
                    if root(k0) != root(key):
                        alias[root(key)] = root(k0)
                    return
            pts.append((key, x))

        pts = {r: [] for r in self.chain.roles}
        links = self.chain.links()
        for st in self.steps:
            add(pts[st.joint.child], ("joint", st.joint.name), -st.offset)
        for st in self.steps:
            if st.joint.type == "revolute" and st.joint.parent in pts:
                add(pts[st.joint.parent], ("joint", st.joint.name), st.origin)
        for cl in self.chain.closures:
            add(pts[cl.parent], ("closure", cl.name), vector(cl.parent_point, params))
            add(pts[cl.child], ("closure", cl.name), vector(cl.point, params))
        add(pts[self.chain.end.body], ("end",), self.end_point)
        for role, (par, axis) in links.items():
            add(pts[role], ("link", role, 0), np.zeros(3))
            add(pts[role], ("link", role, 1), params[par] * np.eye(3)[axis])
        segments = []
        order = [r for r in self.chain.roles if r in links] + \
                [r for r in self.chain.roles if r not in links]
        for role in order:
            p = pts[role]
            if len(p) < 2:
                continue
            X = np.array([x for _, x in p])
            if role in links:
                d = np.eye(3)[links[role][1]]
            else:
                far = X - X[0]
                d = far[int(np.argmax(np.linalg.norm(far, axis=1)))]
                d = d / np.linalg.norm(d)
            t = (X - X[0]) @ d
            off = X - X[0] - t[:, None] * d
            if np.all(np.linalg.norm(off, axis=1) <= tol * (1.0 + np.abs(t).max())):
                ends = [int(np.argmin(t)), int(np.argmax(t))]
                segments.append((role, p[ends[0]], p[ends[1]]))
            else:
                segments += [(role, p[0], q) for q in p[1:]]
        joints, seen = [], set()
        for role, *ends in segments:
            for key, x in ends:
                if root(key) not in seen:
                    seen.add(root(key))
                    joints.append((role, x))
        return segments, joints

    def skeleton(self, theta):
        """Line drawing of the leg (see :meth:`_drawing_plan`).

        Returns
        -------
        segments : ndarray, shape (N, S, 2, 3)
        joints : ndarray, shape (N, K, 3)
            The joint centres at the ends of the segments.
        C : ndarray, shape (N, 3)
            The platform joint centre.
        """
        bodies = self._walk(theta)[0]
        if self._drawing is None:
            self._drawing = self._drawing_plan()
        segments, joints = self._drawing

        def at(role, x):
            R, o = bodies[role]
            return o + _apply(R, x) if x.any() else o

        C = self._end(bodies)
        if not segments:
            return np.zeros((len(C), 0, 2, 3)), np.zeros((len(C), 0, 3)), C
        segs = np.stack([np.stack([at(r, a[1]), at(r, b[1])], 1) for r, a, b in segments], 1)
        dots = np.stack([at(r, x) for r, x in joints], 1)
        return segs, dots, C
