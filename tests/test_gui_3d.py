"""Tests of the OpenGL 3D view: they need an X display (CI runs the suite under xvfb-run).

Without a display, or when this process' Qt application runs on a platform without OpenGL
windows (offscreen), every test here is skipped: a GLViewWidget is never created there (it
would crash the whole pytest process).
"""

import os

import numpy as np
import pytest

pytestmark = [
    pytest.mark.gui3d,
    pytest.mark.skipif(not os.environ.get("DISPLAY"),
                       reason="the 3D view needs an X display with OpenGL (run under xvfb-run -a)"),
]


import workbench  # noqa: E402
from workbench.gui.view3d import prepare_application  # noqa: E402

prepare_application()     # before pytest-qt creates the QApplication


@pytest.fixture(autouse=True)
def free_gl_after_each_test():
    """GL buffers must be freed while their context exists, not at interpreter exit."""
    yield
    from workbench.gui.view3d import release_all_gl
    release_all_gl()


@pytest.fixture
def gl_ok(qapp):
    from workbench.gui.view3d import gl_unavailable_reason
    reason = gl_unavailable_reason()
    if reason:
        pytest.skip(reason)


@pytest.fixture
def view(qtbot, gl_ok):
    """A 3D view of the Orthoglide alone, shown at a fixed size."""
    from workbench.gui.state import Manipulator
    from workbench.gui.view3d import RobotView3D
    m = Manipulator([workbench.load_robot("orthoglide")])
    v = RobotView3D()
    v.set_manipulator(m)
    v.resize(640, 480)
    qtbot.addWidget(v)
    v.show()
    qtbot.waitExposed(v)
    return v


def _mouse(widget, kind, x, y, buttons=None):
    from PySide6 import QtCore, QtGui, QtWidgets
    Qt = QtCore.Qt
    types = {"press": QtCore.QEvent.Type.MouseButtonPress,
             "move": QtCore.QEvent.Type.MouseMove,
             "release": QtCore.QEvent.Type.MouseButtonRelease}
    btn = Qt.MouseButton.LeftButton if kind != "move" else Qt.MouseButton.NoButton
    held = Qt.MouseButton.LeftButton if kind != "release" else Qt.MouseButton.NoButton
    pos = QtCore.QPointF(x, y)
    ev = QtGui.QMouseEvent(types[kind], pos, widget.mapToGlobal(pos), btn, held,
                           Qt.KeyboardModifier.NoModifier)
    QtWidgets.QApplication.sendEvent(widget, ev)


def _drag(glv, dx, dy, steps=8):
    x0, y0 = glv.handle_pixel(0)
    _mouse(glv, "press", x0, y0)
    for k in range(1, steps + 1):
        _mouse(glv, "move", x0 + dx * k / steps, y0 + dy * k / steps)
    _mouse(glv, "release", x0 + dx, y0 + dy)


def test_view_draws_the_robot(view, qtbot):
    from workbench.gui.state import robot_drawing
    assert view.gl_view is not None
    m = view.manipulator
    m.move_to([0.02, -0.03, 0.04])
    it = view._items[0]
    d = robot_drawing(m.robots[0], m.theta(0))
    np.testing.assert_allclose(it.lines.pos, d.segments.reshape(-1, 3) + view.offsets[0], atol=1e-12)
    # both bars of every parallelogram: 2 bars + 2 cross links + 1 spoke per leg, 3 platform edges
    assert len(d.segments) == 3 * 5 + 3
    # bar length l4 exactly
    bars = d.segments[[0, 1, 5, 6, 10, 11]]
    np.testing.assert_allclose(np.linalg.norm(bars[:, 1] - bars[:, 0], axis=1), 0.31, atol=1e-12)
    qtbot.wait(50)
    img = view.grab_image()
    assert img.width() > 0
    arr = np.array([[img.pixelColor(x, y).blue() - img.pixelColor(x, y).red()
                     for x in range(0, img.width(), 4)] for y in range(0, img.height(), 4)])
    assert (arr > 80).sum() > 50, "no robot-coloured (blue) pixels in the frame"


def test_mouse_drag_moves_the_platform_in_its_plane(view, qtbot):
    m = view.manipulator
    r = m.robots[0]
    P0 = m.P.copy()
    _drag(view.gl_view, 60, -30)
    assert np.linalg.norm(m.P - P0) > 5e-3, "the platform did not follow the mouse"
    assert m.P[2] == pytest.approx(P0[2], abs=1e-12)            # XY plane
    q = r.inverse_kinematics(m.P[None])
    assert not np.ma.is_masked(q)
    np.testing.assert_allclose(m.status[0].q, np.asarray(q)[0], atol=1e-12)
    # the drawn legs follow: leg a's bar ends at its slider, which sits at q1 along x
    it = view._items[0]
    B = r.legs[0].slider_position(np.array([m.status[0].q[0]]))[0]
    np.testing.assert_allclose(it.lines.pos[1], B + 0.5 * r.legs[0].w * r.legs[0].f, atol=1e-12)


