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
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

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
    """A point of ``child`` (in its body frame) that must coincide with a point of ``parent``."""

    name: str
    parent: str
    child: str
    point: tuple                   # in the child's body frame
    why: str = ""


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

    @property
    def roles(self) -> tuple:
        return tuple(b.role for b in self.bodies)

    @property
    def n_coordinates(self) -> int:
        return len(self.coordinates)

    def links(self) -> dict:
        """role -> (length parameter, body-frame axis) of the bodies that are links."""
        return {b.role: b.link for b in self.bodies if b.link is not None}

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


def frames(chain: Chain, params: dict, E, o, theta) -> dict:
    """Every body frame of one leg, vectorised.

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
    theta = np.asarray(theta, dtype=float)
    n = len(theta)
    out = {"rail": (np.broadcast_to(np.asarray(E, float), (n, 3, 3)),
                    np.broadcast_to(np.asarray(o, float), (n, 3)))}
    joints = {}
    for j in chain.joints:
        R, p = out[j.parent]
        axis = np.asarray(j.axis, dtype=float)
        val = theta @ chain.coefficients(j.value)
        p = p + R @ vector(j.origin, params)
        if j.type == "prismatic":
            p = p + val[:, None] * (R @ axis)
        elif j.type == "revolute":
            R = R @ _axis_rotation(axis, val)
        else:
            raise ValueError(f"joint {j.name!r}: unknown type {j.type!r}")
        joints[j.name] = (R, p)
        out[j.child] = (R, p + R @ vector(j.child_offset, params))
    del out["rail"]
    return out, joints
