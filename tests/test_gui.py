"""GUI tests without OpenGL (pytest-qt; Qt's offscreen platform when there is no display).

The 3D view is off here (the window shows why); its tests are in tests/test_gui_3d.py. Each
test builds a view from core objects, changes the model through the GUI and checks the result
against the core API (``robot.inverse_kinematics``, the closed-form IGM, ``workbench validate``).
"""

import os
import subprocess
import sys
import time

# Before Qt is imported: without a display use the offscreen platform. Under a display (CI runs
# the suite in xvfb-run) keep it, so that tests/test_gui_3d.py can use OpenGL in this process.
if not os.environ.get("DISPLAY"):
    os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")

import numpy as np
import pytest

pytest.importorskip("PySide6")
pytest.importorskip("pytestqt")

import workbench  # noqa: E402
from workbench.gui.view3d import prepare_application  # noqa: E402

prepare_application()     # before pytest-qt creates the QApplication
from workbench.gui.state import (Drag, Manipulator, drag_on_axis, feasible,  # noqa: E402
                                 project_point, screen_ray)

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

STUDY = """\
schema_version = 1
kind = "study"
name = "gui-test"
description = "two robots, trajectory and dynamics"

[[robots]]
key = "og"
robot = "orthoglide"

[[robots]]
key = "prrr"
robot = "1prrr-2prpar"

[analyses.trajectory]
enabled = true
law = "waypoints"
waypoints = [[-0.05, -0.04, -0.03], [0.0, 0.02, 0.0], [0.05, 0.04, 0.03]]
duration = 0.5

[analyses.dynamics]
enabled = true
"""


@pytest.fixture
def window(qtbot, monkeypatch):
    """The main window with the 3D view off (these tests need no OpenGL)."""
    monkeypatch.setenv("WORKBENCH_NO_GL", "1")
    from workbench.gui.app import MainWindow
    w = MainWindow()
    qtbot.addWidget(w)
    w.resize(1400, 900)
    return w


@pytest.fixture
def study_file(tmp_path):
    p = tmp_path / "gui-test.toml"
    p.write_text(STUDY)
    return p


def ik(robot, P):
    """q from the public API, unmasked (the pose must be reachable)."""
    q = robot.inverse_kinematics(np.atleast_2d(P))
    assert not np.ma.is_masked(q)
    return np.asarray(q)[0]


# --- Qt-free state --------------------------------------------------------------------------
def test_screen_ray_and_projection_round_trip():
    rng = np.random.default_rng(1)
    # a perspective camera looking at the origin from +z (OpenGL conventions)
    f, n_, fa = 1.0 / np.tan(np.radians(30)), 0.01, 100.0
    proj = np.array([[f / 1.5, 0, 0, 0], [0, f, 0, 0],
                     [0, 0, (fa + n_) / (n_ - fa), 2 * fa * n_ / (n_ - fa)], [0, 0, -1, 0]])
    view = np.eye(4)
    view[2, 3] = -2.0
    for X in rng.uniform(-0.3, 0.3, (20, 3)):
        px = project_point(view, proj, 600, 400, X)
        o, d = screen_ray(view, proj, 600, 400, *px)
        # X lies on the ray under its own pixel
        t = (X - o) @ d
        np.testing.assert_allclose(o + t * d, X, atol=1e-9)


def test_drag_constraints_keep_plane_and_axis():
    rng = np.random.default_rng(2)
    P0 = np.array([0.01, -0.02, 0.03])
    o0, d0 = np.array([0.0, 0.0, 2.0]), np.array([0.0, 0.0, -1.0])
    for _ in range(10):
        o = o0 + rng.normal(0, 0.05, 3)
        d = d0 + rng.normal(0, 0.2, 3)
        d /= np.linalg.norm(d)
        plane = Drag("XY plane", P0, (o0, d0)).target(o, d)
        assert plane[2] == pytest.approx(P0[2], abs=1e-12)
        axis = Drag("Z axis", P0, (o0 + [0.3, 0, 0], (d0 + [-0.15, 0, 0]) / np.linalg.norm(d0 + [-0.15, 0, 0]))).target(o, d)
        np.testing.assert_allclose(axis[:2], P0[:2], atol=1e-12)
    # closest point of a line to a ray, against a hand computation: the x axis and a
    # vertical ray through (0.2, 0, 1)
    hit = drag_on_axis(np.array([0.2, 0.0, 1.0]), np.array([0.0, 0.0, -1.0]), np.zeros(3),
                       np.array([1.0, 0, 0]))
    np.testing.assert_allclose(hit, [0.2, 0, 0], atol=1e-12)


