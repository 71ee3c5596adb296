"""2D tabs (pyqtgraph): conditioning maps with a slice control, trajectories with q(t), F(t)."""

from __future__ import annotations

import numpy as np
import pyqtgraph as pg
from PySide6 import QtCore, QtGui, QtWidgets

from workbench.analysis.maps import point_measures, slice_points
from workbench.gui.state import ManipulatorView
from workbench.gui.view3d import ROBOT_COLORS

pg.setConfigOptions(antialias=True, background="w", foreground="k")

AXES = "xyz"

#: map quantities: label -> (field of workbench.analysis.maps.point_measures, colour levels)
QUANTITIES = {
    "1/kappa": ("inverse_condition", (0.0, 1.0)),
    "psi_min": ("psi_min", (0.0, 2.0)),
    "psi_max": ("psi_max", (0.0, 3.0)),
    "det A": ("detA", (-1.0, 1.0)),
    "det B": ("detB", (-1.0, 1.0)),
}
QUANTITY_TIPS = {
    "1/kappa": "inverse condition number of J_h: 1 isotropic, 0 singular",
    "psi_min": "smallest velocity transmission factor (singular value of J_h)",
    "psi_max": "largest velocity transmission factor",
    "det A": "det A of A v = B qdot: 0 at a parallel (type 2) singularity",
    "det B": "det B: 0 at a serial (type 1) singularity",
}


def slice_fields(robot, axis: int, value: float, half: float, n: int):
    """Map fields on the slice ``P[axis] = value`` of the square ``[-half, half]^2``.

    The points and quantities of the analysis package's map pipeline
    (:func:`workbench.analysis.maps.slice_points`, :func:`workbench.analysis.maps.point_measures`).

    Returns
    -------
    u, v : ndarray, shape (n,)
        Coordinates along the two other axes (in increasing axis order).
    fields : dict of ndarray, shape (n, n)
        ``fields[k][i, j]`` at ``(u[i], v[j])``.
    """
    u = np.linspace(-half, half, n)
    v = np.linspace(-half, half, n)
    uv = tuple(k for k in range(3) if k != axis)
    f = point_measures(robot, slice_points(axis, value, uv, u, v))
    out = {k: np.asarray(x, float).reshape(n, n) for k, x in f.items()
           if np.ndim(x) == 1}
    return u, v, out


def _finite_rect(im, u, v, du, dv):
    """The rectangle (mm) around the finite pixels of a map ``im[i, j]`` at ``(u[i], v[j])``
    (the reachable part of the slice), or None when none is finite: the map's axes are fitted
    to the workspace, not to the search box."""
    ok = np.isfinite(np.asarray(im, dtype=float))
    if not ok.any():
        return None
    i = np.flatnonzero(ok.any(axis=1))
    j = np.flatnonzero(ok.any(axis=0))
    u0, u1 = u[i[0]] - du / 2, u[i[-1]] + du / 2
    v0, v1 = v[j[0]] - dv / 2, v[j[-1]] + dv / 2
    return QtCore.QRectF(u0 * 1e3, v0 * 1e3, (u1 - u0) * 1e3, (v1 - v0) * 1e3)


