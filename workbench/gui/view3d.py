"""The 3D view: robots drawn from their body frames, the workspace cloud, platform dragging.

The view is a thin layer over :class:`workbench.gui.state.Manipulator`: it draws what the
manipulator holds and turns mouse motion into ``manipulator.move_to``. Where OpenGL cannot be
had (Qt's offscreen platform, no GL context, PyOpenGL missing) :func:`gl_unavailable_reason`
says why and :class:`RobotView3D` shows that reason in a label instead of a ``GLViewWidget``
(creating one under the offscreen platform crashes the process).
"""

from __future__ import annotations

import gc
import os
import weakref

import numpy as np
from PySide6 import QtCore, QtGui, QtWidgets

from workbench.gui.state import (DRAG_MODES, LIMIT, WARN, ActuatorDrag, BodyDrag, Drag,
                                 actuator_axes, escape_direction, feasible, nearest_segment,
                                 ManipulatorView, color_for_inv_cond, place_labels,
                                 project_point, robot_drawing, robot_rgba, screen_ray,
                                 side_by_side_offsets, workspace_cloud)

# robot colours: each robot's colour of the study (workbench.reporting.palette, as in the
# report), held by the manipulator with the robots shown
#: near a singularity or a stroke end: magenta, unlike every robot colour and the limit red
WARN_COLOR = (0.85, 0.0, 0.85, 1.0)
LIMIT_COLOR = (0.9, 0.1, 0.1, 1.0)
#: the way out of a singularity (arrow at the platform)
ESCAPE_COLOR = (0.0, 0.65, 0.7, 1.0)
#: trajectory waypoints and the polyline through them
WAYPOINT_COLOR = (0.35, 0.2, 0.6, 0.9)
#: the parallel singularity surface (det A = 0): the warning red, semi-transparent
SINGULAR_SURFACE_COLOR = (1.0, 0.12, 0.08, 0.5)
#: alpha of the workspace surface (in the robot colour, lightened: the shading darkens it)
WORKSPACE_SURFACE_ALPHA = 0.28
#: the surfaces the view can show (computed lazily in a worker thread, see workbench.gui.surfaces)
SURFACES = ("workspace", "singularity")

#: side-by-side offset between robots (m)
SIDE_OFFSET = np.array([0.0, -0.9, 0.0])

_GL_REASON_CACHE: list = []
#: surface workers kept referenced until their thread has finished, independently of the view
#: that started them (a QThread destroyed while running aborts the process)
_SURFACE_THREADS: set = set()
_LIVE_VIEWS: "weakref.WeakSet" = weakref.WeakSet()


def release_all_gl() -> None:
    """Free the GL resources of every live 3D view while their contexts still exist.

    Call before the QApplication goes away (the launcher does it on ``aboutToQuit``; tests do
    it after each test): GL buffers destroyed at interpreter exit, after their context, can
    crash the process.
    """
    for v in list(_LIVE_VIEWS):
        v.release_gl()
    gc.collect()


def prepare_application() -> None:
    """Call before the QApplication exists: share OpenGL contexts between widgets.

    pyqtgraph caches some shader programs per class, valid in the context they were compiled
    in; with shared contexts every GL view (a test creates several) can use them.
    """
    if QtCore.QCoreApplication.instance() is None:
        QtCore.QCoreApplication.setAttribute(QtCore.Qt.ApplicationAttribute.AA_ShareOpenGLContexts)
        from workbench.gui.report_view import prepare_web_engine
        prepare_web_engine()           # QtWebEngine's environment, before the application


def gl_unavailable_reason() -> str | None:
    """Why the 3D view cannot run here, or None when OpenGL is available.

    Checks, in order: ``WORKBENCH_NO_GL`` set; a Qt platform without OpenGL windows
    (offscreen, minimal); pyqtgraph.opengl / PyOpenGL not importable; an OpenGL context that
    cannot be created.
    """
    if os.environ.get("WORKBENCH_NO_GL"):
        return "3D view off: WORKBENCH_NO_GL is set"
    if _GL_REASON_CACHE:
        return _GL_REASON_CACHE[0]
    reason = _gl_reason()
    _GL_REASON_CACHE.append(reason)
    return reason


def _gl_reason() -> str | None:
    app = QtGui.QGuiApplication.instance()
    platform = app.platformName() if app is not None else os.environ.get("QT_QPA_PLATFORM", "")
    if platform in ("offscreen", "minimal", "minimalegl", "vnc"):
        return (f"3D view off: the Qt platform '{platform}' has no OpenGL windows "
                "(run on a display, or under xvfb-run with QT_QPA_PLATFORM=xcb)")
    try:
        import OpenGL.GL  # noqa: F401
        import pyqtgraph.opengl  # noqa: F401
    except Exception as exc:  # pragma: no cover - depends on the installation
        return f"3D view off: pyqtgraph.opengl / PyOpenGL cannot be imported ({exc})"
    ctx = QtGui.QOpenGLContext()
    if not ctx.create():
        return "3D view off: no OpenGL context could be created on this display"
    surf = QtGui.QOffscreenSurface()
    surf.create()
    ok = ctx.makeCurrent(surf)
    if ok:
        ctx.doneCurrent()
    surf.destroy()
    if not ok:
        return "3D view off: the OpenGL context cannot be made current"
    return None


def _qmat_to_np(m) -> np.ndarray:
    return np.array(m.data(), dtype=float).reshape(4, 4).T