def test_manipulator_clamps_to_last_reachable_pose():
    r = workbench.load_robot("orthoglide")
    m = Manipulator([r])
    res = m.move_to([0.5, 0.0, 0.0])           # q1 would leave its stroke
    assert res.clamped and res.reasons
    assert any("q1" in s for s in res.reasons)
    # the clamped pose is accepted and a step further along the move is not
    assert feasible(r, m.P[None])[0]
    assert not feasible(r, (m.P + [2e-5, 0, 0])[None])[0]
    # independent check: the stroke end q1 = 0.439 m, on y = z = 0: x + l4 + l7 = 0.439
    assert m.P[0] == pytest.approx(r.strokes[0, 1] - 0.31 - 0.05, abs=1e-5)
    np.testing.assert_allclose(m.status[0].q, ik(r, m.P), atol=1e-12)


def test_set_actuator_moves_to_the_forward_kinematics():
    r = workbench.load_robot("orthoglide")
    m = Manipulator([r])
    res = m.set_actuator(0, 1, 0.33)
    assert not res.clamped
    np.testing.assert_allclose(m.status[0].q, [0.36, 0.33, 0.36], atol=1e-12)
    np.testing.assert_allclose(ik(r, m.P), [0.36, 0.33, 0.36], atol=1e-12)
    res = m.set_actuator(0, 1, 2.0)      # no assembly: refused, the pose stays
    assert res.clamped and m.status[0].q[1] == pytest.approx(0.33)


def test_manipulator_refuses_parallel_singularity():
    """Along the Orthoglide's main diagonal det A changes sign (a parallel singularity): the
    move stops before it, with the conditioning warning, and nothing is NaN."""
    r = workbench.load_robot("orthoglide", {"actuators": {k: [0.0, 0.8] for k in ("q1", "q2", "q3")}})
    m = Manipulator([r])
    res = m.move_to([0.2, 0.2, 0.2])
    assert res.clamped
    assert any("singular" in s for s in res.reasons)
    st = m.status[0]
    assert np.all(np.isfinite(st.q)) and np.all(np.isfinite(st.J))
    assert st.inv_cond >= m.min_inv_cond - 1e-6
    assert st.level >= 1            # warned (orange) at the boundary
    A, _, _ = r.velocity_matrices(m.P[None])
    assert np.linalg.det(A)[0] > 0


# --- window ----------------------------------------------------------------------------------
def test_window_without_gl_says_why(window):
    assert window.view3d.gl_view is None
    assert "3D view off" in window.view3d.label.text()
    # the rest works: both robots in the status panel and the maps
    assert len(window.status_panel.boxes) == 2
    assert len(window.maps.images) == 2


def test_offscreen_platform_is_detected(qapp, monkeypatch):
    from PySide6 import QtGui
    from workbench.gui import view3d
    if QtGui.QGuiApplication.platformName() != "offscreen":
        pytest.skip("not running on the offscreen platform")
    monkeypatch.delenv("WORKBENCH_NO_GL", raising=False)
    monkeypatch.setattr(view3d, "_GL_REASON_CACHE", [])
    reason = view3d.gl_unavailable_reason()
    assert reason and "offscreen" in reason


def test_cli_does_not_load_qt():
    code = ("import sys, workbench.cli as c; c.build_parser(); "
            "print(any(m.startswith(('PySide6', 'pyqtgraph')) for m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT,
                         timeout=120)
    assert out.stdout.strip() == "False", out.stderr


