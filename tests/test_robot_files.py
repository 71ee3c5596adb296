"""The comments of the bundled robot files are claims: each is checked here."""

from __future__ import annotations

import numpy as np
import pytest

import workbench
from workbench.analysis.workspace import WorkspaceSettings, run_workspace
from workbench.linalg3 import singular_values3
from workbench.robots.description import section_inertia


@pytest.fixture(scope="module")
def ortho_cube():
    """The Orthoglide's largest cube with psi in [0.5, 2] (side, centre) and a dense sample of it
    (41^3 nodes: corners, edges, faces and interior)."""
    res = run_workspace(workbench.load_robot("orthoglide"), WorkspaceSettings(step=0.01))
    a, c = res.cube_side, res.cube_centre
    g = np.linspace(-0.5, 0.5, 41)
    X = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3) * a + c
    return a, c, X


def test_orthoglide_cube_side_centre_and_stroke_margins(ortho_cube):
    a, c, X = ortho_cube
    robot = workbench.load_robot("orthoglide")
    assert a == pytest.approx(0.1996, rel=0.005)
    np.testing.assert_allclose(c, -0.0267, atol=5e-4)            # "centred at -0.0267 m"
    q = robot.inverse_kinematics(X)
    assert not np.ma.is_masked(q)
    np.testing.assert_allclose(q.min(0), 0.1766, atol=5e-4)        # (the centre tolerance) "q in [0.1766, 0.4330] m"
    np.testing.assert_allclose(q.max(0), 0.4330, atol=5e-4)
    assert np.ptp(q) == pytest.approx(0.2565, abs=5e-4)            # "256.5 mm"
    # "plus 5 mm margin each side"
    assert np.all(q.min(0) - robot.strokes[:, 0] >= 0.005)
    assert np.all(robot.strokes[:, 1] - q.max(0) >= 0.005)


def test_1prrr_2prpar_covers_the_orthoglide_cube(ortho_cube):
    _, _, X = ortho_cube
    robot = workbench.load_robot("1prrr-2prpar")
    q = robot.inverse_kinematics(X)
    assert not np.ma.is_masked(q)                                   # strokes and joint limits
    assert np.all(q.min(0) - robot.strokes[:, 0] >= 0.005)
    assert np.all(robot.strokes[:, 1] - q.max(0) >= 0.005)
    np.testing.assert_allclose(q[:, 0].min() - 0.05, X[:, 0].min(), atol=1e-12)   # q1 = x + l7a
    _, Jinv, ok = robot.solve_ik(X)
    s = 1.0 / singular_values3(Jinv)                   # transmission factors (singular values of J_h)
    assert ok.all() and s.min() >= 0.5 and s.max() <= 2.0
    d = np.hypot(X[:, 1] + 0.2, X[:, 2] + 0.2)          # distance to the PRRR axis
    assert d.min() == pytest.approx(0.10, abs=0.005) and d.max() == pytest.approx(0.39, abs=0.005)
    # "the 2R chain reaches 0.02 to 0.50 m within the phi3a limits [5, 175] deg"
    lo, hi = (0.25 * np.sqrt(2 + 2 * np.cos(np.radians(t))) for t in (175, 5))
    assert lo == pytest.approx(0.02, abs=0.005) and hi == pytest.approx(0.50, abs=0.005)


def test_long_legs_variant_strokes_cover_the_cube(ortho_cube):
    """studies/design-variant-long-legs.toml: 0.35 m legs, strokes shifted to cover the cube."""
    from workbench.studies.study import load_study

    _, _, X = ortho_cube
    st = load_study("studies/design-variant-long-legs.toml")
    entry = [r for r in st.robots if r.key == "long-legs"][0]
    robot = workbench.robots.build_robot(entry.description)
    q = robot.inverse_kinematics(X)
    assert not np.ma.is_masked(q)
    assert np.all(q.min(0) - robot.strokes[:, 0] >= 0.005 - 1e-4)
    assert np.all(robot.strokes[:, 1] - q.max(0) >= 0.005 - 1e-4)


@pytest.mark.parametrize("name", ["orthoglide", "1prrr-2prpar"])
def test_masses_and_inertia_comments(name):
    robot = workbench.load_robot(name)
    d = robot.description
    assert d.total_moving_mass == pytest.approx(4.3, rel=1e-12)       # "4.3 kg"
    legs = {L: sum(b.mass for k, b in d.bodies.items() if k.endswith("_" + L)) for L in "abc"}
    for L in "abc":
        assert legs[L] == pytest.approx(1.2, rel=1e-12)               # "1.2 kg" per leg
    # "0.10 x 0.08 x 0.08 m block" (along the rail: the slider frame's x)
    np.testing.assert_allclose(d.bodies["slider_b"].inertia,
                               section_inertia(0.8, 0.10, 0, "box", {"width": 0.08, "height": 0.08}),
                               rtol=5e-4)
    # "80 mm rod of radius 9 mm along f" (the proximal frame's y)
    np.testing.assert_allclose(d.bodies["proximal_b"].inertia,
                               section_inertia(0.05, 0.08, 1, "rod", {"radius": 0.009}), rtol=5e-4)
    # "0.1 x 0.1 x 0.01 m plate"
    np.testing.assert_allclose(d.bodies["platform"].inertia,
                               section_inertia(0.5, 0.01, 2, "box", {"width": 0.1, "height": 0.1}),
                               rtol=5e-4)
    assert d.bodies["payload"].com[2] < 0                            # "tool below the platform point"
