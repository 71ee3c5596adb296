"""The URDF, its closure side file and the Pinocchio model are generated from the legs' declared
chains (leg.CHAIN) and reproduce the closed-form body frames of workbench/robots/legs.py.

Independent references: the hand-written body frames (``robot.body_frames``) on every bundled
robot and on random rail placements the code has never seen; the URDF is read back with a small
reader of its own here (xml.etree, rpy -> rotation, joint motions composed by hand), not with the
writer's data; the Pinocchio frames come from Pinocchio's forward kinematics.
"""

from __future__ import annotations

import json
import math
import re
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

import workbench
from workbench.verify import urdf as U

from test_family import RANDOM, random_placement  # noqa: E402  (same tests dir)
from tolerance import assert_ulp_close  # noqa: E402

# compares numerical code paths: .ci/portable runs it again with another machine's rounding
pytestmark = pytest.mark.numerics

BUNDLED = ["orthoglide", "1prrr-2prpar", "2prrr-1prpar", "3prrr", "linear-delta"]
#: random placements of every leg-type combination, seeds no other test uses
UNSEEN = [(t, 300 + k) for k, t in enumerate(RANDOM)]
CASES = BUNDLED + UNSEEN
IDS = BUNDLED + [f"random-{'-'.join(t)}-{s}" for t, s in UNSEEN]


def _robot(spec):
    if isinstance(spec, str):
        return workbench.load_robot(spec)
    return random_placement(*spec)


@pytest.fixture(scope="module", params=CASES, ids=IDS)
def robot(request):
    return _robot(request.param)


def _poses(robot, n, seed):
    """Reachable poses within every limit, around P = 0 (the reference pose)."""
    rng = np.random.default_rng(seed)
    half = 0.03 if robot.description.source.startswith("<random") else 0.08
    P = rng.uniform(-half, half, (20 * n, 3))
    P = P[robot.within_limits(P)["all"]][:n]
    assert len(P) == n
    return P


# --- an independent URDF reader ---------------------------------------------------------------
def _rot(axis, t):
    a = np.asarray(axis, float)
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + math.sin(t) * K + (1 - math.cos(t)) * K @ K


def _rpy(rpy):
    r, p, y = rpy
    return _rot((0, 0, 1), y) @ _rot((0, 1, 0), p) @ _rot((1, 0, 0), r)


def _floats(s):
    return np.array([float(x) for x in s.split()])


def read_urdf(text):
    """Joints of a URDF text: name -> (type, parent, child, R_origin, p_origin, axis)."""
    root = ET.fromstring(text)
    joints = {}
    for j in root.findall("joint"):
        o = j.find("origin")
        ax = j.find("axis")
        joints[j.get("name")] = (j.get("type"), j.find("parent").get("link"),
                                 j.find("child").get("link"), _rpy(_floats(o.get("rpy"))),
                                 _floats(o.get("xyz")),
                                 _floats(ax.get("xyz")) if ax is not None else None)
    links = {l.get("name"): l for l in root.findall("link")}
    return joints, links


def urdf_link_frames(joints, values):
    """World pose of every link: compose the joint origins and motions from the base."""
    X = {"base": (np.eye(3), np.zeros(3))}
    pending = dict(joints)
    while pending:
        for name, (jt, parent, child, Ro, po, axis) in list(pending.items()):
            if parent not in X:
                continue
            R, p = X[parent]
            R, p = R @ Ro, p + R @ po
            v = values.get(name, 0.0)
            if jt == "revolute":
                R = R @ _rot(axis, v)
            elif jt == "prismatic":
                p = p + v * (R @ axis)
            else:
                assert jt == "fixed", jt
            X[child] = (R, p)
            del pending[name]
    return X


def _joint_values(side, theta):
    """URDF joint values from the side file's map: sum of coefficient * (theta - theta0)."""
    names = side["reference_pose"]["theta_names"]
    d = dict(zip(names, np.asarray(theta) - np.asarray(side["reference_pose"]["theta0"])))
    return {j: sum(c * d[t] for t, c in row.items()) for j, row in side["joint_map"].items()}


def _body_from_link(robot, link, X):
    R, p = X
    Rl, pl = U.link_from_body(robot, link)
    Rb = R @ Rl.T
    return Rb, p - Rb @ pl


