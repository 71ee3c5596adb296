"""Workspace volume, bounding box and largest cube against hand computations; grid independence."""

import json
import math

import numpy as np
import pytest

import workbench
from workbench.analysis.geometry3d import (export_mesh, export_point_cloud, mesh_is_closed,
                                           run_geometry)
from workbench.analysis.workspace import (WorkspaceResult, WorkspaceSettings, grid_axes,
                                          largest_cube, run_workspace)
from workbench.errors import Cancelled

# compares numerical code paths: .ci/portable runs it again with another machine's rounding
pytestmark = pytest.mark.numerics

L = 0.31


def _free_orthoglide():
    """Orthoglide with huge strokes and free passive joints: only the IGM limits the workspace,
    which is then the intersection of the three cylinders |P_perp| < l4 (Steinmetz solid).

    The assembly criterion (det A of the home sign) is switched off for this robot: the solid
    counts both assembly modes, and it is the closed form the grid and bisection are checked
    against (the criterion has its own test in test_abuse.py)."""
    big = {f"q{i}": [-10.0, 10.0] for i in (1, 2, 3)}
    free = {f"phi{j}{leg}": [-180.0, 180.0] for leg in "abc" for j in (2, 3)}
    robot = workbench.load_robot("orthoglide", overrides={"actuators": big, "joint_limits": free})
    robot.assembly_criterion = False
    return robot


@pytest.fixture(scope="module")
def steinmetz():
    robot = _free_orthoglide()
    m = L + 0.02
    s = WorkspaceSettings(box=((-m, m), (-m, m), (-m, m)), step=0.02, psi_min=0.0, psi_max=1e9)
    return robot, run_workspace(robot, s)


def test_steinmetz_volume_and_cube(steinmetz):
    _, res = steinmetz
    exact = 8 * (2 - math.sqrt(2)) * L ** 3
    assert res.volume == pytest.approx(exact, rel=2e-3)
    # plain voxel counting at this coarse step is much worse: the refinement matters
    assert abs(res.volume_voxels / exact - 1) > abs(res.volume / exact - 1)
    # largest axis-aligned cube in the Steinmetz solid: corners on the cylinders, a = sqrt(2) l4
    assert res.cube_side == pytest.approx(math.sqrt(2) * L, rel=2e-3)
    np.testing.assert_allclose(res.cube_centre, 0.0, atol=2e-3)
    # the extreme x = l4 is a single point (l4, 0, 0); the nearest grid line is h/2 off the axis,
    # so the box is short by l4 - sqrt(l4^2 - 2 (h/2)^2) ~ h^2 / (4 l4)
    np.testing.assert_allclose(res.bbox, [[-L, L]] * 3, atol=0.02 ** 2 / L)


def test_steinmetz_solid_clipped_by_the_box():
    robot = _free_orthoglide()
    c = 0.2   # box |x|, |y|, |z| < c: the solid minus the box corners beyond the cylinders
    s = WorkspaceSettings(box=((-c, c), (-c, c), (-c, c)), step=0.02, psi_min=0.0, psi_max=1e9,
                          refine=True)
    res = run_workspace(robot, s)
    # hand computation: V = int over the box of [y^2+z^2<L^2][z^2+x^2<L^2][x^2+y^2<L^2];
    # with c = 0.2 < L/sqrt(2) ~ 0.219 every box point satisfies all three: V = (2c)^3
    assert res.volume == pytest.approx((2 * c) ** 3, rel=1e-9)


def test_stroke_limited_extent_of_the_decoupled_axis():
    robot = workbench.load_robot("1prrr-2prpar")
    res = run_workspace(robot, WorkspaceSettings(step=0.012))
    lo, hi = robot.strokes[0] - robot.legs[0].rail_offset      # q1 = x + l7a (eq. 2)
    np.testing.assert_allclose(res.bbox[0], [lo, hi], atol=1e-5)