def _clean_mesh(vertices, triangles, min_area: float = 1e-9):
    """Drop zero-area triangles and unused vertices (pyqtgraph's vertex normals would be NaN).

    Returns
    -------
    vertices : ndarray, shape (V', 3)
    triangles : ndarray of int, shape (T', 3)
    """
    V = np.asarray(vertices, float).reshape(-1, 3)
    T = np.asarray(triangles, np.int64).reshape(-1, 3)
    if not len(T):
        return np.zeros((0, 3)), np.zeros((0, 3), np.int64)
    n = np.cross(V[T[:, 1]] - V[T[:, 0]], V[T[:, 2]] - V[T[:, 0]])
    T = T[0.5 * np.linalg.norm(n, axis=1) > min_area]
    used = np.unique(T)
    remap = np.full(len(V), -1, np.int64)
    remap[used] = np.arange(len(used))
    return V[used], remap[T]


_TWO_SIDED: list = []


def _two_sided_shader():
    """A shader lit on both sides (pyqtgraph's 'shaded' leaves back faces nearly black, which
    turns a translucent surface grey): ``rgb * (0.6 + 0.4 |n . l|)``."""
    if not _TWO_SIDED:
        from pyqtgraph.opengl import shaders
        _TWO_SIDED.append(shaders.ShaderProgram("workbench_two_sided", [
            shaders.VertexShader("""
                uniform mat4 u_mvp;
                uniform mat3 u_normal;
                attribute vec4 a_position;
                attribute vec3 a_normal;
                attribute vec4 a_color;
                varying vec4 v_color;
                varying vec3 v_normal;
                void main() {
                    v_normal = normalize(u_normal * a_normal);
                    v_color = a_color;
                    gl_Position = u_mvp * a_position;
                }
            """),
            shaders.FragmentShader("""
                #ifdef GL_ES
                precision mediump float;
                #endif
                varying vec4 v_color;
                varying vec3 v_normal;
                void main() {
                    float p = abs(dot(normalize(v_normal), normalize(vec3(0.3, -0.5, 0.8))));
                    gl_FragColor = vec4(v_color.rgb * (0.6 + 0.4 * p), v_color.a);
                }
            """)]))
    return _TWO_SIDED[0]


def _mesh_data(gl, vertices, triangles):
    """A pyqtgraph MeshData with vertex normals computed here, vectorised: pyqtgraph's own
    loop (per vertex, in the paint) is slow for big meshes and gives NaN where the face
    normals around a vertex cancel (a fold where a clipped surface meets the box)."""
    md = gl.MeshData(vertexes=vertices, faces=triangles)
    V = np.asarray(vertices, float)
    T = np.asarray(triangles, np.int64)
    fn = np.cross(V[T[:, 1]] - V[T[:, 0]], V[T[:, 2]] - V[T[:, 0]])
    fn /= np.maximum(np.linalg.norm(fn, axis=1, keepdims=True), 1e-300)
    vn = np.zeros_like(V)
    for k in range(3):
        np.add.at(vn, T[:, k], fn)
    norm = np.linalg.norm(vn, axis=1, keepdims=True)
    vn = np.where(norm > 1e-9, vn / np.maximum(norm, 1e-300), [0.0, 0.0, 1.0])
    md._vertexNormals = vn.astype(np.float32)
    return md


def _box_mesh(size):
    """Vertices (8, 3) and faces (12, 3) of a box centred at 0 with edge lengths ``size``."""
    sx, sy, sz = 0.5 * np.asarray(size)
    v = np.array([[x, y, z] for x in (-sx, sx) for y in (-sy, sy) for z in (-sz, sz)])
    f = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                  [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]])
    return v, f


