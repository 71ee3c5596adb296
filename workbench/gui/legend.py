"""The robots' legend, which is also the robot picker: one check box per robot of the study in
the robot's colour, in lines that wrap to the width they have; unchecking a robot hides it from
the 3D view, the maps, the status panel and the trajectory plots (at least one stays shown).
"""

from __future__ import annotations

from PySide6 import QtCore, QtGui, QtWidgets


class FlowLayout(QtWidgets.QLayout):
    """Items left to right, wrapping onto the next line (Qt's flow layout example)."""

    def __init__(self, parent=None, spacing: int = 10):
        super().__init__(parent)
        self._items: list[QtWidgets.QLayoutItem] = []
        self._spacing = spacing
        self.setContentsMargins(0, 0, 0, 0)

    def addItem(self, item):
        self._items.append(item)

    def count(self):
        return len(self._items)

    def itemAt(self, i):
        return self._items[i] if 0 <= i < len(self._items) else None

    def takeAt(self, i):
        return self._items.pop(i) if 0 <= i < len(self._items) else None

    def expandingDirections(self):
        return QtCore.Qt.Orientation(0)

    def hasHeightForWidth(self):
        return True

    def heightForWidth(self, width):
        return self._do_layout(QtCore.QRect(0, 0, width, 0), True)

    def setGeometry(self, rect):
        super().setGeometry(rect)
        self._do_layout(rect, False)

    def sizeHint(self):
        return self.minimumSize()

    def minimumSize(self):
        size = QtCore.QSize()
        for it in self._items:
            size = size.expandedTo(it.minimumSize())
        m = self.contentsMargins()
        return size + QtCore.QSize(m.left() + m.right(), m.top() + m.bottom())

    def _do_layout(self, rect, test_only):
        m = self.contentsMargins()
        r = rect.adjusted(m.left(), m.top(), -m.right(), -m.bottom())
        x, y, line = r.x(), r.y(), 0
        for it in self._items:
            hint = it.sizeHint()
            nx = x + hint.width() + self._spacing
            if nx - self._spacing > r.right() + 1 and line > 0:
                x, y = r.x(), y + line + 2
                nx, line = x + hint.width() + self._spacing, 0
            if not test_only:
                it.setGeometry(QtCore.QRect(QtCore.QPoint(x, y), hint))
            x, line = nx, max(line, hint.height())
        return y + line - rect.y() + m.bottom()


def swatch(colour: str, size: int = 12) -> QtGui.QIcon:
    """A square icon in ``colour``."""
    pm = QtGui.QPixmap(size, size)
    pm.fill(QtGui.QColor(colour))
    return QtGui.QIcon(pm)


class RobotLegend(QtWidgets.QWidget):
    """Check boxes of the study's robots in their colours, wrapping (see the module).

    Signals
    -------
    shown_changed()
        The robots to show changed (:meth:`shown_keys`).
    """

    shown_changed = QtCore.Signal()

    def __init__(self, parent=None):
        super().__init__(parent)
        self.flow = FlowLayout(self)
        self.boxes: dict[str, QtWidgets.QCheckBox] = {}
        self._hidden: set[str] = set()
        sp = QtWidgets.QSizePolicy(QtWidgets.QSizePolicy.Policy.Ignored,
                                   QtWidgets.QSizePolicy.Policy.Preferred)
        sp.setHeightForWidth(True)
        self.setSizePolicy(sp)

    def set_robots(self, robots) -> None:
        """The study's robots: ``(key, name, colour)`` in study order. Robots hidden before keep
        hidden (by key); new ones are shown."""
        while self.flow.count():
            w = self.flow.takeAt(0).widget()
            if w is not None:
                w.setParent(None)
                w.deleteLater()
        self.boxes = {}
        keys = [k for k, _, _ in robots]
        self._hidden &= set(keys)
        if keys and self._hidden >= set(keys):
            self._hidden = set()
        for key, name, colour in robots:
            b = QtWidgets.QCheckBox(name)
            b.setIcon(swatch(colour))
            b.setChecked(key not in self._hidden)
            b.setStyleSheet(f"QCheckBox {{ color: {QtGui.QColor(colour).darker(115).name()};"
                            " font-weight: bold; } QCheckBox:unchecked { color: #8a8a8a; }")
            b.setToolTip(f"{name} ({key}): shown in the 3D view, the maps, the status panel and "
                         "the trajectory plots; uncheck to hide it")
            b.toggled.connect(lambda on, k=key: self._toggled(k, on))
            self.flow.addWidget(b)
            self.boxes[key] = b
        self._lock_last()
        self.updateGeometry()

    def _toggled(self, key, on):
        (self._hidden.discard if on else self._hidden.add)(key)
        self._lock_last()
        self.shown_changed.emit()

    def _lock_last(self):
        shown = [b for k, b in self.boxes.items() if k not in self._hidden]
        for b in self.boxes.values():
            b.setEnabled(not (len(shown) == 1 and b is shown[0]))

    def shown_keys(self) -> list[str]:
        """The keys of the robots to show, in study order."""
        return [k for k in self.boxes if k not in self._hidden]

    def set_shown(self, keys) -> None:
        """Show exactly these robots (keys; at least one of the study's)."""
        keys = set(keys) & set(self.boxes)
        if not keys:
            raise ValueError("at least one robot stays shown")
        for k, b in self.boxes.items():
            b.blockSignals(True)
            b.setChecked(k in keys)
            b.blockSignals(False)
        self._hidden = set(self.boxes) - keys
        self._lock_last()
        self.shown_changed.emit()

    def names(self) -> list[str]:
        """The robots' names, in study order."""
        return [b.text() for b in self.boxes.values()]
