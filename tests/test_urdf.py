"""URDF export: the tree reproduces the body frames of workbench/robots/legs.py, the side file
closes the loops, and the export-urdf command writes both files."""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET

import numpy as np
import pytest

import workbench
from workbench.verify import urdf as U

# compares numerical code paths: .ci/portable runs it again with another machine's rounding
pytestmark = pytest.mark.numerics

ROBOTS = ["orthoglide", "1prrr-2prpar"]


@pytest.mark.parametrize("name", ROBOTS)
def test_pybullet_tree_matches_body_frames_and_closes_loops(name):
    """Joints at M (theta - theta0): every PyBullet link frame equals the closed-form body frame
    (times the constant link offset) and every closure gap is zero, at random poses."""
    from workbench.verify.pybullet_sim import PyBulletSettings, SimRobot, connect

    robot = workbench.load_robot(name)
    rng = np.random.default_rng(5)
    P = rng.uniform(-0.08, 0.08, (6, 3))
    theta, ok = robot.joint_coordinates(P)
    assert ok.all()
    frames = U.link_frames(robot, theta)
    settings = PyBulletSettings()
    p, client = connect(settings)
    try:
        sim = SimRobot(p, client, robot, settings, theta[0])
        for k in range(len(P)):
            sim.reset(theta[k])
            for link, (R, o) in frames.items():
                Rs, os_ = sim.link_pose(link)
                # getLinkState is good to about 1e-7 (single-precision-like rounding inside)
                np.testing.assert_allclose(Rs, R[k], atol=1e-6)
                np.testing.assert_allclose(os_, o[k], atol=1e-6)
            Rp, Pp = sim.platform_pose()
            np.testing.assert_allclose(Pp, P[k], atol=1e-7)
            assert sim.loop_residuals().max() < 1e-6
    finally:
        p.disconnect(physicsClientId=client)


@pytest.mark.parametrize("name", ROBOTS)
def test_urdf_text_and_side_file(name, tmp_path):
    robot = workbench.load_robot(name)
    urdf_path, closures_path = U.write_urdf(robot, tmp_path)
    root = ET.parse(urdf_path).getroot()
    links = {l.get("name"): l for l in root.findall("link")}
    assert set(links) == set(robot.bodies) | {"base"}
    for b, bi in robot.bodies.items():
        m = float(links[b].find("inertial/mass").get("value"))
        assert m == pytest.approx(max(bi.mass, U.MIN_MASS), rel=1e-15)
    joints = root.findall("joint")
    kinds = [j.get("type") for j in joints]
    declared = [j.type for leg in robot.legs for j in leg.CHAIN.joints]
    assert kinds.count("prismatic") == declared.count("prismatic") == 3
    assert kinds.count("fixed") == 1
    # the declared revolute joints and the platform hinge; one coordinate each (no continuous)
    assert kinds.count("revolute") == declared.count("revolute") + 1
    assert len(kinds) == len(declared) + 2
    side = json.loads(closures_path.read_text())
    names = [c["name"] for c in side["constraints"]]
    # the chains' closures (one per parallelogram), two (a hinge) per leg not carrying the platform
    n_closures = sum(len(leg.CHAIN.closures) for leg in robot.legs)
    assert len(names) == n_closures + 2 * (len(robot.legs) - 1)
    assert all(c["type"] == "point2point" for c in side["constraints"])
    assert "URDF cannot describe closed kinematic loops" in side["note"]
    assert side["reference_pose"]["theta_names"] == robot.joint_names
    assert set(side["joint_map"]) == {j.get("name") for j in joints if j.get("type") != "fixed"}


def test_export_urdf_command(tmp_path, capsys):
    from workbench.cli import main

    assert main(["export-urdf", "orthoglide", "-o", str(tmp_path / "out")]) == 0
    out = capsys.readouterr().out
    assert "orthoglide.urdf" in out and "closures.json" in out and "cannot describe" in out
    assert (tmp_path / "out" / "orthoglide.urdf").is_file()
    assert main(["export-urdf", "no-such-robot", "-o", str(tmp_path)]) == 2
