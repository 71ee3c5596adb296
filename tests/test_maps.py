"""Performance maps: symmetry, closed forms of eq. 5/6, independent LAPACK figures."""

import json

import numpy as np
import pytest

import workbench
from workbench.analysis.maps import MapsResult, MapsSettings, SliceSpec, point_measures, run_maps

# compares numerical code paths: .ci/portable runs it again with another machine's rounding
pytestmark = pytest.mark.numerics

BOX = ((-0.15, 0.15),) * 3


@pytest.fixture(scope="module")
def ortho():
    robot = workbench.load_robot("orthoglide")
    s = MapsSettings(box=BOX, resolution=31, grid_resolution=21,
                     slices=(SliceSpec("z", 0.05), SliceSpec("x", 0.05), SliceSpec("y", 0.05)))
    return robot, run_maps(robot, s)


def test_orthoglide_maps_symmetric_under_cyclic_permutation(ortho):
    _, m = ortho
    g = m.grid
    for key in ("inverse_condition", "psi_min", "psi_max", "manipulability", "detA"):
        a = g[key]
        # f(x, y, z) = f(y, z, x): F[i, j, k] = F[j, k, i]
        np.testing.assert_allclose(a, np.transpose(a, (2, 0, 1)), rtol=1e-9, atol=1e-12,
                                   equal_nan=True, err_msg=key)
        np.testing.assert_allclose(a, np.transpose(a, (1, 2, 0)), rtol=1e-9, atol=1e-12,
                                   equal_nan=True, err_msg=key)
    # the distance map is symmetric to the thinning of far loci points (half a grid step)
    step = (BOX[0][1] - BOX[0][0]) / 20
    d = g["distance"]
    np.testing.assert_allclose(d, np.transpose(d, (2, 0, 1)), atol=0.5 * step)
    # per-axis transmission permutes with the legs: T_b(x, y, z) = T_a(y, z, x)
    T = g["transmission"]
    np.testing.assert_allclose(T[..., 1], np.transpose(T[..., 0], (2, 0, 1)), rtol=1e-9,
                               equal_nan=True)
    np.testing.assert_allclose(T[..., 2], np.transpose(T[..., 1], (2, 0, 1)), rtol=1e-9,
                               equal_nan=True)
    # slices z = c, x = c, y = c with cyclic (u, v) axes carry the same maps
    s0, s1, s2 = m.slices
    for key in ("inverse_condition", "psi_max", "reachable"):
        np.testing.assert_allclose(s0.fields[key], s1.fields[key], rtol=1e-9, equal_nan=True)
        np.testing.assert_allclose(s0.fields[key], s2.fields[key], rtol=1e-9, equal_nan=True)


def test_isotropic_point():
    robot = workbench.load_robot("orthoglide")
    f = point_measures(robot, np.zeros((1, 3)))
    for key in ("inverse_condition", "psi_min", "psi_max", "manipulability"):
        assert f[key][0] == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(f["transmission"][0], 1.0, atol=1e-12)


def test_against_lapack_and_closed_forms():
    rng = np.random.default_rng(5)
    robot = workbench.load_robot("1prrr-2prpar")
    P = rng.uniform(-0.12, 0.12, (3000, 3))
    f = point_measures(robot, P)
    r = f["reachable"]
    assert 0.2 < r.mean() < 1.0
    _, Jinv, _ = robot.solve_ik(P[r])
    np.testing.assert_allclose(f["inverse_condition"][r], 1 / np.linalg.cond(Jinv), rtol=1e-9)
    sv = np.linalg.svd(Jinv, compute_uv=False)
    np.testing.assert_allclose(f["psi_max"][r], 1 / sv[:, 2], rtol=1e-9)
    np.testing.assert_allclose(f["psi_min"][r], 1 / sv[:, 0], rtol=1e-9)
    np.testing.assert_allclose(f["manipulability"][r], 1 / np.abs(np.linalg.det(Jinv)), rtol=1e-9)
    # eq. 5: row 1 is (1, 0, 0) (decoupled x); rows 2, 3 have norm l4 / sqrt(l4^2 - ...)
    x, y, z = P[r].T
    lb, lc = robot.legs[1].l4, robot.legs[2].l4
    np.testing.assert_allclose(f["transmission"][r, 0], 1.0, rtol=1e-12)
    np.testing.assert_allclose(f["transmission"][r, 1], lb / np.sqrt(lb**2 - z**2 - x**2), rtol=1e-12)
    np.testing.assert_allclose(f["transmission"][r, 2], lc / np.sqrt(lc**2 - x**2 - y**2), rtol=1e-12)
    # unreachable: NaN, with the explicit mask
    assert np.all(np.isnan(f["inverse_condition"][~r]))


def test_global_figures_and_round_trip(ortho, tmp_path):
    robot, m = ortho
    r = m.grid["reachable"]
    P = np.stack(np.meshgrid(*m.grid_axes, indexing="ij"), -1)[r]
    _, Jinv, _ = robot.solve_ik(P)
    ic = 1 / np.linalg.cond(Jinv)
    assert m.gci_mean == pytest.approx(ic.mean(), rel=1e-10)
    assert m.gci_min == pytest.approx(ic.min(), rel=1e-10)
    sv = np.linalg.svd(Jinv, compute_uv=False)
    inside = (1 / sv[:, 0] >= 0.5) & (1 / sv[:, 2] <= 2.0)
    assert m.fraction_psi == pytest.approx(inside.mean(), abs=1e-12)
    sc = json.loads(json.dumps(m.scalars()))
    np.savez(tmp_path / "m.npz", **m.arrays())
    back = MapsResult.from_saved(sc, dict(np.load(tmp_path / "m.npz")))
    assert back.gci_mean == m.gci_mean and len(back.slices) == 3
    np.testing.assert_array_equal(back.slices[1].fields["inverse_condition"],
                                  m.slices[1].fields["inverse_condition"])
    np.testing.assert_array_equal(back.grid["reachable"], r)


def test_figures_are_written(ortho, tmp_path):
    from workbench.analysis.workspace import WorkspaceSettings, run_workspace
    from workbench.reporting.figures_workspace import workspace_figure_set

    robot, m = ortho
    ws = run_workspace(robot, WorkspaceSettings(step=0.025, refine=False))
    files = workspace_figure_set({"Orthoglide": (ws, m), "copy": (ws, m)}, tmp_path)
    assert set(files) >= {"workspace_3d", "workspace_sections", "conditioning_maps",
                          "transmission_maps"}
    import xml.etree.ElementTree as ET

    for f in files.values():
        text = f["svg"].read_text()
        assert text.lstrip().startswith("<?xml")
        root = ET.fromstring(text)
        # every figure holds an embedded image (maps, sections, the rasterised surface)
        assert any(el.tag.endswith("image") for el in root.iter()), f["svg"]