class _RobotItems:
    """The GL items of one robot."""

    def __init__(self, gl, view, robot, color, offset, alpha=1.0):
        self.gl = gl
        self.robot = robot
        self.color = np.array(color)
        self.color[3] = alpha
        self.offset = np.asarray(offset, float)
        self.items = []
        axes = actuator_axes(robot) + self.offset
        self.axes = gl.GLLinePlotItem(pos=axes.reshape(-1, 3), mode="lines", width=2,
                                      color=(0.55, 0.55, 0.55, 0.8 * alpha), antialias=True)
        self.lines = gl.GLLinePlotItem(pos=np.zeros((2, 3)), mode="lines", width=4, antialias=True)
        self.box_edges = gl.GLLinePlotItem(pos=np.zeros((2, 3)), mode="lines", width=1.5,
                                           color=tuple(self.color[:3] * 0.55) + (alpha,),
                                           antialias=True)
        self.box_edges.setDepthValue(1)
        self.joints = gl.GLScatterPlotItem(pos=np.zeros((1, 3)), size=7, color=(0.2, 0.2, 0.2, alpha))
        v, f = _box_mesh((0.09, 0.07, 0.07))
        self.sliders = []
        for _ in robot.legs:
            light = 0.55 + 0.45 * self.color[:3]
            m = gl.GLMeshItem(vertexes=v, faces=f, smooth=False, drawEdges=False,
                              color=tuple(light) + (self.color[3],), glOptions="opaque")
            self.sliders.append(m)
        self.platform = gl.GLMeshItem(vertexes=np.zeros((3, 3)), faces=np.array([[0, 1, 2]]),
                                      smooth=False, color=(0.3, 0.8, 0.3, alpha), glOptions="opaque")
        self.handle = gl.GLScatterPlotItem(pos=np.zeros((1, 3)), size=16,
                                           color=(1.0, 0.9, 0.0, 1.0))
        self.guide = gl.GLLinePlotItem(pos=np.zeros((2, 3)), mode="lines", width=2,
                                       color=(0.85, 0.7, 0.0, 0.9), antialias=True)
        from OpenGL import GL
        on_top = {GL.GL_DEPTH_TEST: False, GL.GL_BLEND: True,
                  GL.GL_CULL_FACE: False, "glBlendFunc": (GL.GL_SRC_ALPHA, GL.GL_ONE_MINUS_SRC_ALPHA)}
        self.handle.setGLOptions(on_top)
        self.guide.setGLOptions(on_top)
        self.handle.setDepthValue(10)
        self.guide.setDepthValue(9)
        self.waypoints = gl.GLScatterPlotItem(pos=np.zeros((1, 3)), size=11, pxMode=True,
                                              color=WAYPOINT_COLOR)
        self.waypoints.setGLOptions("translucent")
        self.path = gl.GLLinePlotItem(pos=np.zeros((2, 3)), color=WAYPOINT_COLOR, width=1.5,
                                      antialias=True)
        for it in (self.waypoints, self.path):
            it.setVisible(False)
        self.escape = gl.GLLinePlotItem(pos=np.zeros((2, 3)), color=ESCAPE_COLOR, width=4,
                                        mode="lines", antialias=True)
        self.escape.setVisible(False)
        self.cloud = gl.GLScatterPlotItem(pos=np.zeros((1, 3)), size=2.5, pxMode=True)
        self.cloud.setGLOptions("translucent")
        self.cloud.setVisible(False)
        self._cloud_done = False
        self.surfaces = {}            # name -> GLMeshItem (made when the mesh arrives)
        self._view = view
        # the robot's name: over the middle of its workspace, placed with the other robots'
        # names so that none overlaps (RobotView3D's _Labels)
        self.label_anchor = self.offset + np.array([0.0, 0.0, 0.21])
        bv, _ = _box_mesh((0.09, 0.07, 0.07))
        self._box_corners = bv
        self._box_edge_index = np.array([(a, b) for a in range(8) for b in range(a + 1, 8)
                                         if np.count_nonzero(bv[a] != bv[b]) == 1])
        for it in [self.axes, self.lines, self.box_edges, self.joints, *self.sliders, self.platform, self.guide,
                   self.handle, self.escape, self.waypoints, self.path, self.cloud]:
            view.addItem(it)
            self.items.append(it)

    def remove(self, view):
        for it in self.items:
            view.removeItem(it)
        self.items = []
        self.surfaces = {}

    def set_surface(self, name, vertices, triangles, visible=True):
        """Show a surface mesh (robot frame vertices (V, 3), triangles (T, 3)) at the robot's
        offset: the workspace in the robot colour, the singularity surface in red."""
        m = self.surfaces.get(name)
        if m is None:
            if name == "singularity":
                color = SINGULAR_SURFACE_COLOR
            else:
                color = tuple(0.3 + 0.7 * self.color[:3]) + (WORKSPACE_SURFACE_ALPHA,)
            m = self.gl.GLMeshItem(vertexes=np.zeros((3, 3)), faces=np.array([[0, 1, 2]]),
                                   smooth=True, drawEdges=False, shader=_two_sided_shader(),
                                   color=color,
                                   glOptions="translucent")
            m.setDepthValue(2 if name == "workspace" else 3)   # after the opaque robot
            self._view.addItem(m)
            self.items.append(m)
            self.surfaces[name] = m
        vertices, triangles = _clean_mesh(vertices, triangles)
        if len(triangles):
            m.setMeshData(meshdata=_mesh_data(self.gl, vertices + self.offset, triangles))
        m.setVisible(bool(visible and len(triangles)))

    def set_waypoints(self, W, on=True):
        """Show the trajectory's waypoints (K, 3) and the polyline through them."""
        W = np.asarray(W, float).reshape(-1, 3)
        show = bool(on) and len(W) > 0
        if show:
            self.waypoints.setData(pos=W + self.offset)
            if len(W) > 1:
                self.path.setData(pos=W + self.offset)
        self.waypoints.setVisible(show)
        self.path.setVisible(show and len(W) > 1)

    def set_surface_visible(self, name, on):
        m = self.surfaces.get(name)
        if m is not None:
            m.setVisible(bool(on))

    def set_cloud_visible(self, on: bool):
        if on and not self._cloud_done:
            P, c = workspace_cloud(self.robot)
            # the same colour scale as the maps (viridis over 1/kappa in [0, 1])
            import pyqtgraph as pg
            cols = pg.colormap.get("viridis").map(np.clip(c, 0, 1), mode="float") if len(c) \
                else np.zeros((0, 4))
            cols = np.array(cols, dtype=float)
            cols[:, 3] = 0.25
            self.cloud.setData(pos=P + self.offset, color=cols)
            self._cloud_done = True
        self.cloud.setVisible(on)

    def update(self, theta, status, drag_mode, clamped=False):
        d = robot_drawing(self.robot, theta)
        off = self.offset
        seg = d.segments + off
        cols = np.repeat(self.color[None], len(seg), 0)
        margin = status.stroke_margin
        for i in range(3):
            if status.level >= WARN and margin[i] < 0.05:
                cols[d.segment_leg == i] = WARN_COLOR
        pc = color_for_inv_cond(status.inv_cond)
        cols[d.segment_leg == -1] = (0.25, 0.25, 0.25, self.color[3])
        self.lines.setData(pos=seg.reshape(-1, 3), color=np.repeat(cols, 2, 0))
        self.joints.setData(pos=d.joints + off)
        edges = []
        for R, B in d.sliders:
            c = self._box_corners @ R.T + B + off
            edges.append(c[self._box_edge_index])
        self.box_edges.setData(pos=np.concatenate(edges).reshape(-1, 3))
        for m, (R, B) in zip(self.sliders, d.sliders):
            T = np.eye(4)
            T[:3, :3] = R
            T[:3, 3] = B + off
            m.setTransform(QtGui.QMatrix4x4(*T.ravel()))
        self.platform.setMeshData(vertexes=d.platform + off, faces=np.array([[0, 1, 2]]),
                                  color=pc)
        P = status.P + off
        hc = LIMIT_COLOR if (clamped or status.level >= LIMIT) else (
            WARN_COLOR if status.level >= WARN else (1.0, 0.9, 0.0, 1.0))
        self.handle.setData(pos=P[None], color=hc)
        # near a singularity: the way out, an arrow along which 1/kappa grows fastest
        g = np.zeros(3)
        if status.reachable and status.level >= WARN and status.inv_cond < 0.2:
            g, _ = escape_direction(self.robot, status.P)
        tip = P + 0.07 * g
        side = np.cross(g, [0.0, 0.0, 1.0]) if abs(g[2]) < 0.9 else np.cross(g, [1.0, 0.0, 0.0])
        side = 0.015 * side / (np.linalg.norm(side) or 1.0)
        self.escape.setData(pos=np.array([P, tip, tip, tip - 0.02 * g + side,
                                          tip, tip - 0.02 * g - side]))
        self.escape.setVisible(bool(np.any(g)))
        kind, vec = DRAG_MODES[drag_mode]
        vec = np.asarray(vec)
        L = 0.12
        if kind == "axis":
            g = [P - L * vec, P + L * vec]
        else:
            a, b = [np.eye(3)[k] for k in range(3) if vec[k] == 0]
            g = [P - L * a, P + L * a, P - L * b, P + L * b]
        self.guide.setData(pos=np.array(g))


