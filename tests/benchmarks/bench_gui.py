"""Drag-to-frame latency of the 3D view (run under a display, e.g. Xvfb):

    QT_QPA_PLATFORM=xcb xvfb-run -a -s "-screen 0 1600x1000x24" .venv/bin/python tests/benchmarks/bench_gui.py

For each of N mouse-move events of a platform drag it measures the time from sending the
event to the new frame on screen: the event handler (ray, plane intersection, clamped move,
IK, J_h, condition number, singularity distance, status panel), the GL item updates, the
paint and the swap, waited for through the view's frameSwapped signal (second figure: the
event handler alone). Prints the median and the 90th percentile for
one robot, for two robots, for the whole main window, and for the family study's window with
its five robots and with two of them picked in the legend; the floor is a 16 ms median for one
robot and for two robots in the window. Also times the Qt-free part alone (Manipulator.move_to + status) against a naive
per-sample scalar bisection on the numpy layer (kernels off).
"""

from __future__ import annotations

import os
import sys
import time

import numpy as np

os.environ.setdefault("QT_QPA_PLATFORM", "xcb")
sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))

from PySide6 import QtCore, QtGui, QtWidgets  # noqa: E402

import workbench  # noqa: E402
from workbench.gui.state import Manipulator, feasible  # noqa: E402
from workbench.gui.view3d import RobotView3D, gl_unavailable_reason, prepare_application  # noqa: E402

N = 150


def _event(widget, kind, x, y):
    Qt = QtCore.Qt
    t = {"press": QtCore.QEvent.Type.MouseButtonPress, "move": QtCore.QEvent.Type.MouseMove,
         "release": QtCore.QEvent.Type.MouseButtonRelease}[kind]
    btn = Qt.MouseButton.LeftButton if kind != "move" else Qt.MouseButton.NoButton
    held = Qt.MouseButton.LeftButton if kind != "release" else Qt.MouseButton.NoButton
    pos = QtCore.QPointF(x, y)
    return QtGui.QMouseEvent(t, pos, widget.mapToGlobal(pos), btn, held,
                             Qt.KeyboardModifier.NoModifier)


def drag_latency(app, glv, manipulator, n=N):
    """Median and p90 (ms) of event -> frameSwapped, and of event -> handler returned
    (ray, clamped move, IK, status, GL item updates; the paint not included)."""
    x0, y0 = glv.handle_pixel(0)
    QtWidgets.QApplication.sendEvent(glv, _event(glv, "press", x0, y0))
    swapped = []
    glv.frameSwapped.connect(lambda: swapped.append(time.perf_counter()))
    t_swap, t_handler = [], []
    path = [(x0 + 80 * np.sin(2 * np.pi * k / 60), y0 + 50 * np.sin(2 * np.pi * k / 45))
            for k in range(n)]
    for x, y in path:
        swapped.clear()
        t0 = time.perf_counter()
        QtWidgets.QApplication.sendEvent(glv, _event(glv, "move", x, y))
        t_handler.append(time.perf_counter() - t0)
        deadline = t0 + 1.0
        while not swapped and time.perf_counter() < deadline:
            app.processEvents(QtCore.QEventLoop.ProcessEventsFlag.AllEvents, 5)
        if swapped:
            t_swap.append(swapped[0] - t0)
    QtWidgets.QApplication.sendEvent(glv, _event(glv, "release", x0, y0))
    ms = lambda a: (1e3 * float(np.median(a)), 1e3 * float(np.percentile(a, 90)))  # noqa: E731
    return ms(t_swap), ms(t_handler), len(t_swap)


def state_only(robots, n=300):
    """Qt-free time per move (clamped moves included) and a naive scalar-bisection reference."""
    m = Manipulator(robots)
    rng = np.random.default_rng(0)
    targets = rng.uniform(-0.25, 0.25, (n, 3))
    t0 = time.perf_counter()
    for T in targets:
        m.move_to(T)
        m.status
    vec = (time.perf_counter() - t0) / n

    def naive_clamp(P0, P1, iters=40):   # one pose per call, 64 samples then bisection
        last = P0
        for t in np.linspace(0, 1, 64)[1:]:
            P = P0 + t * (P1 - P0)
            if not all(feasible(r, P[None])[0] for r in robots):
                lo, hi = last, P
                for _ in range(iters):
                    mid = 0.5 * (lo + hi)
                    if all(feasible(r, mid[None])[0] for r in robots):
                        lo = mid
                    else:
                        hi = mid
                return lo
            last = P
        return P1

    from workbench import kernels
    P = np.zeros(3)
    with kernels.disabled():          # the reference: the numpy layer, one pose per call
        t0 = time.perf_counter()
        for T in targets[:60]:
            P = naive_clamp(P, T)
        naive = (time.perf_counter() - t0) / 60
    return vec * 1e3, naive * 1e3


