"""A headless browser on the page of ``workbench serve`` (QtWebEngine), run as a child process.

``python tests/serve_browser.py URL OUT.json [SHOT.png] [--drag]`` loads the page, waits for the
panel, optionally takes a screenshot, and with ``--drag`` drags the handle's x arrow with real
mouse events (Qt mouse events on the view's widget: Chromium turns them into the page's own
pointer events, which drive the gizmo's own drag code and the messages it sends), then reads
the panel's exact values back from the page's DOM. Writes what it saw to OUT.json. Every wait
is bounded; the whole run ends within its own timeout.

Where the x arrow is: projected from the camera the server sets
(:data:`workbench.serve.world.CAMERA_POSITION` ...) onto the 3D canvas, then refined to the
nearest pixel of the arrow's colour in a screenshot of the view.
"""

from __future__ import annotations

import json
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

#: drei's PivotControls x-axis colour (#ff2060)
X_RGB = (255, 32, 96)


def project(X, cam_pos, look_at, fov, w, h):
    """Pixel (x, y) of world point X for a camera at ``cam_pos`` looking at ``look_at`` with
    +z up and vertical field of view ``fov`` (rad), viewport w x h."""
    cam_pos, look_at, X = (np.asarray(v, float) for v in (cam_pos, look_at, X))
    f = look_at - cam_pos
    f /= np.linalg.norm(f)
    r = np.cross(f, [0.0, 0.0, 1.0])
    r /= np.linalg.norm(r)
    u = np.cross(r, f)
    d = X - cam_pos
    xc, yc, zc = d @ r, d @ u, d @ f
    t = math.tan(fov / 2)
    ndc_x = xc / (zc * t * (w / h))
    ndc_y = yc / (zc * t)
    return np.array([(ndc_x + 1) * 0.5 * w, (1 - ndc_y) * 0.5 * h])


def _scenario(drag: bool, shot: str | None):
    seen: dict = {}
    EXACT = ("(function(){var e=document.querySelector('[data-wb-exact=\"own\"]')||"
             "document.querySelector('[data-wb-exact=\"shared\"]');"
             "return e ? e.textContent : null;})()")
    for _ in range(900):          # the panel (its controls) is there: the server listens
        v = yield "js", EXACT
        if v and (yield "js", "document.body.innerText.indexOf('Robots') >= 0"):
            break
        yield "wait", 100
    seen["exact_before"] = json.loads(v) if v else None
    seen["webgl"] = yield "js", "!!document.createElement('canvas').getContext('webgl2')"
    rect = yield "js", ("(function(){var c=document.querySelector('canvas');if(!c)return null;"
                        "var r=c.getBoundingClientRect();return [r.left,r.top,r.width,r.height];})()")
    seen["canvas"] = rect
    yield "wait", 2500                # the scene's meshes arrive and render
    # close the page's notices (e.g. "software WebGL rendering detected")
    yield "js", ("Array.from(document.querySelectorAll('button')).filter(b => "
                 "(b.className || '').indexOf('CloseButton') >= 0 || "
                 "(b.className || '').indexOf('closeButton') >= 0).map(b => b.click()).length")
    yield "wait", 500
    if shot:
        yield "shot", shot
    if not drag or rect is None:
        return seen
    from workbench.serve.world import CAMERA_FOV, CAMERA_LOOK_AT, CAMERA_POSITION, HANDLE_SCALE

    left, top, w, h = rect
    P0 = np.asarray(seen["exact_before"]["P"], float)
    a = project(P0, CAMERA_POSITION, CAMERA_LOOK_AT, CAMERA_FOV, w, h)
    b = project(P0 + [HANDLE_SCALE * 0.8, 0, 0], CAMERA_POSITION, CAMERA_LOOK_AT, CAMERA_FOV,
                w, h)
    guess = a + 0.6 * (b - a)
    img = yield "grab", None          # (H, W, 3) uint8 of the view
    R, G, B = (img[..., k].astype(int) for k in range(3))
    red = (R > 170) & (G < 110) & (B < 150) & (R - G > 100)     # the arrow, lit or in shade
    y0, x0 = int(guess[1] + top), int(guess[0] + left)
    win = np.zeros_like(red)
    win[max(0, y0 - 40):y0 + 40, max(0, x0 - 40):x0 + 40] = True
    ys, xs = np.nonzero(red & win)
    gx, gy = guess[0] + left, guess[1] + top
    if len(xs):
        k = int(np.argmin((xs - gx) ** 2 + (ys - gy) ** 2))
        px, py = float(xs[k]), float(ys[k])
    else:
        px, py = gx, gy
    seen["press"] = [px, py]
    seen["guess"] = [gx, gy]
    seen["arrow_pixels"] = int(len(xs))
    axis = (b - a) / np.linalg.norm(b - a)
    yield "press", px, py
    for k in range(1, 9):
        yield "move", px + axis[0] * 3 * k, py + axis[1] * 3 * k
        yield "wait", 60
    yield "release", px + axis[0] * 24, py + axis[1] * 24
    for _ in range(100):
        yield "wait", 100
        v = yield "js", EXACT
        e = json.loads(v) if v else None
        if e and e["P"] != seen["exact_before"]["P"]:
            break
    yield "wait", 1500                # the last update settles
    seen["exact_after"] = json.loads((yield "js", EXACT))
    if shot:
        yield "shot", shot.replace(".png", "-dragged.png")
    return seen