def _labels_item_class(gl):
    """The GL item that draws the robots' names where they do not overlap."""

    class Labels(gl.GLGraphicsItem.GLGraphicsItem):
        """Names at 3D anchors, placed in pixels by :func:`workbench.gui.state.place_labels`
        (each centred above its anchor unless another name is there; a moved name gets a thin
        line to its anchor), on a light box for legibility over the robots."""

        def __init__(self):
            super().__init__()
            self.setGLOptions("additive")
            self.anchors = np.zeros((0, 3))
            self.texts: list[str] = []
            self.colours: list[str] = []
            self.font = QtGui.QFont()
            self.font.setPointSize(11)
            self.font.setBold(True)
            #: the rectangles drawn last, (n, 4) pixels x0, y0, x1, y1
            self.rects = np.zeros((0, 4))

        def set_labels(self, anchors, texts, colours):
            self.anchors = np.asarray(anchors, float).reshape(-1, 3)
            self.texts, self.colours = list(texts), list(colours)
            self.update()

        def paint(self):
            if not self.texts:
                return
            self.setupGLState()
            view = self.view()
            rect = QtCore.QRectF(view.rect())
            ndc = QtGui.QMatrix4x4()
            ndc.viewport(rect.left(), rect.bottom(), rect.width(), -rect.height())
            project = ndc * self.mvpMatrix()
            px = np.array([[q.x(), q.y()] for q in
                           (project.map(QtGui.QVector3D(*a)).toPointF() for a in self.anchors)])
            fm = QtGui.QFontMetrics(self.font)
            pad = 3
            sizes = np.array([[fm.horizontalAdvance(t) + 2 * pad, fm.height() + 2]
                              for t in self.texts], float)
            self.rects = place_labels(px, sizes, (rect.left(), rect.top(), rect.right(),
                                                  rect.bottom()))
            painter = QtGui.QPainter(view)
            painter.setRenderHints(QtGui.QPainter.RenderHint.Antialiasing
                                   | QtGui.QPainter.RenderHint.TextAntialiasing)
            painter.setFont(self.font)
            for (x0, y0, x1, y1), (ax, ay), text, colour in zip(self.rects, px, self.texts,
                                                                 self.colours):
                c = QtGui.QColor(colour)
                box = QtCore.QRectF(x0, y0, x1 - x0, y1 - y0)
                if not (x0 <= ax <= x1 and y1 <= ay <= y1 + 8):       # moved: a leader line
                    painter.setPen(QtGui.QPen(c, 1.0))
                    tip = QtCore.QPointF(min(max(ax, x0), x1), y1 if ay > y1 else y0)
                    painter.drawLine(QtCore.QPointF(ax, ay), tip)
                painter.setPen(QtCore.Qt.PenStyle.NoPen)
                painter.setBrush(QtGui.QColor(255, 255, 255, 200))
                painter.drawRoundedRect(box, 3, 3)
                painter.setPen(c.darker(115))
                painter.drawText(box, QtCore.Qt.AlignmentFlag.AlignCenter, text)
            painter.end()

    return Labels