def main():
    prepare_application()
    if "--vsync" not in sys.argv:
        # measure the work, not the display's refresh: no swap throttling
        fmt = QtGui.QSurfaceFormat.defaultFormat()
        fmt.setSwapInterval(0)
        QtGui.QSurfaceFormat.setDefaultFormat(fmt)
    app = QtWidgets.QApplication.instance() or QtWidgets.QApplication(sys.argv[:1])
    reason = gl_unavailable_reason()
    if reason:
        print(f"bench_gui: {reason}")
        return 2
    og = workbench.load_robot("orthoglide")
    pr = workbench.load_robot("1prrr-2prpar")
    from OpenGL import GL

    results = {}
    for label, robots in (("1 robot (Orthoglide), 3D view", [og]),
                          ("2 robots side by side, 3D view", [og, pr])):
        m = Manipulator(robots)
        v = RobotView3D()
        v.set_manipulator(m)
        v.resize(900, 640)
        v.show()
        for _ in range(20):
            app.processEvents()
            time.sleep(0.01)
        results[label] = drag_latency(app, v.gl_view, m)
        v.close()
        v.deleteLater()
        app.processEvents()
    from workbench.gui.app import MainWindow
    w = MainWindow()
    w.resize(1560, 960)
    w.show()
    for _ in range(30):
        app.processEvents()
        time.sleep(0.01)
    results["main window, 2 robots (status panel, maps marker)"] = drag_latency(
        app, w.view3d.gl_view, w.manipulator)
    renderer = GL.glGetString(GL.GL_RENDERER)
    w.close()
    # the family study: five robots, then two of them picked in the legend
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    w = MainWindow(os.path.join(root, "studies", "family-comparison.toml"))
    w.resize(1560, 960)
    w.show()
    for _ in range(30):
        app.processEvents()
        time.sleep(0.01)
    results["main window, family study, 5 robots"] = drag_latency(
        app, w.view3d.gl_view, w.manipulator)
    w.legend.set_shown(["orthoglide", "prrr-2prpar"])
    for _ in range(30):
        app.processEvents()
        time.sleep(0.01)
    results["main window, family study, 2 of 5 shown"] = drag_latency(
        app, w.view3d.gl_view, w.manipulator)
    w.close()

    print(f"renderer: {renderer.decode() if renderer else '?'}; {N} drag events each")
    print(f"{'case':55s} {'event -> frameSwapped':>24s} {'event handler only':>24s}")
    for label, ((s50, s90), (r50, r90), got) in results.items():
        print(f"{label:55s} median {s50:6.2f} p90 {s90:6.2f}   median {r50:6.2f} p90 {r90:6.2f} ms"
              + ("" if got == N else f"  ({got}/{N} frames seen)"))
    one = results["1 robot (Orthoglide), 3D view"][0][0]
    two = results["main window, 2 robots (status panel, maps marker)"][0][0]
    print(f"floor: 16 ms median for one robot -> {'PASS' if one < 16 else 'FAIL'} ({one:.2f} ms); "
          f"both robots in the window -> {'PASS' if two < 16 else 'FAIL'} ({two:.2f} ms)")
    five = results["main window, family study, 5 robots"][0][0]
    picked = results["main window, family study, 2 of 5 shown"][0][0]
    print(f"family study: 5 robots {five:.2f} ms ({five / two:.2f}x two robots), two of five "
          f"shown {picked:.2f} ms ({picked / two:.2f}x two robots; floor -> "
          f"{'PASS' if picked < 16 else 'FAIL'})")
    vec1, naive1 = state_only([og])
    vec2, naive2 = state_only([og, pr])
    print(f"Qt-free move_to + status: 1 robot {vec1:.2f} ms, 2 robots {vec2:.2f} ms per move; "
          f"naive per-pose bisection clamp {naive1:.2f} / {naive2:.2f} ms "
          f"(ratio {naive1 / vec1:.1f}x / {naive2 / vec2:.1f}x)")
    return 0 if one < 16 and two < 16 and picked < 16 else 1


if __name__ == "__main__":
    rc = main()
    sys.stdout.flush()
    os._exit(rc)      # skip interpreter teardown of GL objects (nothing left to save)