def test_axis_drag_changes_one_coordinate(view, qtbot):
    m = view.manipulator
    view.set_drag_mode("Z axis")
    P0 = m.P.copy()
    _drag(view.gl_view, 10, -60)
    assert abs(m.P[2] - P0[2]) > 5e-3
    np.testing.assert_allclose(m.P[:2], P0[:2], atol=1e-12)


def test_dragging_a_slider_drives_its_actuator(view, qtbot):
    """Pick a slider (not the platform) and drag it: q of that actuator follows the mouse
    along its axis, the others stay, and the platform is at the forward kinematics."""
    m = view.manipulator
    r = m.robots[0]
    glv = view.gl_view
    q0 = m.status[0].q.copy()
    x0, y0 = glv.slider_pixel(0, 0)
    # the pixel direction of the actuator axis x, from the projection of a point 50 mm along it
    view_m, proj, w, h = glv.matrices()
    from workbench.gui.state import project_point
    x1, y1 = project_point(view_m, proj, w, h, view.slider_position(0, 0) - [0.05, 0, 0])
    _mouse(glv, "press", x0, y0)
    for k in range(1, 6):
        _mouse(glv, "move", x0 + (x1 - x0) * k / 5, y0 + (y1 - y0) * k / 5)
    _mouse(glv, "release", x1, y1)
    q = m.status[0].q
    assert q[0] == pytest.approx(q0[0] - 0.05, abs=2e-3)
    np.testing.assert_allclose(q[1:], q0[1:], atol=1e-9)
    np.testing.assert_allclose(np.asarray(r.forward_kinematics(q[None]))[0], m.P, atol=1e-9)


def test_keyboard_jogging_in_the_view(view, qtbot):
    from PySide6 import QtCore, QtGui, QtWidgets
    m = view.manipulator
    view.jog_step = 0.004
    P0 = m.P.copy()
    for key in (QtCore.Qt.Key.Key_Right, QtCore.Qt.Key.Key_Right, QtCore.Qt.Key.Key_PageUp):
        ev = QtGui.QKeyEvent(QtCore.QEvent.Type.KeyPress, key, QtCore.Qt.KeyboardModifier.NoModifier)
        QtWidgets.QApplication.sendEvent(view.gl_view, ev)
    np.testing.assert_allclose(m.P - P0, [0.008, 0.0, 0.004], atol=1e-12)
    np.testing.assert_allclose(m.status[0].q, np.asarray(m.robots[0].inverse_kinematics(m.P[None]))[0],
                               atol=1e-12)


def test_drag_outside_is_clamped_and_warned(view, qtbot):
    from workbench.gui.state import LIMIT, feasible
    m = view.manipulator
    _drag(view.gl_view, 2000, 1500, steps=20)       # far outside the workspace
    assert m.last_move.clamped
    assert feasible(m.robots[0], m.P[None])[0]
    st = m.status[0]
    assert np.all(np.isfinite(st.q))
    it = view._items[0]
    assert np.all(np.isfinite(it.lines.pos))
    # the handle turns red on a refused move (the pose itself is a valid one)
    from workbench.gui.view3d import LIMIT_COLOR
    np.testing.assert_allclose(it.handle.color, LIMIT_COLOR)
    assert st.level < LIMIT


def test_two_robots_side_by_side_and_overlaid(qtbot, gl_ok):
    from workbench.gui.state import Manipulator
    from workbench.gui.view3d import RobotView3D
    m = Manipulator([workbench.load_robot("orthoglide"), workbench.load_robot("1prrr-2prpar")])
    v = RobotView3D()
    v.set_manipulator(m)
    v.resize(800, 500)
    qtbot.addWidget(v)
    v.show()
    qtbot.waitExposed(v)
    assert len(v._items) == 2
    assert np.linalg.norm(v.offsets[0] - v.offsets[1]) > 0.5
    v.set_layout_mode("overlay")
    assert len(v._items) == 2
    np.testing.assert_allclose(v.offsets[0], v.offsets[1])
    v.set_cloud_visible(True)
    assert v._items[0].cloud.visible()
    qtbot.wait(50)


def test_main_window_with_gl(qtbot, gl_ok, tmp_path):
    from workbench.gui.app import MainWindow
    w = MainWindow()
    qtbot.addWidget(w)
    w.resize(1400, 900)
    w.show()
    qtbot.waitExposed(w)
    assert w.view3d.gl_view is not None
    glv = w.view3d.gl_view
    P0 = w.manipulator.P.copy()
    _drag(glv, 40, 20)
    assert np.linalg.norm(w.manipulator.P - P0) > 1e-3
    for r, st in zip(w.manipulator.robots, w.manipulator.status):
        np.testing.assert_allclose(st.q, np.asarray(r.inverse_kinematics(w.manipulator.P[None]))[0],
                                   atol=1e-12)
    out = w.screenshot(tmp_path / "win.png")
    assert out.stat().st_size > 10000


