"""File > Share this study: the window's study served live in a web page (``workbench serve``).

The server runs as a child process (``python -m workbench serve STUDY --port 0``, on loopback:
this machine only), started from the study as the window holds it (unsaved edits included,
written to the window's scratch folder as a child run's study is). A small window shows the
page's URL (the server's first line on stdout) with *Copy*, *Open in browser* and *Stop
sharing*; the server's log lines go to the window's log. The child dies with the window
(``WORKBENCH_DIE_WITH_PARENT``) and is stopped (SIGTERM: it exits with 3) when sharing stops
or the application quits.
"""

from __future__ import annotations

import sys

from PySide6 import QtCore, QtGui, QtWidgets


class ShareServer(QtCore.QObject):
    """``workbench serve STUDY --port 0`` in a child process.

    Signals: ``url(str)`` once the page is served, ``line(str)`` for each log line,
    ``stopped(int)`` with the exit code.
    """

    url = QtCore.Signal(str)
    line = QtCore.Signal(str)
    stopped = QtCore.Signal(int)

    def __init__(self, study_path, parent=None):
        super().__init__(parent)
        self.study_path = str(study_path)
        self.address: str | None = None
        self.exit_code: int | None = None
        self._out = b""
        self._err = b""
        self.proc = QtCore.QProcess(self)
        env = QtCore.QProcessEnvironment.systemEnvironment()
        env.insert("PYTHONUNBUFFERED", "1")
        env.insert("WORKBENCH_DIE_WITH_PARENT", "1")
        env.remove("QT_QPA_PLATFORM")
        self.proc.setProcessEnvironment(env)
        self.proc.readyReadStandardOutput.connect(self._read_out)
        self.proc.readyReadStandardError.connect(self._read_err)
        self.proc.finished.connect(self._finished)
        app = QtWidgets.QApplication.instance()
        if app is not None:
            app.aboutToQuit.connect(self.stop)

    def start(self) -> None:
        self.proc.start(sys.executable, ["-m", "workbench", "serve", self.study_path,
                                         "--port", "0"])

    def running(self) -> bool:
        return self.proc.state() != QtCore.QProcess.ProcessState.NotRunning

    def stop(self, wait_ms: int = 5000) -> None:
        """SIGTERM, then SIGKILL if it has not ended within ``wait_ms``."""
        if not self.running():
            return
        self.proc.terminate()
        if not self.proc.waitForFinished(wait_ms):
            self.proc.kill()
            self.proc.waitForFinished(2000)

    def _read_out(self):
        self._out += bytes(self.proc.readAllStandardOutput())
        while b"\n" in self._out:
            ln, self._out = self._out.split(b"\n", 1)
            text = ln.decode("utf-8", "replace").strip()
            if text.startswith("http") and self.address is None:
                self.address = text
                self.url.emit(text)

    def _read_err(self):
        self._err += bytes(self.proc.readAllStandardError())
        while b"\n" in self._err:
            ln, self._err = self._err.split(b"\n", 1)
            text = ln.decode("utf-8", "replace").rstrip()
            if text:
                self.line.emit(text)

    def _finished(self, code, _status):
        self.exit_code = int(code)
        self.stopped.emit(int(code))


class ShareDialog(QtWidgets.QDialog):
    """The URL of the served study, and the buttons to copy, open and stop it."""

    def __init__(self, server: ShareServer, parent=None):
        super().__init__(parent)
        self.server = server
        self.setWindowTitle("Share this study")
        self.setModal(False)
        lay = QtWidgets.QVBoxLayout(self)
        self.label = QtWidgets.QLabel("Starting the server (the surfaces are computed in the "
                                      "background)...")
        self.label.setWordWrap(True)
        lay.addWidget(self.label)
        self.edit = QtWidgets.QLineEdit(readOnly=True)
        self.edit.setMinimumWidth(360)
        lay.addWidget(self.edit)
        row = QtWidgets.QHBoxLayout()
        self.copy_btn = QtWidgets.QPushButton("Copy")
        self.open_btn = QtWidgets.QPushButton("Open in browser")
        self.stop_btn = QtWidgets.QPushButton("Stop sharing")
        for b in (self.copy_btn, self.open_btn):
            b.setEnabled(False)
            row.addWidget(b)
        row.addStretch(1)
        row.addWidget(self.stop_btn)
        lay.addLayout(row)
        self.copy_btn.clicked.connect(
            lambda: QtWidgets.QApplication.clipboard().setText(self.edit.text()))
        self.open_btn.clicked.connect(
            lambda: QtGui.QDesktopServices.openUrl(QtCore.QUrl(self.edit.text())))
        self.stop_btn.clicked.connect(self._stop)
        server.url.connect(self._served)
        server.stopped.connect(self._stopped)

    def _served(self, url: str):
        self.edit.setText(url)
        self.label.setText("The study is live at this address, on this machine only (a "
                           "browser here can drag the robots; every page watching the shared "
                           "view sees the same pose):")
        self.copy_btn.setEnabled(True)
        self.open_btn.setEnabled(True)

    def _stop(self):
        self.server.stop()

    def _stopped(self, code: int):
        self.label.setText(f"Sharing stopped (the server exited with {code}).")
        self.copy_btn.setEnabled(False)
        self.open_btn.setEnabled(False)
        self.stop_btn.setEnabled(False)


def share_study(window) -> ShareDialog:
    """File > Share this study: serve the window's study (as it stands) and show its URL.

    A second call while one is shared shows that one's window again."""
    from workbench.gui import study_model

    dlg = getattr(window, "_share_dialog", None)
    if dlg is not None and dlg.server.running():
        dlg.show()
        dlg.raise_()
        return dlg
    path = getattr(window, "study_path", None)
    base = path.parent if path else None
    child = study_model.write_child_study(window.current_table(), window._scratch_dir(), base,
                                          "shared-study")
    server = ShareServer(child, parent=window)
    server.line.connect(lambda text: window.log(text, "info"))
    server.url.connect(lambda url: window.log(f"study shared at {url}", "info"))
    dlg = ShareDialog(server, window)
    window._share_dialog = dlg
    server.start()
    dlg.show()
    return dlg
