"""File > Share this study: the window's study served by a `workbench serve` child process.

The window (offscreen, no OpenGL needed) shares its study; the dialog shows the loopback URL
that the child printed; a client speaking the page's protocol connects there and reads the
robots' pose; Stop sharing ends the child with exit code 3 and no process is left.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

# as test_gui.py: the offscreen platform only without a display (the whole session shares one
# QApplication; under xvfb-run the 3D view and the report view need xcb)
if not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY"):
    os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")

import pytest  # noqa: E402

sys.path.insert(0, str(Path(__file__).parent))
from serve_client import Client  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture
def window(qtbot, monkeypatch):
    monkeypatch.setenv("WORKBENCH_NO_GL", "1")
    from workbench.gui.app import MainWindow
    w = MainWindow(str(ROOT / "studies" / "paper-comparison.toml"))
    qtbot.addWidget(w)
    return w


def test_share_this_study_serves_it_on_loopback_and_stops(window, qtbot):
    from workbench.gui import share

    action = [a for a in window.menuBar().actions()[0].menu().actions()
              if a.text().replace("&", "") == "Share this study..."]
    assert len(action) == 1
    action[0].trigger()
    dlg = window._share_dialog
    server = dlg.server
    try:
        qtbot.waitUntil(lambda: dlg.edit.text().startswith("http://127.0.0.1:"), timeout=90_000)
        url = dlg.edit.text()
        assert dlg.open_btn.isEnabled() and dlg.copy_btn.isEnabled()
        c = Client(url.replace("http://", "ws://"))
        try:
            e = c.wait(lambda c: c.ready() and c.exact(), 60)
            assert [r["key"] for r in e["robots"]] == ["orthoglide", "prrr-2prpar"]
        finally:
            c.close()
        assert share.share_study(window) is dlg          # one server per window
        pid = server.proc.processId()
        dlg.stop_btn.click()
        qtbot.waitUntil(lambda: server.exit_code is not None, timeout=20_000)
        assert server.exit_code == 3
        assert not Path(f"/proc/{pid}").exists() or \
            "Z" in Path(f"/proc/{pid}/stat").read_text().split(")")[1][:3]
        qtbot.waitUntil(lambda: any("study shared at" in m for m in _log(window)),
                        timeout=5000)
    finally:
        server.stop()


def _log(window):
    from PySide6.QtWidgets import QPlainTextEdit
    return [w.toPlainText() for w in window.findChildren(QPlainTextEdit)]