# --- URDF ---------------------------------------------------------------------------------------
def test_urdf_link_frames_are_the_body_frames(robot, tmp_path):
    """The written URDF, read back independently: at the reference pose (zero joint values) and
    at random poses (values from the side file's map) every link frame, moved by its constant
    link-from-body offset, is the closed-form body frame; every closure of the side file closes."""
    urdf_path, side_path = U.write_urdf(robot, tmp_path)
    joints, links = read_urdf(urdf_path.read_text())
    side = json.loads(side_path.read_text())
    assert set(links) == set(robot.bodies) | {"base"}
    assert set(side["joint_map"]) == {n for n, j in joints.items() if j[0] != "fixed"}
    theta0 = np.array(side["reference_pose"]["theta0"])
    P = np.vstack([np.zeros((1, 3)), _poses(robot, 8, 1)])
    theta, ok = robot.joint_coordinates(P)
    assert ok.all()
    # the side file's theta0 is the pose alone, theta[0] the first row of a batch of nine:
    # OpenBLAS rounds a row of (N, 3) @ (3, 3) by its place in its blocks, per CPU
    assert_ulp_close(theta[0], theta0)
    ref = robot.body_frames(theta)
    for k in range(len(P)):
        values = _joint_values(side, theta[k])
        if k == 0:
            assert max(abs(v) for v in values.values()) < 1e-15
        X = urdf_link_frames(joints, values)
        for b, (R, o) in ref.items():
            Rb, ob = _body_from_link(robot, b, X[b])
            np.testing.assert_allclose(Rb, R[k], rtol=0, atol=1e-12, err_msg=b)
            np.testing.assert_allclose(ob, o[k], rtol=0, atol=1e-12, err_msg=b)
        for c in side["constraints"]:
            (Ra, oa), (Rc, oc) = X[c["parent_link"]], X[c["child_link"]]
            gap = (oa + Ra @ c["parent_pivot"]) - (oc + Rc @ c["child_pivot"])
            assert np.abs(gap).max() < 1e-12, c["name"]
    # the declared chain's joints, each once per leg, under the one naming rule
    for leg in robot.legs:
        for j in leg.CHAIN.joints:
            assert U.joint_name(leg, j.name) in joints
    assert U.platform_joint_name(robot.legs[robot.PLATFORM_LEG]) in joints
    # actuators: one per leg, driven coordinate with coefficient 1; strokes as limits
    for i, name in enumerate(side["actuators"]):
        assert side["joint_map"][name] == {robot.joint_names[robot.actuator_indices[i]]: 1.0}


def test_urdf_inertials_are_the_description(robot):
    """Mass, centre of mass and inertia of each link, read from the text and moved back to the
    body frame, are the description's (the bundled and random robots have no massless body)."""
    _, links = read_urdf(U.urdf_string(robot))
    for b, bi in robot.bodies.items():
        el = links[b].find("inertial")
        assert float(el.find("mass").get("value")) == max(bi.mass, U.MIN_MASS)
        c = _floats(el.find("origin").get("xyz"))
        a = el.find("inertia").attrib
        I = np.array([[a["ixx"], a["ixy"], a["ixz"]], [a["ixy"], a["iyy"], a["iyz"]],
                      [a["ixz"], a["iyz"], a["izz"]]], float)
        Rl, pl = U.link_from_body(robot, b)
        np.testing.assert_allclose(Rl @ c + pl, bi.com, rtol=0, atol=1e-15)
        np.testing.assert_allclose(Rl @ I @ Rl.T, bi.inertia, rtol=0,
                                   atol=1e-15 * max(1.0, np.abs(bi.inertia).max()))


# --- Pinocchio ----------------------------------------------------------------------------------
def _check_pinocchio_frames(robot, P):
    import pinocchio as pin

    from workbench.verify.pinocchio_model import PinocchioModel

    pm = PinocchioModel(robot)
    names, _ = U.joint_map(U.model_spec(robot))
    assert sorted(pm.model.names[1:]) == sorted(names)      # the URDF's joints, its names
    theta, ok = robot.joint_coordinates(P)
    assert ok.all()
    ref = robot.body_frames(theta)
    for k in range(len(P)):
        q = pm.T @ theta[k]
        # exact: an actuated row of T holds one coefficient 1.0 and zeros
        np.testing.assert_array_equal(q[pm.actuated], theta[k, robot.actuator_indices])
        pin.framesForwardKinematics(pm.model, pm.data, q)
        for b, (R, o) in ref.items():
            M = pm.data.oMf[pm.model.getFrameId(b)]
            np.testing.assert_allclose(M.rotation, R[k], rtol=0, atol=1e-12, err_msg=b)
            np.testing.assert_allclose(M.translation, o[k], rtol=0, atol=1e-12, err_msg=b)
        # q_pin = T theta closes every loop without any Newton step
        assert np.abs(pm.constraint_residual(q)).max() < 1e-12
    return pm


def test_pinocchio_frames_are_the_body_frames(robot):
    _check_pinocchio_frames(robot, _poses(robot, 12, 2))


@pytest.mark.parametrize("platform_leg", [1, 2])
def test_pinocchio_frames_with_the_platform_on_another_leg(platform_leg):
    robot = random_placement(RANDOM[2], 310)
    robot.PLATFORM_LEG = platform_leg
    pm = _check_pinocchio_frames(robot, _poses(robot, 6, 3))
    assert pm.model.names[pm.model.frames[pm.platform_frame].parentJoint] == \
        U.platform_joint_name(robot.legs[platform_leg])


# --- one declaration ----------------------------------------------------------------------------
def test_no_leg_type_branch_in_the_generated_models():
    """The issue: no code outside the leg declarations branches on a leg type."""
    import workbench.verify as V

    here = Path(V.__file__).parent
    for name in ("urdf.py", "pinocchio_model.py", "pybullet_sim.py"):
        text = (here / name).read_text()
        assert "type_name" not in text, name
        assert not re.search(r"PRPaR|PRRR", text), name