def test_largest_cube_in_a_sphere():
    c0 = np.array([0.013, -0.021, 0.034])
    R = 0.1
    axes = grid_axes([[-0.12, 0.15]] * 3, 0.01)
    P = np.stack(np.meshgrid(*axes, indexing="ij"), -1)
    good = np.linalg.norm(P - c0, axis=-1) < R
    pred = lambda X: np.linalg.norm(X - c0, axis=-1) < R          # noqa: E731
    side, centre, side_grid = largest_cube(good, axes, pred)
    assert side == pytest.approx(2 * R / math.sqrt(3), rel=1e-3)
    assert side <= 2 * R / math.sqrt(3) * (1 + 1e-6)   # verified: never larger than the truth
    np.testing.assert_allclose(centre, c0, atol=1e-3)
    assert side_grid < side


@pytest.mark.parametrize("name", ["orthoglide", "1prrr-2prpar"])
def test_resolution_halving_changes_volume_and_cube_below_half_a_percent(name):
    robot = workbench.load_robot(name)
    coarse = run_workspace(robot, WorkspaceSettings(step=0.01))
    fine = run_workspace(robot, WorkspaceSettings(step=0.005, box=coarse.settings["box"]))
    assert fine.volume == pytest.approx(coarse.volume, rel=5e-3)
    assert fine.cube_side == pytest.approx(coarse.cube_side, rel=5e-3)
    assert 0.0 < coarse.cube_side and coarse.volume_psi <= coarse.volume_voxels


def test_orthoglide_cube_is_the_prototype_200_mm_cube():
    """Chablat & Wenger designed the prototype (L = 310 mm) for a 200 mm cube in psi [0.5, 2];
    with strokes that do not bind, the geometry gives 199.6 mm (the bundled strokes cover it)."""
    res = run_workspace(workbench.load_robot("orthoglide"), WorkspaceSettings(step=0.01))
    assert res.cube_side == pytest.approx(0.1996, rel=0.005)
    # the cube sits on the main diagonal by symmetry
    assert np.ptp(res.cube_centre) < 0.01


def test_result_round_trip_progress_and_cancel(tmp_path):
    robot = workbench.load_robot("orthoglide")
    seen = []
    res = run_workspace(robot, WorkspaceSettings(step=0.02), progress=lambda f, m: seen.append(f))
    assert seen[-1] == 1.0 and all(a <= b for a, b in zip(seen, seen[1:]))
    sc = json.loads(json.dumps(res.scalars()))
    np.savez(tmp_path / "a.npz", **res.arrays())
    back = WorkspaceResult.from_saved(sc, dict(np.load(tmp_path / "a.npz")))
    assert back.volume == res.volume and back.cube_side == res.cube_side
    np.testing.assert_array_equal(back.reachable, res.reachable)
    with pytest.raises(Cancelled):
        run_workspace(robot, WorkspaceSettings(step=0.02), cancel=lambda: True)


def test_mesh_volume_and_export(steinmetz, tmp_path):
    robot, res = steinmetz
    geo = run_geometry(res, robot, out_dir=tmp_path)
    exact = 8 * (2 - math.sqrt(2)) * L ** 3
    assert geo.watertight and mesh_is_closed(geo.triangles)
    # the mesh (piecewise-linear boundary) cross-checks the voxel count and the refined volume
    assert geo.mesh_volume == pytest.approx(exact, rel=2e-2)
    assert geo.mesh_volume == pytest.approx(res.volume, rel=2e-2)
    import open3d as o3d

    m = o3d.io.read_triangle_mesh(str(tmp_path / "workspace.ply"))
    assert len(m.triangles) == len(geo.triangles)
    assert len(o3d.io.read_triangle_mesh(str(tmp_path / "workspace.stl")).triangles) == len(geo.triangles)
    pc = o3d.io.read_point_cloud(str(tmp_path / "workspace_points.ply"))
    assert len(pc.points) == int(res.reachable.sum())
    # the numpy writers (without open3d) give files open3d reads back
    export_mesh(tmp_path / "np.stl", geo.vertices, geo.triangles, use_open3d=False)
    export_mesh(tmp_path / "np.ply", geo.vertices, geo.triangles, use_open3d=False)
    export_point_cloud(tmp_path / "np_pts.ply", geo.points, use_open3d=False)
    assert len(o3d.io.read_triangle_mesh(str(tmp_path / "np.stl")).triangles) == len(geo.triangles)
    back = o3d.io.read_triangle_mesh(str(tmp_path / "np.ply"))   # what a study run writes
    np.testing.assert_array_equal(np.asarray(back.vertices), geo.vertices)
    np.testing.assert_array_equal(np.asarray(back.triangles), geo.triangles)
    # open3d's own volume of that file: an independent divergence-theorem sum
    assert back.is_edge_manifold() and back.is_orientable()
    assert back.get_volume() == pytest.approx(geo.mesh_volume, rel=1e-12)
    assert len(o3d.io.read_point_cloud(str(tmp_path / "np_pts.ply")).points) == len(geo.points)