class MapsTab(QtWidgets.QWidget, ManipulatorView):
    """Heat maps of 1/kappa(J_h) on a slice ``P[axis] = value``, one per robot, same scale.

    Clicking a map moves the platform there (through the manipulator, so it is clamped).
    When a study result holds a map for the slice, it can be shown instead of the live map.
    """

    def __init__(self, parent=None):
        super().__init__(parent)
        self.manipulator = None
        self.half = 0.2
        self.n = 81
        lay = QtWidgets.QVBoxLayout(self)
        bar = QtWidgets.QHBoxLayout()
        bar.addWidget(QtWidgets.QLabel("slice normal"))
        self.axis = QtWidgets.QComboBox()
        self.axis.addItems(["z", "y", "x"])
        bar.addWidget(self.axis)
        bar.addWidget(QtWidgets.QLabel("at (mm)"))
        self.slider = QtWidgets.QSlider(QtCore.Qt.Orientation.Horizontal)
        self.slider.setRange(-200, 200)
        self.slider.setValue(0)
        bar.addWidget(self.slider, 1)
        self.value_label = QtWidgets.QLabel("0")
        self.value_label.setMinimumWidth(40)
        bar.addWidget(self.value_label)
        bar.addWidget(QtWidgets.QLabel("show"))
        self.quantity = QtWidgets.QComboBox()
        self.quantity.addItems(list(QUANTITIES))
        for i, k in enumerate(QUANTITIES):
            self.quantity.setItemData(i, QUANTITY_TIPS[k], QtCore.Qt.ItemDataRole.ToolTipRole)
        bar.addWidget(self.quantity)
        self.follow = QtWidgets.QCheckBox("follow platform")
        bar.addWidget(self.follow)
        bar.addWidget(QtWidgets.QLabel("slice"))
        self.source = QtWidgets.QComboBox()
        self.source.addItem("live", None)
        self.source.setToolTip("live: computed for the slider's slice; saved: a map slice of the "
                               "loaded study results")
        bar.addWidget(self.source)
        lay.addLayout(bar)
        self.saved = []               # per result robot: (name, MapsResult)
        self.glw = pg.GraphicsLayoutWidget()
        self.glw.scene().sigMouseClicked.connect(self._scene_clicked)
        lay.addWidget(self.glw, 1)
        self.info = QtWidgets.QLabel(self._caption("1/kappa"))
        self.info.setStyleSheet("color:#555;")
        self.info.setWordWrap(True)
        lay.addWidget(self.info)
        self.plots, self.images, self.markers, self.curves = [], [], [], []
        self.cmap = pg.colormap.get("viridis")
        self.colorbar = None
        self.axis.currentTextChanged.connect(self._axis_changed)
        self.quantity.currentTextChanged.connect(self.recompute)
        self.source.currentIndexChanged.connect(self._source_changed)
        self.slider.valueChanged.connect(self._slider)
        self._timer = QtCore.QTimer(self, singleShot=True, interval=60)
        self._timer.timeout.connect(self.recompute)

    def _attached(self, m):
        self._robots = None          # rebuild the plots for the new manipulator's robots
        self._on_changed(m)

    @property
    def axis_index(self) -> int:
        return AXES.index(self.axis.currentText())

    def _slider(self, v):
        self.value_label.setText(str(v))
        self._go_live()
        self._timer.start()

    def _axis_changed(self, _text):
        self._go_live()
        self.recompute()

    def _go_live(self):
        """Back to the live map (the user moved the slice away from a saved one)."""
        if self.source.currentIndex() > 0:
            self.source.blockSignals(True)
            self.source.setCurrentIndex(0)
            self.source.blockSignals(False)

    # --- saved maps of a study run -----------------------------------------------------------
    def set_saved_maps(self, saved):
        """Offer the map slices of loaded study results in the slice control.

        Parameters
        ----------
        saved : list of (str, MapsResult)
            Robot name and its saved maps, in the order of the results' robots (matched to
            the shown robots by position, or by name when the counts differ).
        """
        self.saved = [(n, mr) for n, mr in saved if mr is not None]
        self.source.blockSignals(True)
        self.source.clear()
        self.source.addItem("live", None)
        seen = []
        for _, mr in self.saved:
            for sm in mr.slices:
                key = (sm.axis, round(float(sm.value), 9))
                if key not in seen:
                    seen.append(key)
        for axis, value in seen:
            self.source.addItem(f"saved: {axis} = {value * 1e3:g} mm", (axis, value))
        self.source.setCurrentIndex(0)
        self.source.blockSignals(False)
        self.recompute()

    def saved_labels(self) -> list[str]:
        return [self.source.itemText(i) for i in range(1, self.source.count())]

    def select_saved(self, label: str) -> bool:
        """Show the saved slice with this label (as choosing it in the control does)."""
        i = self.source.findText(label)
        if i < 0:
            return False
        self.source.setCurrentIndex(i)
        return True

    def _source_changed(self, i):
        spec = self.source.itemData(i)
        if spec is not None:
            axis, value = spec
            for w, setter in ((self.axis, lambda: self.axis.setCurrentText(axis)),
                              (self.slider, lambda: self.slider.setValue(int(round(value * 1e3))))):
                w.blockSignals(True)
                setter()
                w.blockSignals(False)
            self.value_label.setText(str(self.slider.value()))
        self.recompute()

    def _saved_for(self, k, robot, spec):
        """The saved SliceMap of shown robot ``k`` for (axis, value), or None."""
        if not self.saved:
            return None
        mr = None
        if len(self.saved) == len(self._robots):
            mr = self.saved[k][1]
        else:
            named = [m for n, m in self.saved if n == robot.name]
            mr = named[0] if len(named) == 1 else None
        if mr is None:
            return None
        for sm in mr.slices:
            if sm.axis == spec[0] and abs(float(sm.value) - spec[1]) < 1e-9:
                return sm
        return None

    @staticmethod
    def _saved_fields(sm):
        """u, v, fields of a saved slice with u, v along the in-plane axes in increasing order
        (the live maps' orientation: a y slice is saved as (z, x))."""
        u, v, fields = np.asarray(sm.u), np.asarray(sm.v), dict(sm.fields)
        if sm.uv[0] > sm.uv[1]:
            u, v = v, u
            fields = {k: np.swapaxes(a, 0, 1) for k, a in fields.items()}
        return u, v, fields

    def _on_changed(self, m):
        if getattr(self, "_robots", None) != list(m.robots):
            self._robots = list(m.robots)
            self._build_plots()
            self.recompute()
        elif self.follow.isChecked():
            v = int(round(m.P[self.axis_index] * 1e3))
            if v != self.slider.value():
                self._go_live()
                self.slider.blockSignals(True)
                self.slider.setValue(v)
                self.value_label.setText(str(v))
                self.slider.blockSignals(False)
                self.recompute()
        self._update_markers()

    def _build_plots(self):
        self.glw.clear()
        self.plots, self.images, self.markers, self.curves = [], [], [], []
        for k, r in enumerate(self._robots):
            p = self.glw.addPlot(row=0, col=k, title=r.name)
            p.setAspectLocked(True)
            img = pg.ImageItem()
            img.setColorMap(self.cmap)
            p.addItem(img)
            mk = pg.ScatterPlotItem(size=12, symbol="+", pen=pg.mkPen("r", width=2), brush=None)
            p.addItem(mk)
            cs = [pg.IsocurveItem(level=0.0, pen=pg.mkPen((220, 30, 30), width=2)),
                  pg.IsocurveItem(level=0.0, pen=pg.mkPen((200, 0, 200), width=2))]
            for c in cs:
                p.addItem(c)
            self.curves.append(cs)
            self.plots.append(p)
            self.images.append(img)
            self.markers.append(mk)
        if self.images:
            self.colorbar = pg.ColorBarItem(values=(0, 1), colorMap=self.cmap, interactive=False)
            self.colorbar.setImageItem(self.images, insert_in=self.plots[-1])

    @staticmethod
    def _caption(quantity: str) -> str:
        """What the maps show: the chosen quantity, the mask and the curves."""
        return (f"{QUANTITY_TIPS[quantity]}; white = outside the workspace; red curve det A = 0, "
                "magenta det B = 0 (beyond the limits too). Click a map to move the platform there.")

    def recompute(self):
        """Compute and show the maps of the current slice (same colour scale for every robot),
        with the singularity curves det A = 0 (red) and det B = 0 (magenta) drawn over them."""
        if not self._robots:
            return
        ax = self.axis_index
        others = [AXES[k] for k in range(3) if k != ax]
        val = self.slider.value() * 1e-3
        key, levels = QUANTITIES[self.quantity.currentText()]
        self.info.setText(self._caption(self.quantity.currentText()))
        spec = self.source.itemData(self.source.currentIndex())
        self._last = []
        for k, (p, img, r, curves) in enumerate(zip(self.plots, self.images, self._robots,
                                                    self.curves)):
            if spec is None:
                u, v, fields = slice_fields(r, ax, val, self.half, self.n)
                p.setTitle(r.name)
            else:
                sm = self._saved_for(k, r, spec)
                if sm is None:
                    img.clear()
                    for c in curves:
                        c.setData(None)
                    p.setTitle(f"{r.name}: no saved map {self.source.currentText()[7:]}")
                    self._last.append(None)
                    continue
                u, v, fields = self._saved_fields(sm)
                p.setTitle(f"{r.name} ({self.source.currentText()})")
            im = fields.get(key, fields["inverse_condition"])
            if key in ("detA", "detB") and "reachable" in fields:
                im = np.where(fields["reachable"] > 0, im, np.nan)
            self._last.append((u, v, fields.get("inverse_condition", im)))
            img.setImage(im, levels=levels, autoLevels=False)
            du = (u[-1] - u[0]) / (len(u) - 1)
            dv = (v[-1] - v[0]) / (len(v) - 1)
            rect = QtCore.QRectF((u[0] - du / 2) * 1e3, (v[0] - dv / 2) * 1e3,
                                 (u[-1] - u[0] + du) * 1e3, (v[-1] - v[0] + dv) * 1e3)
            img.setRect(rect)
            p.vb.setRange(_finite_rect(im, u, v, du, dv) or rect, padding=0.04)
            for c, name in zip(curves, ("detA", "detB")):
                d = fields.get(name)
                if d is None or not np.any(np.isfinite(d)):
                    c.setData(None)
                    continue
                c.setData(np.nan_to_num(d, nan=1.0))
                c.setLevel(0.0)
                tr = QtGui.QTransform()
                tr.translate(u[0] * 1e3, v[0] * 1e3)
                tr.scale(du * 1e3, dv * 1e3)
                c.setTransform(tr)
            p.setLabel("bottom", f"{others[0]} (mm)")
            p.setLabel("left", f"{others[1]} (mm)")
        if self.colorbar is not None:
            self.colorbar.setLevels(levels)
            self.colorbar.axis.setLabel(self.quantity.currentText())
        self._update_markers()

    def map_to_pose(self, u_mm: float, v_mm: float) -> np.ndarray:
        """Platform position of a map point (mm in the slice plane)."""
        ax = self.axis_index
        others = [k for k in range(3) if k != ax]
        P = np.zeros(3)
        spec = self.source.itemData(self.source.currentIndex())
        P[ax] = spec[1] if spec is not None else self.slider.value() * 1e-3
        P[others[0]] = u_mm * 1e-3
        P[others[1]] = v_mm * 1e-3
        return P

    def click_at(self, u_mm: float, v_mm: float):
        """Move the platform to a map point (as a click does); returns the MoveResult."""
        if self.manipulator is None:
            return None
        return self.manipulator.move_to(self.map_to_pose(u_mm, v_mm))

    def _scene_clicked(self, ev):
        if ev.button() != QtCore.Qt.MouseButton.LeftButton:
            return
        sp = ev.scenePos()
        for p in self.plots:
            if p.vb.sceneBoundingRect().contains(sp):
                pos = p.vb.mapSceneToView(sp)
                ev.accept()
                self.click_at(pos.x(), pos.y())
                return

    def _update_markers(self):
        if self.manipulator is None:
            return
        ax = self.axis_index
        others = [k for k in range(3) if k != ax]
        P = self.manipulator.P * 1e3
        for mk in self.markers:
            mk.setData([P[others[0]]], [P[others[1]]])