def test_loading_a_study_fills_the_panels(window, study_file):
    assert window.open_study(study_file)
    sp = window.study
    assert [k for k, _ in sp.robots] == ["og", "prrr"]
    assert sp.item_for(("robots", 0, "overrides", "geometry", "l4a")).text(1) == "0.31"
    assert sp.item_for(("analyses", "trajectory", "duration")).text(1) == "0.5"
    assert sp.errors == []
    assert [b.title() for b in window.status_panel.boxes] == ["Orthoglide", "1PRRR+2PRPaR"]
    assert len(window.manipulator.robots) == 2
    # the trajectory tab took the study's waypoints
    np.testing.assert_allclose(window.trajectory.waypoints(),
                               [[-0.05, -0.04, -0.03], [0.0, 0.02, 0.0], [0.05, 0.04, 0.03]])
    assert window.trajectory.law.currentText() == "waypoints"


def test_editing_a_leg_length_updates_the_robot(window, study_file):
    window.open_study(study_file)
    window.manipulator.move_to([0.03, -0.02, 0.01])
    P = window.manipulator.P.copy()
    window.study.set_value(("robots", 0, "overrides", "geometry", "l4a"), 0.35)
    r = window.manipulator.robots[0]
    assert r.legs[0].l4 == 0.35
    # independent: eq. 3, q1 = x + sqrt(l4a^2 - y^2 - z^2) + l7a
    q1 = P[0] + np.sqrt(0.35 ** 2 - P[1] ** 2 - P[2] ** 2) + 0.05
    assert window.manipulator.status[0].q[0] == pytest.approx(q1, abs=1e-12)
    assert window.status_panel.boxes[0].fields["q"].text().split()[0] == f"{q1 * 1e3:.2f}"
    # an invalid value is shown inline and the last valid robot stays
    window.study.set_value(("robots", 0, "overrides", "geometry", "l4a"), -0.1)
    item = window.study.item_for(("robots", 0, "overrides", "geometry", "l4a"))
    assert "positive" in item.text(2)
    assert window.manipulator.robots[0].legs[0].l4 == 0.35
    assert any("l4a" in e.one_line() for e in window.study.errors)
    # and a settings error too
    window.study.set_value(("analyses", "trajectory", "duration"), -1.0)
    assert "positive" in window.study.item_for(("analyses", "trajectory", "duration")).text(2)


def test_adding_and_removing_robots(window, study_file):
    window.open_study(study_file)
    sp = window.study
    sp.add_robot("orthoglide")
    assert [k for k, _ in sp.robots] == ["og", "prrr", "orthoglide"]
    assert len(window.manipulator.robots) == 3 and len(window.status_panel.boxes) == 3
    assert len(window.maps.images) == 3
    sp.remove_robot(0)
    assert [k for k, _ in sp.robots] == ["prrr", "orthoglide"]
    assert [r.name for r in window.manipulator.robots] == ["1PRRR+2PRPaR", "Orthoglide"]
    sp.add_robot("no-such-robot")
    assert any("no-such-robot" in e.one_line() for e in sp.errors)
    assert len(window.manipulator.robots) == 2


def test_jog_and_spin_boxes_solve_the_ik(window, qtbot):
    m = window.manipulator
    window.jog.step.setValue(10.0)
    window.jog.jog(0, +1)
    window.jog.jog(2, -1)
    np.testing.assert_allclose(m.P, [0.01, 0.0, -0.01], atol=1e-12)
    window.jog.spins[1].setValue(25.0)
    np.testing.assert_allclose(m.P, [0.01, 0.025, -0.01], atol=1e-12)
    for r, st in zip(m.robots, m.status):
        np.testing.assert_allclose(st.q, ik(r, m.P), atol=1e-12)
        np.testing.assert_allclose(st.J @ st.Jinv, np.eye(3), atol=1e-12)


def test_clamped_move_is_warned_in_the_status_panel(window):
    res = window.manipulator.move_to([0.0, 0.0, 0.6])
    assert res.clamped
    assert "clamped" in window.status_panel.warning.text()
    assert "clamped" in window.clamp_label.text()
    for r, st in zip(window.manipulator.robots, window.manipulator.status):
        assert st.reachable
        np.testing.assert_allclose(st.q, ik(r, window.manipulator.P), atol=1e-12)