def test_edge_ids_are_numpys_unique_of_the_edge_keys():
    """The dense edge table of marching tetrahedra gives ``np.unique(a * n + b,
    return_inverse=True)``, and so does its sorting fallback (grids too large for the table)."""
    from workbench.analysis import geometry3d as g

    rng = np.random.default_rng(3)
    for shape in [(3, 4, 5), (12, 9, 17), (42, 42, 42)]:
        n = int(np.prod(shape))
        strides = np.array([shape[1] * shape[2], shape[2], 1])
        # random tet edges: a node and one of the cell corner offsets, both inside the grid
        ijk = rng.integers(0, np.array(shape) - 1, (5000, 3))
        c1, c2 = g._CORNERS[rng.integers(0, 8, 5000)], g._CORNERS[rng.integers(0, 8, 5000)]
        keep = np.any(c1 != c2, axis=1)
        a, b = (ijk + c1)[keep] @ strides, (ijk + c2)[keep] @ strides
        uk, inv = np.unique(a.astype(np.int64) * n + b, return_inverse=True)
        for limit in (g._DENSE_EDGE_KEYS, 0):
            old, g._DENSE_EDGE_KEYS = g._DENSE_EDGE_KEYS, limit
            try:
                a_id, b_id, index = g._edge_ids(a, b, shape)
            finally:
                g._DENSE_EDGE_KEYS = old
            assert np.array_equal(a_id, uk // n) and np.array_equal(b_id, uk % n)
            assert np.array_equal(index, inv)


def test_stable_flag_order_is_numpys_stable_argsort():
    from workbench.analysis import geometry3d as g

    flags = np.array([[(p >> t) & 1 for t in range(4)] for p in range(16)], bool)
    flags = np.concatenate([flags, np.random.default_rng(4).random((1000, 4)) > 0.5])
    assert np.array_equal(g._stable_flag_order(flags), np.argsort(flags, axis=1, kind="stable"))


def test_marching_tetrahedra_is_the_same_mesh_with_the_edge_table_or_the_sort(steinmetz):
    """The mesh of a workspace, refined by bisection, with the dense edge table and with the
    sort it replaces: the same vertices and triangles, in the same order (the same numpy
    arithmetic on the same edges); and the mesh is closed."""
    from workbench.analysis import geometry3d as g

    robot, res = steinmetz
    pred = lambda P: robot.within_limits(P)["igm"]    # noqa: E731
    V, T = g.marching_tetrahedra(res.reachable, res.axes, pred, steps=6)
    old, g._DENSE_EDGE_KEYS = g._DENSE_EDGE_KEYS, 0
    try:
        V2, T2 = g.marching_tetrahedra(res.reachable, res.axes, pred, steps=6)
    finally:
        g._DENSE_EDGE_KEYS = old
    assert len(T) > 1000
    assert np.array_equal(T, T2) and np.array_equal(V, V2)
    assert mesh_is_closed(T)