class _DragMixin:
    """Left-button drag of the platform handle, shared by the GL widget and the GL window."""

    def _init_drag(self, owner):
        self.owner = owner
        self._drag = None
        self.pick_radius = 18.0

    def matrices(self):
        w, h = max(1, self.width()), max(1, self.height())
        view = _qmat_to_np(self.viewMatrix())
        proj = _qmat_to_np(self.projectionMatrix((0, 0, w, h), (0, 0, w, h)))
        return view, proj, w, h

    def ray_at(self, x, y):
        view, proj, w, h = self.matrices()
        return screen_ray(view, proj, w, h, x, y)

    def handle_pixel(self, i=0):
        """Pixel (x, y) of robot ``i``'s platform handle."""
        view, proj, w, h = self.matrices()
        return project_point(view, proj, w, h, self.owner.handle_position(i))

    def mousePressEvent(self, ev):
        pos = ev.position()
        if ev.button() == QtCore.Qt.MouseButton.LeftButton and self.owner.manipulator is not None:
            # the platform handles and the waypoints: the nearest one within the pick radius
            near = []
            for i in range(len(self.owner.manipulator.robots)):
                px = self.handle_pixel(i)
                near.append((np.hypot(px[0] - pos.x(), px[1] - pos.y()), "handle", (i,)))
            wp = self.waypoint_at(pos.x(), pos.y())
            if wp is not None:
                px = self.waypoint_pixel(*wp)
                near.append((np.hypot(px[0] - pos.x(), px[1] - pos.y()), "waypoint", wp))
            d, what, where = min(near, key=lambda n: n[0], default=(np.inf, None, ()))
            if d <= self.pick_radius:
                (self.start_drag if what == "handle" else self.start_waypoint_drag)(
                    pos.x(), pos.y(), *where)
                ev.accept()
                return
            hit = self.slider_at(pos.x(), pos.y())
            if hit is not None:
                self.start_slider_drag(pos.x(), pos.y(), *hit)
                ev.accept()
                return
            body = self.body_at(pos.x(), pos.y())
            if body is not None:
                self.start_body_drag(pos.x(), pos.y(), *body)
                ev.accept()
                return
        super().mousePressEvent(ev)

    def waypoint_pixel(self, i, k):
        """Pixel (x, y) of waypoint ``k`` drawn with robot ``i``."""
        view, proj, w, h = self.matrices()
        return project_point(view, proj, w, h, self.owner.waypoints[k] + self.owner.offsets[i])

    def waypoint_at(self, x, y):
        """(robot, waypoint) under the pixel (within the pick radius), or None."""
        if not self.owner.show_waypoints or not len(self.owner.waypoints):
            return None
        best, where = self.pick_radius, None
        for i in range(len(self.owner.offsets)):
            for k in range(len(self.owner.waypoints)):
                px = self.waypoint_pixel(i, k)
                d = np.hypot(px[0] - x, px[1] - y)
                if d <= best:
                    best, where = d, (i, k)
        return where

    def start_waypoint_drag(self, x, y, i, k):
        """Start dragging waypoint ``k`` on the drag plane or axis."""
        off = self.owner.offsets[i]
        o, d = self.ray_at(x, y)
        self._drag = (Drag(self.owner.drag_mode, self.owner.waypoints[k] + off, (o, d)),
                      off, k)

    def body_at(self, x, y):
        """(robot, segment, fraction) of the body segment under the pixel (within the pick
        radius), or None."""
        m = self.owner.manipulator
        view, proj, w, h = self.matrices()
        best, where = self.pick_radius, None
        for i, r in enumerate(m.robots):
            segs = robot_drawing(r, m.theta(i)).segments + self.owner.offsets[i]
            px = np.array([[project_point(view, proj, w, h, X)[:2] for X in seg] for seg in segs])
            k, t, d = nearest_segment(px, x, y)
            if d <= best:
                best, where = d, (i, k, t)
        return where

    def start_body_drag(self, x, y, i, k, t):
        """Start dragging point ``t`` of segment ``k`` of robot ``i``; the platform follows."""
        m = self.owner.manipulator
        if m.independent:
            m.set_active(i)
        a, b = robot_drawing(m.robots[i], m.theta(i)).segments[k]
        o, d = self.ray_at(x, y)
        off = self.owner.offsets[i]
        self._drag = (BodyDrag(i, k, t, a + t * (b - a), (o - off, d)), off)

    def slider_pixel(self, i, leg):
        """Pixel (x, y) of the slider of actuator ``leg`` of robot ``i``."""
        view, proj, w, h = self.matrices()
        return project_point(view, proj, w, h, self.owner.slider_position(i, leg))

    def slider_at(self, x, y):
        """(robot, actuator) of the slider under the pixel (within 2 pick radii), or None."""
        m = self.owner.manipulator
        best, where = 2.0 * self.pick_radius, None
        for i, r in enumerate(m.robots):
            for k in range(len(r.legs)):
                px = self.slider_pixel(i, k)
                d = np.hypot(px[0] - x, px[1] - y)
                if d < best:
                    best, where = d, (i, k)
        return where

    def start_slider_drag(self, x, y, i, k):
        """Start dragging the slider of actuator ``k`` of robot ``i`` along its axis."""
        m = self.owner.manipulator
        leg = m.robots[i].legs[k]
        o, d = self.ray_at(x, y)
        if leg.actuator_kind == "prismatic":
            self._drag = (ActuatorDrag(i, k, m.status[i].q[k], self.owner.slider_position(i, k),
                                       leg.e, (o, d)), None)
        else:                         # a rotary actuator: its arm end turns about its axis
            c, u = leg.actuator_axis()
            self._drag = (ActuatorDrag(i, k, m.status[i].q[k], self.owner.slider_position(i, k),
                                       u, (o, d), centre=c + self.owner.offsets[i]), None)

    def start_drag(self, x, y, i=0):
        off = self.owner.offsets[i]
        o, d = self.ray_at(x, y)
        m = self.owner.manipulator
        if m.independent:
            m.set_active(i)                 # the handle picked is the robot that moves
        self._drag = (Drag(self.owner.drag_mode, m.pose(i) + off, (o, d)), off)

    def drag_to(self, x, y):
        """Move the platform for the mouse at (x, y); returns the MoveResult or None."""
        if self._drag is None:
            return None
        drag, off, *wp = self._drag
        if wp:                                   # a waypoint: it moves where every robot goes
            tgt = drag.target(*self.ray_at(x, y))
            if tgt is None:
                return None
            P = tgt - off
            m = self.owner.manipulator
            if m is not None and m.robots and not all(
                    feasible(r, P[None], m.min_inv_cond)[0] for r in m.robots):
                return None                      # not a pose every robot accepts: stay
            self.owner.move_waypoint(wp[0], P)
            return P
        if isinstance(drag, ActuatorDrag):
            q = drag.target_q(*self.ray_at(x, y))
            if q is None:
                return None
            return self.owner.manipulator.set_actuator(drag.robot, drag.actuator, q)
        if isinstance(drag, BodyDrag):
            o, d = self.ray_at(x, y)
            return self.owner.manipulator.drag_body(drag, o - off, d)
        tgt = drag.target(*self.ray_at(x, y))
        if tgt is None:
            return None
        return self.owner.manipulator.move_to(tgt - off)

    def end_drag(self):
        self._drag = None

    def mouseMoveEvent(self, ev):
        if self._drag is not None:
            pos = ev.position()
            self.drag_to(pos.x(), pos.y())
            ev.accept()
            return
        super().mouseMoveEvent(ev)

    def mouseReleaseEvent(self, ev):
        if self._drag is not None:
            self.end_drag()
            ev.accept()
            return
        super().mouseReleaseEvent(ev)

    def keyPressEvent(self, ev):
        if self.owner.key_jog(ev.key()):
            ev.accept()
            return
        super().keyPressEvent(ev)