def _wait_surfaces(view, qtbot, timeout=60000):
    qtbot.waitUntil(lambda: not view.surfaces_pending(), timeout=timeout)
    qtbot.wait(20)


def test_workspace_mesh_toggle_adds_and_hides_gl_meshes(qtbot, gl_ok):
    """Two robots side by side: the workspace mesh toggle adds one GLMeshItem per robot (in the
    worker thread), placed at the robot's offset, enclosing the workspace's voxel volume; off
    hides them."""
    from workbench.analysis.geometry3d import mesh_volume
    from workbench.analysis.workspace import WorkspaceSettings, run_workspace
    from workbench.gui.state import Manipulator
    from workbench.gui.view3d import RobotView3D
    m = Manipulator([workbench.load_robot("orthoglide"), workbench.load_robot("1prrr-2prpar")])
    v = RobotView3D()
    v.set_manipulator(m)
    v.resize(800, 500)
    qtbot.addWidget(v)
    v.show()
    qtbot.waitExposed(v)
    n_items = len(v.gl_view.items)
    assert all(not it.surfaces for it in v._items)           # off by default, nothing built
    v.set_mesh_visible(True)
    assert v.surfaces_pending()                              # computed off the GUI thread
    _wait_surfaces(v, qtbot)
    assert len(v.gl_view.items) == n_items + 2
    for k, (it, r) in enumerate(zip(v._items, m.robots)):
        mesh = it.surfaces["workspace"]
        assert mesh.visible()
        Vd = mesh.opts["meshdata"].vertexes()
        F = mesh.opts["meshdata"].faces()
        assert 1000 < len(Vd) < 50000
        # placed like the robot, and enclosing the workspace (independent voxel count)
        V = Vd - v.offsets[k]
        ws = run_workspace(r, WorkspaceSettings(step=0.01, refine=False))
        assert mesh_volume(V, F) == pytest.approx(ws.volume_voxels, rel=0.08)
        lo, hi = ws.bbox[:, 0], ws.bbox[:, 1]
        assert np.all(V.min(0) > lo - 0.025) and np.all(V.max(0) < hi + 0.025)
    qtbot.wait(50)
    v.set_mesh_visible(False)
    assert all(not it.surfaces["workspace"].visible() for it in v._items)
    # on again: the cached meshes are shown at once, no new computation
    v.set_mesh_visible(True)
    assert not v.surfaces_pending()
    assert all(it.surfaces["workspace"].visible() for it in v._items)
    # overlay: rebuilt at the common origin
    v.set_layout_mode("overlay")
    Vd = v._items[1].surfaces["workspace"].opts["meshdata"].vertexes()
    np.testing.assert_allclose(Vd, v.surface_mesh(m.robots[1], "workspace")[0], atol=1e-6)


def test_singularity_surface_passes_through_the_diagonal_root(view, qtbot):
    """The Orthoglide's det A = 0 surface passes by the closed-form root (L/sqrt 6)(1, 1, 1)
    on the main diagonal (L = 0.31), and lies where det A vanishes and the IGM is real."""
    from workbench.analysis.singularities import singularity_functions
    view.set_singularity_visible(True)
    _wait_surfaces(view, qtbot)
    mesh = view._items[0].surfaces["singularity"]
    assert mesh.visible()
    V = mesh.opts["meshdata"].vertexes() - view.offsets[0]
    assert len(V) > 100
    p = 0.31 / np.sqrt(6.0) * np.ones(3)
    assert np.min(np.linalg.norm(V - p, axis=1)) < 0.01
    dA, _, _ = singularity_functions(view.manipulator.robots[0], V.astype(float))
    assert np.all(np.isfinite(dA))
    assert np.max(np.abs(dA)) < 0.02
    # the colour is the warning red, semi-transparent
    c = mesh.opts["color"]
    assert c[0] > 0.8 and c[1] < 0.2 and c[3] < 1.0
    view.set_singularity_visible(False)
    assert not mesh.visible()
    qtbot.wait(30)


def test_closing_the_view_during_a_surface_computation(view, qtbot):
    """Releasing the view while its surfaces are being computed cancels the worker and waits
    for it (no thread left running, no crash)."""
    view.set_mesh_visible(True)
    view.set_singularity_visible(True)
    workers = [w for w, _, _ in view._surface_workers]
    assert workers
    view.release_gl()
    assert not view.surfaces_pending()
    assert all(w.isFinished() for w in workers)
    assert all(w.outcome in ("cancelled", "ok") for w in workers)
    qtbot.wait(30)