def test_map_shows_the_singularity_curve(window):
    """On the Orthoglide's slice z = 110 mm the parallel singularity det A = 0 crosses the
    workspace near the main diagonal: the map draws it, and det A changes sign across it."""
    pytest.importorskip("workbench.analysis.maps")
    maps = window.maps
    maps.quantity.setCurrentText("det A")
    maps.slider.setValue(110)
    maps.recompute()
    curve = maps.curves[0][0]
    curve.generatePath()
    assert curve.path is not None and curve.path.elementCount() > 2
    r = window.manipulator.robots[0]
    A1, _, _ = r.velocity_matrices(np.array([[0.10, 0.10, 0.11]]))
    A2, _, _ = r.velocity_matrices(np.array([[0.16, 0.16, 0.11]]))
    assert np.linalg.det(A1)[0] > 0 > np.linalg.det(A2)[0]


def test_map_click_moves_the_robot(window):
    maps = window.maps
    maps.slider.setValue(20)
    maps.recompute()
    res = maps.click_at(40.0, -30.0)
    np.testing.assert_allclose(window.manipulator.P, [0.04, -0.03, 0.02], atol=1e-12)
    assert not res.clamped
    # the map value under the click is 1/kappa of the robot there
    u, v, img = maps._last[0]
    i, j = np.argmin(abs(u - 0.04)), np.argmin(abs(v + 0.03))
    r = window.manipulator.robots[0]
    assert img[i, j] == pytest.approx(1.0 / float(r.condition_number([[u[i], v[j], 0.02]])[0]),
                                      rel=1e-9)


def test_real_mouse_click_on_a_map(window, qtbot):
    """A left click on the map image (through Qt's event delivery and pyqtgraph's scene)
    moves the platform to the clicked point of the slice."""
    from PySide6 import QtCore
    window.show()
    qtbot.waitExposed(window)
    window.tabs.setCurrentWidget(window.maps)
    qtbot.wait(50)
    maps = window.maps
    maps.slider.setValue(0)
    maps.recompute()
    plot = maps.plots[0]
    scene_pt = plot.vb.mapViewToScene(QtCore.QPointF(30.0, -20.0))
    px = maps.glw.mapFromScene(scene_pt)
    qtbot.mouseClick(maps.glw.viewport(), QtCore.Qt.MouseButton.LeftButton, pos=px)
    qtbot.wait(50)
    np.testing.assert_allclose(window.manipulator.P[:2], [0.030, -0.020], atol=3e-3)
    assert window.manipulator.P[2] == pytest.approx(0.0, abs=1e-12)


def test_trajectory_tab_plots_and_animates(window, study_file):
    pytest.importorskip("workbench.analysis.trajectory")
    window.open_study(study_file)
    tab = window.trajectory
    assert tab.compute(), tab.error.text()
    assert len(tab.results) == 2
    r, tr, dyn = tab.results[1]
    assert tr.q.shape == (len(tr.t), 3)
    tab.time.setValue(500)       # half-way
    k = int(np.searchsorted(tr.t, 0.5 * tr.t[-1]))
    np.testing.assert_allclose(window.manipulator.P, tr.x[k], atol=1e-12)
    np.testing.assert_allclose(window.manipulator.status[1].q, tr.q[k], atol=1e-9)
    if dyn is not None:
        assert dyn.F.shape == tr.q.shape
    # a waypoint from the current pose
    n = tab.table.rowCount()
    tab.add_current_pose()
    assert tab.table.rowCount() == n + 1