def main(url: str, out_file: str, shot: str | None, drag: bool) -> int:
    from PySide6.QtCore import QPoint, QPointF, Qt, QTimer, QUrl
    from PySide6.QtGui import QMouseEvent
    from PySide6.QtWebEngineCore import (QWebEnginePage, QWebEngineProfile,
                                         QWebEngineUrlRequestInterceptor)
    from PySide6.QtWebEngineWidgets import QWebEngineView
    from PySide6.QtWidgets import QApplication

    app = QApplication(["serve-browser-test"])
    seen: dict = {"console": []}

    class Page(QWebEnginePage):
        def javaScriptConsoleMessage(self, level, message, line, source):
            seen["console"].append(str(message)[:300])

    class Interceptor(QWebEngineUrlRequestInterceptor):
        """Every request the page makes; anything but the server (and data:/blob:) blocked."""

        def interceptRequest(self, info):
            u = info.requestUrl().toString()
            seen["requests"].append(u[:200])
            base = url.split("?")[0].rstrip("/")
            if not u.startswith((base, base.replace("http://", "ws://"), "data:", "blob:")):
                info.block(True)

    seen["requests"] = []
    profile = QWebEngineProfile()
    interceptor = Interceptor()
    profile.setUrlRequestInterceptor(interceptor)
    view = QWebEngineView()
    page = Page(profile, view)
    view.setPage(page)
    view.resize(1366, 768)
    view.show()
    gen = _scenario(drag, shot)
    done = {"v": False}

    def finish(extra):
        if done["v"]:
            return
        done["v"] = True
        seen.update(extra or {})
        Path(out_file).write_text(json.dumps(seen, default=str), encoding="utf-8")
        app.quit()

    def mouse(kind, x, y):
        target = view.focusProxy() or view
        pos = QPointF(x, y)
        types = {"press": QMouseEvent.Type.MouseButtonPress,
                 "move": QMouseEvent.Type.MouseMove,
                 "release": QMouseEvent.Type.MouseButtonRelease}
        buttons = Qt.MouseButton.NoButton if kind == "release" else Qt.MouseButton.LeftButton
        ev = QMouseEvent(types[kind], pos, pos, Qt.MouseButton.LeftButton if kind != "move"
                         else Qt.MouseButton.NoButton, buttons, Qt.KeyboardModifier.NoModifier)
        app.sendEvent(target, ev)

    def step(value=None):
        try:
            cmd = gen.send(value)
        except StopIteration as stop:
            finish(stop.value)
            return
        except Exception as exc:  # noqa: BLE001 - report, do not hang
            finish({"scenario_error": f"{type(exc).__name__}: {exc}"})
            return
        if cmd[0] == "js":
            code = ("(function(){try{return JSON.stringify({v: (%s)});}catch(e){"
                    "return JSON.stringify({error: String(e)});}})()" % cmd[1])
            page.runJavaScript(code, 0, lambda s: _got(s))
        elif cmd[0] == "wait":
            QTimer.singleShot(int(cmd[1]), step)
        elif cmd[0] in ("press", "move", "release"):
            mouse(cmd[0], cmd[1], cmd[2])
            QTimer.singleShot(30, step)
        elif cmd[0] == "grab":
            img = view.grab().toImage().convertToFormat(
                view.grab().toImage().Format.Format_RGB888)
            arr = np.frombuffer(img.constBits(), np.uint8).reshape(
                img.height(), img.bytesPerLine())[:, :img.width() * 3].reshape(
                img.height(), img.width(), 3).copy()
            QTimer.singleShot(0, lambda: step(arr))
        elif cmd[0] == "shot":
            QTimer.singleShot(300, lambda: (view.grab().save(cmd[1]), step()))

    def _got(s):
        r = json.loads(s) if s else {"error": "no result"}
        if "error" in r:
            finish({"scenario_error": r["error"]})
            return
        step(r.get("v"))

    started = {"v": False}

    def loaded(ok):
        seen["loaded"] = bool(ok)
        if not started["v"]:
            started["v"] = True
            step()

    page.loadFinished.connect(loaded)
    QTimer.singleShot(150_000, lambda: finish({"scenario_error": "timed out"}))
    page.load(QUrl(url))
    app.exec()
    return 0


if __name__ == "__main__":
    a = [x for x in sys.argv[1:] if not x.startswith("--")]
    sys.exit(main(a[0], a[1], a[2] if len(a) > 2 else None, "--drag" in sys.argv))