_EXACT = QtCore.Qt.ItemDataRole.UserRole + 7


def _set_cell(item, metres: float) -> None:
    """Show a coordinate (m) in mm with 0.01 mm, keeping the value itself."""
    text = f"{metres * 1e3:.2f}"
    item.setData(_EXACT, (text, float(metres)))
    item.setText(text)


def _cell_value(item) -> float:
    """A coordinate cell's value (m): the value kept while the cell shows it, else the text."""
    kept = item.data(_EXACT)
    if kept is not None and kept[0] == item.text():
        return kept[1]
    return float(item.text()) * 1e-3


class TrajectoryTab(QtWidgets.QWidget):
    """Waypoints, law and duration; q(t) and F(t) of every robot; animation with a time slider."""

    log = QtCore.Signal(str, str)

    def __init__(self, parent=None):
        super().__init__(parent)
        self.manipulator = None
        self.results = []          # list of (robot, TrajectoryResult, DynamicsResult | None)
        split = QtWidgets.QHBoxLayout(self)
        left = QtWidgets.QVBoxLayout()
        split.addLayout(left, 0)
        self.table = QtWidgets.QTableWidget(0, 4)
        self.table.setHorizontalHeaderLabels(["x (mm)", "y (mm)", "z (mm)", "t (s)"])
        self.table.horizontalHeaderItem(3).setToolTip(
            "time at the waypoint (law 'waypoints'); leave the column empty for timing by "
            "segment length")
        self.table.itemChanged.connect(self._table_edited)
        self.table.setMinimumWidth(240)
        self.table.horizontalHeader().setSectionResizeMode(QtWidgets.QHeaderView.ResizeMode.Stretch)
        left.addWidget(self.table, 1)
        row = QtWidgets.QHBoxLayout()
        self.add_pose = QtWidgets.QPushButton("Add current pose")
        self.add_pose.clicked.connect(self.add_current_pose)
        self.remove = QtWidgets.QPushButton("Remove")
        self.remove.clicked.connect(self._remove)
        self.up = QtWidgets.QPushButton("Up")
        self.up.setToolTip("move the selected waypoint earlier in the path")
        self.up.clicked.connect(lambda: self.move_selected(-1))
        self.down = QtWidgets.QPushButton("Down")
        self.down.setToolTip("move the selected waypoint later in the path")
        self.down.clicked.connect(lambda: self.move_selected(+1))
        row.addWidget(self.add_pose)
        row.addWidget(self.remove)
        row.addWidget(self.up)
        row.addWidget(self.down)
        left.addLayout(row)
        form = QtWidgets.QFormLayout()
        self.law = QtWidgets.QComboBox()
        self.law.addItems(["quintic", "waypoints"])
        form.addRow("law", self.law)
        self.duration = QtWidgets.QDoubleSpinBox()
        self.duration.setRange(0.01, 100)
        self.duration.setDecimals(3)
        self.duration.setValue(0.6)
        self.duration.setSuffix(" s")
        form.addRow("duration", self.duration)
        left.addLayout(form)
        self.compute_btn = QtWidgets.QPushButton("Compute q(t), F(t)")
        self.compute_btn.clicked.connect(self.compute)
        left.addWidget(self.compute_btn)
        self.error = QtWidgets.QLabel("")
        self.error.setWordWrap(True)
        self.error.setStyleSheet("color:#8a1c1c;")
        left.addWidget(self.error)

        right = QtWidgets.QVBoxLayout()
        split.addLayout(right, 1)
        self.glw = pg.GraphicsLayoutWidget()
        right.addWidget(self.glw, 1)
        self.key_label = QtWidgets.QLabel("")
        self.key_label.setWordWrap(True)
        right.addWidget(self.key_label)
        self.p_q = self.glw.addPlot(row=0, col=0, title="actuator displacement q(t) - q(0)")
        self.p_q.setLabel("left", "mm")
        self.p_f = self.glw.addPlot(row=1, col=0, title="driving forces F(t)")
        self.p_f.setLabel("left", "N")
        self.p_f.setLabel("bottom", "t (s)")
        self.p_f.setXLink(self.p_q)
        for p in (self.p_q, self.p_f):
            p.showGrid(x=True, y=True, alpha=0.25)
            for ax in ("bottom", "left"):
                p.getAxis(ax).enableAutoSIPrefix(False)
        self.cursors = [pg.InfiniteLine(angle=90, pen=pg.mkPen((120, 120, 120), width=1))
                        for _ in range(2)]
        self.p_q.addItem(self.cursors[0])
        self.p_f.addItem(self.cursors[1])
        play = QtWidgets.QHBoxLayout()
        self.play_btn = QtWidgets.QPushButton("Play")
        self.play_btn.setCheckable(True)
        self.play_btn.toggled.connect(self._play)
        play.addWidget(self.play_btn)
        self.time = QtWidgets.QSlider(QtCore.Qt.Orientation.Horizontal)
        self.time.setRange(0, 1000)
        self.time.valueChanged.connect(self._time_changed)
        play.addWidget(self.time, 1)
        self.time_label = QtWidgets.QLabel("t = 0.000 s")
        play.addWidget(self.time_label)
        right.addLayout(play)
        self.timer = QtCore.QTimer(self, interval=30)
        self.timer.timeout.connect(self._tick)
        self.set_waypoints([(-0.06, -0.05, -0.04), (0.06, 0.05, 0.04)])

    def set_manipulator(self, m):
        self.manipulator = m

    # waypoints
    waypoints_changed = QtCore.Signal()

    def waypoints(self) -> np.ndarray:
        """Waypoints (K, 3) in m from the table (rows that do not parse are skipped). A cell
        that still shows the value it was given gives that value to the last digit (the table
        shows 0.01 mm)."""
        pts = []
        for r in range(self.table.rowCount()):
            try:
                pts.append([_cell_value(self.table.item(r, c)) for c in range(3)])
            except (AttributeError, ValueError):
                continue
        return np.array(pts).reshape(-1, 3)

    def waypoint_times(self) -> tuple:
        """The times column (s), or () when any is empty or does not parse."""
        out = []
        for r in range(self.table.rowCount()):
            it = self.table.item(r, 3)
            try:
                out.append(float(it.text()))
            except (AttributeError, ValueError):
                return ()
        return tuple(out)

    def set_waypoints(self, pts, times=()):
        self.table.blockSignals(True)
        self.table.setRowCount(0)
        for k, p in enumerate(np.asarray(pts, float).reshape(-1, 3)):
            self._append(p, times[k] if k < len(times) else None)
        self.table.blockSignals(False)
        self.waypoints_changed.emit()

    def set_waypoint(self, k: int, p):
        """Move waypoint ``k`` to ``p`` (3,), m (the 3D view's waypoint drag)."""
        self.table.blockSignals(True)
        for c in range(3):
            _set_cell(self.table.item(k, c), p[c])
        self.table.blockSignals(False)
        self.waypoints_changed.emit()

    def move_selected(self, step: int) -> bool:
        """Swap the selected waypoint with its neighbour ``step`` rows away (times stay with
        their rows: the order of passage changes, not the timing)."""
        r = self.table.currentRow()
        k = r + step
        if r < 0 or not 0 <= k < self.table.rowCount():
            return False
        self.table.blockSignals(True)
        for c in range(3):
            a, b = self.table.takeItem(r, c), self.table.takeItem(k, c)
            self.table.setItem(r, c, b)
            self.table.setItem(k, c, a)
        self.table.blockSignals(False)
        self.table.setCurrentCell(k, 0)
        self.waypoints_changed.emit()
        return True

    def _table_edited(self, _item):
        self.waypoints_changed.emit()

    def _append(self, p, t=None):
        r = self.table.rowCount()
        self.table.insertRow(r)
        for c in range(3):
            it = QtWidgets.QTableWidgetItem()
            _set_cell(it, p[c])
            self.table.setItem(r, c, it)
        self.table.setItem(r, 3, QtWidgets.QTableWidgetItem("" if t is None else f"{t:g}"))

    def add_current_pose(self):
        if self.manipulator is not None:
            self._append(self.manipulator.P)
            self.waypoints_changed.emit()

    def _remove(self):
        rows = sorted({i.row() for i in self.table.selectedIndexes()}, reverse=True)
        for r in rows or [self.table.rowCount() - 1]:
            if r >= 0:
                self.table.removeRow(r)
        self.waypoints_changed.emit()

    def settings_table(self) -> dict:
        times = self.waypoint_times() if self.law.currentText() == "waypoints" else ()
        return {"law": self.law.currentText(), "duration": self.duration_value(),
                "waypoints": self.waypoints().tolist(), "waypoint_times": list(times)}

    def duration_value(self) -> float:
        """The duration (s): the value given to the spin box when it still shows it (the box
        shows 1 ms)."""
        v = float(self.duration.value())
        given = getattr(self, "_duration_given", None)
        return given if given is not None and round(given, self.duration.decimals()) == v else v

    def load_settings(self, table: dict):
        if not table:
            return
        if "waypoints" in table:
            self.set_waypoints(table["waypoints"], tuple(table.get("waypoint_times") or ()))
        if table.get("law") in ("quintic", "waypoints"):
            self.law.setCurrentText(table["law"])
        if "duration" in table:
            self._duration_given = float(table["duration"])
            self.duration.setValue(self._duration_given)

    # computing
    def compute(self) -> bool:
        """Plan the trajectory for every robot and its inverse dynamics; plot them."""
        self.error.setText("")
        if self.manipulator is None:
            return False
        from workbench.analysis.dynamics import run_dynamics
        from workbench.analysis.trajectory import TrajectorySettings, run_trajectory
        W = self.waypoints()
        law = self.law.currentText()
        settings = TrajectorySettings(law=law, duration=self.duration_value(),
                                      waypoints=tuple(map(tuple, W)),
                                      waypoint_times=self.waypoint_times() if law == "waypoints"
                                      else ())
        results = []
        from workbench.errors import InputError, InputErrors
        from workbench.settings import validate_settings
        for r in self.manipulator.robots:
            try:
                validate_settings(settings)
                tr = run_trajectory(r, settings)
            except (InputError, InputErrors) as exc:
                self.error.setText(f"{r.name}: {exc}")
                self.log.emit(f"trajectory refused for {r.name}: {exc}", "warning")
                return False
            dyn = run_dynamics(r, tr)
            results.append((r, tr, dyn))
        self.show_results(results)
        self.log.emit("trajectory computed for " + ", ".join(r.name for r, _, _ in results), "info")
        return True

    def show_results(self, results):
        """Plot (robot or name, trajectory result, dynamics result or None) triples."""
        self.results = results
        self.p_q.clear()
        self.p_f.clear()
        self.p_q.addItem(self.cursors[0])
        self.p_f.addItem(self.cursors[1])
        styles = [QtCore.Qt.PenStyle.SolidLine, QtCore.Qt.PenStyle.DashLine,
                  QtCore.Qt.PenStyle.DotLine]
        axis_colors = [(214, 39, 40), (44, 160, 44), (31, 119, 180)]
        for k, (r, tr, dyn) in enumerate(results):
            name = r if isinstance(r, str) else r.name
            for i in range(3):
                pen = pg.mkPen(axis_colors[i], width=2, style=styles[k % 3])
                self.p_q.plot(tr.t, (tr.q[:, i] - tr.q[0, i]) * 1e3, pen=pen,
                              name=f"q{i + 1} {name}")
                if dyn is not None:
                    self.p_f.plot(dyn.t, dyn.F[:, i], pen=pen, name=f"F_q{i + 1} {name}")
        names = [r if isinstance(r, str) else r.name for r, _, _ in results]
        dash = ["solid", "dashed", "dotted"]
        self.key_label.setText(
            "colour = actuator: <span style='color:#d62728'>&#9632; q1</span> "
            "<span style='color:#2ca02c'>&#9632; q2</span> "
            "<span style='color:#1f77b4'>&#9632; q3</span>; line = robot: "
            + ", ".join(f"{dash[k % 3]} {n}" for k, n in enumerate(names)))
        self.time.setValue(0)
        self._time_changed(0)

    # animation
    def _play(self, on):
        if on and self.results:
            self.timer.start()
        else:
            self.timer.stop()
            self.play_btn.setChecked(False)

    def _tick(self):
        v = self.time.value() + 10
        if v > self.time.maximum():
            v = 0
            self.play_btn.setChecked(False)
        self.time.setValue(v)

    def _time_changed(self, v):
        if not self.results:
            return
        tr = self.results[0][1]
        T = float(tr.t[-1])
        t = T * v / self.time.maximum()
        self.time_label.setText(f"t = {t:.3f} s")
        for c in self.cursors:
            c.setValue(t)
        k = int(np.clip(np.searchsorted(tr.t, t), 0, len(tr.t) - 1))
        if self.manipulator is not None:
            self.manipulator.move_to(tr.x[k])