def test_worker_keeps_the_window_responsive_and_cancels(window, qtbot):
    """A long computation in the worker: the event loop keeps running (timer ticks), progress
    reaches the bar, and Cancel stops it through its cancel callback."""
    from workbench.errors import Cancelled

    def long_job(progress=None, cancel=None):
        t0 = time.perf_counter()
        while time.perf_counter() - t0 < 20.0:
            if cancel():
                raise Cancelled("stopped")
            progress(min(1.0, (time.perf_counter() - t0) / 20.0), "working")
            time.sleep(0.01)
        return "finished"

    ticks = []
    from PySide6 import QtCore
    timer = QtCore.QTimer(interval=20)
    timer.timeout.connect(lambda: ticks.append(time.perf_counter()))
    timer.start()
    w = window.start_worker(long_job)
    qtbot.waitUntil(lambda: window.progress.value() > 0, timeout=5000)
    qtbot.wait(400)
    assert len(ticks) >= 8, "the GUI thread was blocked during the run"
    assert window.cancel_btn.isEnabled()
    with qtbot.waitSignal(w.was_cancelled, timeout=5000):
        window.cancel_run()
    w.wait(2000)
    timer.stop()
    assert w.outcome == "cancelled"
    assert window.progress_label.text() == "cancelled"
    assert window.cancel_btn.isEnabled() is False


@pytest.mark.timeout(150)
def test_study_run_in_the_worker_loads_results_and_can_be_cancelled(window, study_file, tmp_path,
                                                                    qtbot):
    runner = pytest.importorskip("workbench.studies.runner")
    assert runner.run_study
    window.open_study(study_file)
    for k in ("workspace", "pinocchio", "pybullet"):     # keep the run short
        if ("analyses", k, "enabled") in window.study._items:
            window.study.set_value(("analyses", k, "enabled"), False)
    out = tmp_path / "results"
    w = window.run_study(out, formats=())
    assert w is not None
    ticks = []
    from PySide6 import QtCore
    timer = QtCore.QTimer(interval=20)
    timer.timeout.connect(lambda: ticks.append(1))
    timer.start()
    qtbot.waitUntil(lambda: not w.isRunning(), timeout=60000)
    qtbot.wait(50)
    timer.stop()
    assert w.outcome == "ok", window.log_panel.toPlainText()
    assert (out / "results.json").is_file()
    assert window.results_dir == out
    assert window.results_tree.topLevelItemCount() > 0
    assert len(window.trajectory.results) == 2
    # the report of the loaded results, from the menu action's method
    from workbench.gui import study_model
    if study_model.render_report_function() is not None:
        assert window.export_report(("html",)) is not None, window.log_panel.toPlainText()
        assert (out / "report.html").is_file()
        (out / "report.html").unlink()
        wr = window.export_report(("html",), background=True)      # as the menu does
        qtbot.waitUntil(lambda: not wr.isRunning(), timeout=60000)
        assert wr.outcome == "ok" and (out / "report.html").is_file()
    # cancel a second run at once: the results folder stays as it was
    before = (out / "results.json").read_bytes()
    w2 = window.run_study(out, formats=())
    window.cancel_run()
    qtbot.waitUntil(lambda: not w2.isRunning(), timeout=60000)
    qtbot.wait(50)
    assert w2.outcome in ("cancelled", "ok")
    if w2.outcome == "cancelled":
        assert (out / "results.json").read_bytes() == before


def test_save_then_validate_accepts_the_file(window, study_file, tmp_path):
    window.open_study(study_file)
    window.study.set_value(("robots", 1, "overrides", "geometry", "l4b"), 0.33)
    window.trajectory.duration.setValue(0.8)
    out = tmp_path / "saved.toml"
    window.save_study(out)
    proc = subprocess.run([sys.executable, "-m", "workbench", "validate", str(out)],
                          capture_output=True, text=True, cwd=ROOT, timeout=120)
    if "not available" in proc.stderr:
        pytest.skip("workbench validate is not installed: " + proc.stderr.strip())
    assert proc.returncode == 0, proc.stderr
    # what was saved is what the panels showed, read back through the studies package
    from workbench.gui import study_model
    table, errors = study_model.load_study_table(out)
    assert errors == []
    assert table["robots"][1]["overrides"]["geometry"]["l4b"] == 0.33
    assert table["analyses"]["trajectory"]["duration"] == 0.8