def _make_gl_view_class(window: bool):
    """The GL view class: a QOpenGLWindow (embedded with createWindowContainer: its frames are
    not composited with the rest of the main window, several times faster on software GL) or
    a QOpenGLWidget (``window=False``)."""
    import pyqtgraph.opengl as gl
    from pyqtgraph.opengl.GLViewWidget import GLViewMixin

    if not window:
        class DragGLView(_DragMixin, gl.GLViewWidget):
            def __init__(self, owner):
                super().__init__()
                self._init_drag(owner)
        return DragGLView

    from PySide6.QtOpenGL import QOpenGLWindow

    class DragGLWindow(_DragMixin, GLViewMixin, QOpenGLWindow):
        def __init__(self, owner):
            super().__init__()
            self._init_drag(owner)

        def devicePixelRatioF(self):
            return float(self.devicePixelRatio())

        def repaint(self):
            self.update()

        def rect(self):          # GLTextItem asks its view for its rectangle
            return QtCore.QRect(0, 0, self.width(), self.height())

    return DragGLWindow


class RobotView3D(QtWidgets.QWidget, ManipulatorView):
    """3D view of the manipulator's robots, or a label saying why 3D is off.

    Attributes
    ----------
    gl_view : GLViewWidget subclass or None
    reason : str or None
        Why the 3D view is off.

    Signals
    -------
    surface_message(str)
        Progress and completion of the surface computations (worker thread).
    waypoint_moved(int, object)
        A trajectory waypoint dragged in the view: its index and new position (3,), m.
    """

    surface_message = QtCore.Signal(str)
    waypoint_moved = QtCore.Signal(int, object)

    def __init__(self, parent=None):
        super().__init__(parent)
        self.manipulator = None
        self.drag_mode = "XY plane"
        self.layout_mode = "side by side"
        self.show_cloud = False
        self.show_waypoints = True
        self.waypoints = np.zeros((0, 3))
        self.show_surface = {name: False for name in SURFACES}
        self._surface_cache = {}      # id(robot) -> (robot, {name: (V, T)})
        self._surface_workers = []    # (worker, robot, names)
        self.offsets = [np.zeros(3)]
        self._items: list[_RobotItems] = []
        lay = QtWidgets.QVBoxLayout(self)
        lay.setContentsMargins(0, 0, 0, 0)
        self.reason = gl_unavailable_reason()
        self.gl_view = None
        self.gl_container = None
        self.jog_step = 0.005
        if self.reason is None:
            try:
                import pyqtgraph.opengl as gl
                self._gl = gl
                as_window = not os.environ.get("WORKBENCH_GL_WIDGET")
                self.gl_view = _make_gl_view_class(as_window)(self)
                self.gl_view.setBackgroundColor((250, 250, 252))
                self.gl_view.setCameraPosition(distance=1.9, elevation=22, azimuth=-35)
                # aliased: llvmpipe's smooth lines made the faint 1 px floor a tenth of a
                # drag frame (1-2 ms of 14), and look the same at this weight
                grid = gl.GLGridItem(antialias=False)
                grid.setSize(2.4, 2.4)
                grid.setSpacing(0.1, 0.1)
                grid.setColor((180, 180, 190, 120))
                grid.translate(0, 0, -0.25)
                self.gl_view.addItem(grid)
                self._floor = grid
                self._add_frame(gl)
                self._labels = _labels_item_class(gl)()
                self._labels.setDepthValue(20)        # drawn last, over everything
                self.gl_view.addItem(self._labels)
                if as_window:
                    self.gl_container = QtWidgets.QWidget.createWindowContainer(self.gl_view, self)
                    self.gl_container.setMinimumSize(200, 150)
                    self.gl_container.setFocusPolicy(QtCore.Qt.FocusPolicy.StrongFocus)
                    lay.addWidget(self.gl_container)
                else:
                    self.gl_container = self.gl_view
                    lay.addWidget(self.gl_view)
                _LIVE_VIEWS.add(self)
            except Exception as exc:  # pragma: no cover - GL failures are machine specific
                self.reason = f"3D view off: {exc}"
                self.gl_view = None
        if self.gl_view is None:
            self.label = QtWidgets.QLabel(self.reason)
            self.label.setWordWrap(True)
            self.label.setAlignment(QtCore.Qt.AlignmentFlag.AlignCenter)
            self.label.setStyleSheet("color: #555; background: #eee; padding: 20px;")
            lay.addWidget(self.label)

    def _add_frame(self, gl):
        """The base frame's x, y, z axes (red, green, blue): one line item, not three (each
        item is a draw with its own state set-up)."""
        L = 0.08
        pos = np.zeros((6, 3))
        pos[[1, 3, 5], [0, 1, 2]] = L
        colours = np.repeat([(0.9, 0.1, 0.1, 1), (0.1, 0.7, 0.1, 1), (0.1, 0.2, 0.9, 1)], 2, 0)
        self.gl_view.addItem(gl.GLLinePlotItem(pos=pos, color=colours, width=3, mode="lines",
                                               antialias=True))

    def release_gl(self) -> None:
        """Remove every GL item with the context current, so their buffers are freed now."""
        self.stop_surface_workers()
        glv = self.gl_view
        if glv is None:
            return
        try:
            glv.makeCurrent()
        except RuntimeError:          # the C++ object is already gone
            return
        self._items = []
        for item in list(glv.items):
            glv.removeItem(item)
        gc.collect()
        glv.doneCurrent()
        _LIVE_VIEWS.discard(self)
        # delete the GL host now, in C++ order (the container owns its QOpenGLWindow): left to
        # the garbage collector, the window can go first and the container then crashes when
        # the QApplication is destroyed
        import shiboken6
        box = self.gl_container
        self.gl_view = None
        self.gl_container = None
        if box is not None and shiboken6.isValid(box):
            shiboken6.delete(box)

    def key_jog(self, key) -> bool:
        """Arrows jog x / y, PageUp / PageDown jog z by :attr:`jog_step`; True when handled."""
        K = QtCore.Qt.Key
        table = {K.Key_Left: (0, -1), K.Key_Right: (0, 1), K.Key_Down: (1, -1), K.Key_Up: (1, 1),
                 K.Key_PageDown: (2, -1), K.Key_PageUp: (2, 1)}
        if self.manipulator is None or key not in table:
            return False
        axis, sign = table[key]
        self.manipulator.jog(axis, sign * self.jog_step)
        return True

    @property
    def available(self) -> bool:
        return self.gl_view is not None

    # model binding
    def _attached(self, m):
        self.rebuild()

    def _on_changed(self, m):
        if [it.robot for it in self._items] != list(m.robots):
            self.rebuild()
        else:
            self.refresh()

    def handle_position(self, i=0) -> np.ndarray:
        return self.manipulator.pose(i) + self.offsets[i]

    def slider_position(self, i, k) -> np.ndarray:
        """Drawn position of the slider of actuator ``k`` of robot ``i`` (offset included): a
        rotary actuator's arm end (:meth:`workbench.robots.legs.Leg.actuator_handle`)."""
        r = self.manipulator.robots[i]
        leg = r.legs[k]
        if leg.actuator_kind == "prismatic":
            q = self.manipulator.status[i].q[k]
            return leg.slider_position(np.array([q]))[0] + self.offsets[i]
        th = self.manipulator.theta(i)[r.leg_slices[k]]
        return leg.actuator_handle(np.asarray(th, float)[None])[0] + self.offsets[i]

    def set_layout_mode(self, mode: str):
        """``"side by side"`` or ``"overlay"``."""
        self.layout_mode = mode
        self.rebuild()

    def set_drag_mode(self, mode: str):
        self.drag_mode = mode
        self.refresh()

    def set_cloud_visible(self, on: bool):
        self.show_cloud = bool(on)
        for it in self._items:
            it.set_cloud_visible(self.show_cloud)
        self._redraw()

    # --- surfaces (workspace mesh, singularity surface) ---------------------------------------
    def set_waypoints(self, W):
        """The trajectory's waypoints (K, 3), m, drawn with every robot and draggable."""
        self.waypoints = np.asarray(W, float).reshape(-1, 3).copy()
        for it in self._items:
            it.set_waypoints(self.waypoints, self.show_waypoints)
        self._redraw()

    def set_waypoints_visible(self, on: bool):
        self.show_waypoints = bool(on)
        self.set_waypoints(self.waypoints)

    def move_waypoint(self, k: int, P):
        """Move waypoint ``k`` to ``P`` (3,) and say so (:attr:`waypoint_moved`)."""
        self.waypoints[k] = np.asarray(P, float)
        self.set_waypoints(self.waypoints)
        self.waypoint_moved.emit(int(k), self.waypoints[k].copy())

    def set_surface_visible(self, name: str, on: bool):
        """Show or hide a surface of every robot: ``"workspace"`` (the workspace boundary mesh)
        or ``"singularity"`` (det A = 0). Missing meshes are computed in a worker thread
        (:meth:`surfaces_pending` says whether some are still on their way)."""
        if name not in SURFACES:
            raise ValueError(f"unknown surface {name!r}; one of {SURFACES}")
        self.show_surface[name] = bool(on)
        for it in self._items:
            self._apply_surface(it, name)
        if on:
            self._request_surfaces()
        self._redraw()

    def set_mesh_visible(self, on: bool):
        self.set_surface_visible("workspace", on)

    def set_singularity_visible(self, on: bool):
        self.set_surface_visible("singularity", on)

    def surfaces_pending(self) -> bool:
        """Whether a surface computation is still running."""
        return bool(self._surface_workers)     # a worker leaves the list in its end slot

    def surface_mesh(self, robot, name):
        """The computed (vertices, triangles) of a robot's surface (robot frame), or None."""
        entry = self._surface_cache.get(id(robot))
        if entry is None or entry[0] is not robot:
            return None
        return entry[1].get(name)

    def _apply_surface(self, it, name):
        on = self.show_surface[name]
        mesh = self.surface_mesh(it.robot, name)
        if mesh is not None and (on or name in it.surfaces):
            it.set_surface(name, *mesh, visible=on)
        else:
            it.set_surface_visible(name, False)

    def _request_surfaces(self):
        if self.gl_view is None or self.manipulator is None:
            return
        from workbench.gui.surfaces import surfaces
        from workbench.gui.worker import Worker
        for r in self.manipulator.robots:
            busy = {n for w, rr, names in self._surface_workers if rr is r for n in names}
            names = tuple(n for n in SURFACES if self.show_surface[n]
                          and self.surface_mesh(r, n) is None and n not in busy)
            if not names:
                continue
            for old in [t for t in _SURFACE_THREADS if t.isFinished()]:
                _SURFACE_THREADS.discard(old)
            w = Worker(surfaces, r, names)
            _SURFACE_THREADS.add(w)
            self._surface_workers.append((w, r, names))
            w.progressed.connect(self._surface_progress)
            w.succeeded.connect(self._surface_done)
            w.failed.connect(self._surface_failed)
            w.was_cancelled.connect(self._prune_workers)
            self.surface_message.emit(f"computing the {' and '.join(names)} surface of {r.name}...")
            w.start()

    def _surface_progress(self, f, msg):
        self.surface_message.emit(f"{msg} ({100 * f:.0f} %)")

    def _surface_failed(self, msg):
        w = self.sender()
        if w is not None:
            w.handled = True
        lines = msg.strip().splitlines() or ["?"]
        self.surface_message.emit(f"surface computation failed: {lines[-1]}")
        self._prune_workers()

    def _surface_done(self, out):
        for w, r, names in list(self._surface_workers):
            if w.result is out:
                w.handled = True
                entry = self._surface_cache.get(id(r))
                if entry is None or entry[0] is not r:
                    entry = (r, {})
                    self._surface_cache[id(r)] = entry
                entry[1].update(out)
                counts = ", ".join(f"{n} {len(out[n][1])} triangles" for n in names)
                self.surface_message.emit(f"{r.name}: {counts}")
        self._prune_workers()
        if self.gl_view is None:
            return
        for it in self._items:
            for name in SURFACES:
                self._apply_surface(it, name)
        self._redraw()

    def _prune_workers(self):
        live = []
        for w, r, names in self._surface_workers:
            if w.outcome is None or (w.outcome == "ok" and not getattr(w, "handled", False)):
                live.append((w, r, names))
        self._surface_workers = live
        # forget the meshes of robots that are no longer shown
        if self.manipulator is not None:
            keep = {id(r) for r in self.manipulator.robots}
            self._surface_cache = {k: v for k, v in self._surface_cache.items() if k in keep}

    def stop_surface_workers(self, timeout_ms: int = 10000):
        """Cancel the surface computations and wait for their threads."""
        for w, _, _ in self._surface_workers:
            w.cancel()
        for w, _, _ in self._surface_workers:
            w.wait(timeout_ms)
        self._surface_workers = []

    def rebuild(self):
        m = self.manipulator
        n = len(m.robots) if m is not None else 0
        if self.layout_mode == "overlay":
            self.offsets = [np.zeros(3) for _ in range(n)]
        else:
            self.offsets = side_by_side_offsets(n, float(np.linalg.norm(SIDE_OFFSET)))
        if self.gl_view is None:
            return
        for it in self._items:
            it.remove(self.gl_view)
        self._items = []
        for k, r in enumerate(m.robots if m is not None else []):
            alpha = 0.55 if (self.layout_mode == "overlay" and k > 0) else 1.0
            it = _RobotItems(self._gl, self.gl_view, r, robot_rgba(m.colour(k)),
                             self.offsets[k], alpha)
            it.set_cloud_visible(self.show_cloud)
            it.set_waypoints(self.waypoints, self.show_waypoints)
            for name in SURFACES:
                self._apply_surface(it, name)
            self._items.append(it)
        if any(self.show_surface.values()):
            self._request_surfaces()
        self._place_floor_and_names()
        self.reset_camera()
        self.refresh()

    def _place_floor_and_names(self):
        """The floor grid under every robot; the robots' names (stacked where they meet)."""
        O = np.array(self.offsets)
        lo, hi = O[:, :2].min(axis=0) - 1.2, O[:, :2].max(axis=0) + 1.2
        self._floor.resetTransform()
        self._floor.setSize(*(hi - lo))
        self._floor.translate(*(0.5 * (lo + hi)), -0.25)
        m = self.manipulator
        self._labels.set_labels([it.label_anchor for it in self._items],
                                [it.robot.name for it in self._items],
                                [m.colour(k) for k in range(len(self._items))])

    def label_rects(self) -> np.ndarray:
        """The robots' names as drawn in the last frame: (n, 4) pixels x0, y0, x1, y1."""
        return self._labels.rects if self.gl_view is not None else np.zeros((0, 4))

    def reset_camera(self):
        """Frame every robot: centre between them, distance from their spread."""
        if self.gl_view is None:
            return
        c = np.mean(self.offsets, axis=0) + np.array([0.12, 0.12, 0.08])
        O = np.array(self.offsets)
        spread = float(max(np.ptp(O[:, 1]), 1.3 * np.ptp(O[:, 0]))) if len(O) > 1 else 0.0
        self.gl_view.setCameraPosition(pos=QtGui.QVector3D(*c), distance=1.25 + 1.1 * spread,
                                       elevation=24, azimuth=-30)

    def refresh(self):
        """Redraw the robots at the manipulator's pose."""
        if self.gl_view is None or self.manipulator is None:
            return
        st = self.manipulator.status
        mv = self.manipulator.last_move
        clamped = bool(mv is not None and mv.clamped)
        for k, it in enumerate(self._items):
            it.update(st[k].theta, st[k], self.drag_mode, clamped)
        self._redraw()

    def _redraw(self):
        if self.gl_view is not None:
            self.gl_view.update()

    def grab_image(self) -> QtGui.QImage:
        """The rendered frame (grabFramebuffer) or the label's picture."""
        if self.gl_view is not None:
            return self.gl_view.grabFramebuffer()
        return self.grab().toImage()