def test_dragging_a_leg_link_moves_the_platform_through_the_kinematics(view, qtbot):
    """Pick the middle of a parallelogram bar (no handle, no slider there) and drag it: the
    platform moves so that the grabbed point of that bar follows the mouse in the plane facing
    the camera, and every leg is at the IGM of the new platform position."""
    from workbench.gui.state import BodyDrag, project_point, robot_drawing
    m = view.manipulator
    r = m.robots[0]
    glv = view.gl_view
    d = robot_drawing(r, m.theta(0))
    k = int(np.flatnonzero(d.segment_leg == 1)[0])          # a bar of leg b
    a, b = d.segments[k]
    X0 = a + 0.6 * (b - a)
    view_m, proj, w, h = glv.matrices()
    x0, y0 = project_point(view_m, proj, w, h, X0 + view.offsets[0])
    assert glv.body_at(x0, y0)[:2] == (0, k)
    P0 = m.P.copy()
    _mouse(glv, "press", x0, y0)
    drag = glv._drag[0]
    assert isinstance(drag, BodyDrag) and drag.segment == k
    for j in range(1, 6):
        _mouse(glv, "move", x0 + 2 * j, y0 - 1.5 * j)
    o, dirn = glv.ray_at(x0 + 10, y0 - 7.5)
    target = drag.target(o - view.offsets[0], dirn)
    X = drag.points(r, m.P[None])[0]
    _mouse(glv, "release", x0 + 10, y0 - 7.5)
    assert np.linalg.norm(m.P - P0) > 1e-3, "the platform did not follow the link"
    assert not m.last_move.clamped
    np.testing.assert_allclose(X, target, atol=1e-5)            # the point is under the mouse
    np.testing.assert_allclose(m.status[0].q, np.asarray(r.inverse_kinematics(m.P[None]))[0],
                               atol=1e-12)


def test_escape_arrow_near_the_parallel_singularity(view, qtbot):
    """Near the Orthoglide's parallel singularity on the diagonal the view draws the way out,
    which points back down the diagonal, and Step away raises 1/kappa."""
    from workbench.gui.state import inverse_condition
    m = view.manipulator
    r = m.robots[0]
    m.move_to([0.0, 0.0, 0.0])
    m.move_to(np.full(3, 0.118))
    it = view._items[0]
    assert m.status[0].level >= 1 and it.escape.visible()
    arrow = it.escape.pos[1] - it.escape.pos[0]
    np.testing.assert_allclose(arrow / np.linalg.norm(arrow), -np.ones(3) / np.sqrt(3), atol=1e-4)
    before = inverse_condition(r, m.P[None])[0]
    m.escape(0.005)
    assert inverse_condition(r, m.P[None])[0] > before
    m.move_to([0.0, 0.0, 0.0])
    assert not it.escape.visible()


def test_dragging_a_waypoint_in_the_view_moves_it_in_the_table(qtbot, gl_ok, tmp_path):
    from workbench.gui.app import MainWindow
    w = MainWindow()
    qtbot.addWidget(w)
    w.resize(1366, 768)
    w.show()
    qtbot.waitExposed(w)
    tab = w.trajectory
    # the middle waypoint away from the platform handle (at the origin)
    tab.set_waypoints([(-0.05, -0.04, -0.03), (0.03, -0.02, 0.0), (0.05, 0.04, 0.03)])
    glv = w.view3d.gl_view
    np.testing.assert_allclose(w.view3d.waypoints, tab.waypoints(), atol=0)
    qtbot.wait(50)
    x0, y0 = glv.waypoint_pixel(0, 1)
    assert glv.waypoint_at(x0, y0) == (0, 1)
    _mouse(glv, "press", x0, y0)
    assert glv._drag is not None and len(glv._drag) == 3, glv._drag
    for k in range(1, 6):
        _mouse(glv, "move", x0 + 6 * k, y0 + 2 * k)
    _mouse(glv, "release", x0 + 30, y0 + 10)
    W = tab.waypoints()
    assert np.linalg.norm(W[1] - [0.03, -0.02, 0.0]) > 3e-3, "the waypoint did not follow"
    np.testing.assert_allclose(w.manipulator.P, 0.0, atol=0)       # the platform stayed
    assert W[1][2] == pytest.approx(0.0, abs=1e-9)                 # on the XY drag plane
    np.testing.assert_allclose(W[[0, 2]], [(-0.05, -0.04, -0.03), (0.05, 0.04, 0.03)], atol=1e-12)
    np.testing.assert_allclose(w.view3d.waypoints[1], W[1], atol=1e-5)   # table shows 0.01 mm
    w.close()