@pytest.mark.timeout(150)
def test_saved_map_slices_of_loaded_results(window, tmp_path, qtbot):
    """A small workspace-and-maps study run in the worker: its saved map slices appear in the
    Maps tab's slice control ("saved: z = 0 mm", ...), choosing one shows exactly the saved
    array instead of the live map, and moving the slider goes back to the live map."""
    pytest.importorskip("workbench.studies.runner")
    pytest.importorskip("workbench.analysis.maps")
    import re
    from pathlib import Path
    text = Path(ROOT, "studies", "workspace-only.toml").read_text()
    text = re.sub(r"(?m)^step = .*$", "step = 0.04", text)
    text = re.sub(r"(?m)^resolution = .*$", "resolution = 15", text)
    text = re.sub(r"(?m)^grid_resolution = .*$", "grid_resolution = 0", text)
    text = re.sub(r"(?m)^singularities = .*$", "singularities = false", text)
    text = text.replace("[report]", '[[analyses.maps.slices]]\naxis = "y"\nvalue = 0.02\n\n[report]')
    study = tmp_path / "tiny.toml"
    study.write_text(text)
    assert window.open_study(study), window.log_panel.toPlainText()
    maps = window.maps
    assert maps.saved_labels() == []
    out = tmp_path / "tiny-results"
    w = window.run_study(out, formats=())
    assert w is not None, window.log_panel.toPlainText()
    qtbot.waitUntil(lambda: not w.isRunning(), timeout=120000)
    qtbot.waitUntil(lambda: window.results_dir == out, timeout=5000)
    assert w.outcome == "ok", window.log_panel.toPlainText()
    assert maps.saved_labels() == ["saved: z = 0 mm", "saved: z = 50 mm", "saved: x = 0 mm",
                                   "saved: y = 20 mm"]
    assert maps.source.currentText() == "live"              # live stays the default
    with np.load(out / "arrays.npz") as z:
        saved = {k: z[k] for k in z.files}
    key = "orthoglide/maps/"
    img = maps.images[0]
    # z = 50 mm: the image is the saved 1/kappa array, on the saved grid
    assert maps.select_saved("saved: z = 50 mm")
    assert maps.axis.currentText() == "z" and maps.slider.value() == 50
    np.testing.assert_array_equal(img.image, saved[key + "s1_inverse_condition"])
    u, v, _ = maps._last[0]
    np.testing.assert_array_equal(u, saved[key + "s1_u"])
    np.testing.assert_array_equal(v, saved[key + "s1_v"])
    assert len(u) == 15
    # det A, masked to the reachable nodes as the live map is
    maps.quantity.setCurrentText("det A")
    reach = saved[key + "s1_reachable"]
    np.testing.assert_array_equal(img.image, np.where(reach, saved[key + "s1_detA"], np.nan))
    maps.quantity.setCurrentText("1/kappa")
    # x = 0 (in-plane y, z as the live map): also the saved array
    assert maps.select_saved("saved: x = 0 mm")
    assert maps.axis.currentText() == "x"
    np.testing.assert_array_equal(img.image, saved[key + "s2_inverse_condition"])
    clicked = "saved: x = 0 mm"
    # y = 20 mm is saved as (z, x): shown transposed, x horizontal and z vertical as live,
    # and each pixel is 1/kappa of the robot at its (x, 0.02, z)
    assert maps.select_saved("saved: y = 20 mm")
    np.testing.assert_array_equal(img.image, saved[key + "s3_inverse_condition"].T)
    u, v, ic = maps._last[0]
    np.testing.assert_array_equal(u, saved[key + "s3_v"])        # x
    r = window.manipulator.robots[0]
    i, j = np.nonzero(np.isfinite(ic))
    i, j = i[::7], j[::7]
    assert len(i) > 3
    kappa = np.asarray(r.condition_number(np.stack([u[i], np.full(len(i), 0.02), v[j]], -1)))
    np.testing.assert_allclose(ic[i, j], 1.0 / kappa, rtol=1e-9)
    # a click on the saved map moves the platform into the saved slice
    assert maps.select_saved(clicked)
    maps.click_at(20.0, -10.0)
    np.testing.assert_allclose(window.manipulator.P, [0.0, 0.02, -0.01], atol=1e-12)
    # moving the slider returns to the live computation (the default resolution)
    maps.slider.setValue(10)
    assert maps.source.currentText() == "live"
    maps.recompute()
    assert img.image.shape == (maps.n, maps.n)
