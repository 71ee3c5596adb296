"""A results folder's HTML report in the workbench's own QtWebEngine window.

The report is one self-contained file (interactive figures included), so the view loads it
from disk with no network. QtWebEngine must be imported before the QApplication exists
(:func:`prepare_web_engine`, called by :func:`workbench.gui.view3d.prepare_application`), and
as root its renderer needs ``QTWEBENGINE_DISABLE_SANDBOX=1`` (set here when running as root).
"""

from __future__ import annotations

import os
from pathlib import Path

from PySide6 import QtCore, QtWidgets


def prepare_web_engine() -> str | None:
    """Set QtWebEngine's environment before the QApplication exists; None, or why it cannot
    be had."""
    if hasattr(os, "geteuid") and os.geteuid() == 0:
        os.environ.setdefault("QTWEBENGINE_DISABLE_SANDBOX", "1")
    # the report's 3D figures need WebGL, which Chromium refuses on software GL otherwise
    flags = os.environ.get("QTWEBENGINE_CHROMIUM_FLAGS", "")
    if "--ignore-gpu-blocklist" not in flags:
        os.environ["QTWEBENGINE_CHROMIUM_FLAGS"] = (flags + " --ignore-gpu-blocklist").strip()
    # the module itself is imported when a report is first shown (it takes seconds): Qt only
    # needs AA_ShareOpenGLContexts before the application exists, which prepare_application sets
    import importlib.util
    if importlib.util.find_spec("PySide6.QtWebEngineWidgets") is None:
        return "QtWebEngine is not available (PySide6.QtWebEngineWidgets)"
    return None


class ReportWindow(QtWidgets.QMainWindow):
    """A window showing one report file; :attr:`loaded` (bool) after each load."""

    loaded = QtCore.Signal(bool)

    def __init__(self, parent=None):
        super().__init__(parent)
        from PySide6.QtWebEngineWidgets import QWebEngineView
        self.setWindowTitle("Report")
        self.resize(1100, 760)
        self.view = QWebEngineView(self)
        self.setCentralWidget(self.view)
        self.view.loadFinished.connect(self.loaded)
        self.path: Path | None = None

    def release(self) -> None:
        """Close and delete the view and its page now (before the application's web
        engine profile goes away at exit)."""
        self.close()
        page = self.view.page()
        self.view.deleteLater()
        page.deleteLater()
        self.deleteLater()
        QtCore.QCoreApplication.sendPostedEvents(None, QtCore.QEvent.Type.DeferredDelete)

    def open(self, path) -> None:
        self.path = Path(path).resolve()
        self.setWindowTitle(f"Report - {self.path.parent.name}/{self.path.name}")
        self.view.load(QtCore.QUrl.fromLocalFile(str(self.path)))
        self.show()
        self.raise_()
