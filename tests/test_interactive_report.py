"""The interactive HTML report: one offline file, plotly figures that work in a real browser.

* The figure data embedded in the page: the animated robot's platform point and every leg's
  platform joint follow the saved trajectory to 1e-9 m at every frame, its sliders sit where
  the saved actuator coordinates put them; every user string is escaped; the page is the same
  bytes when re-rendered.
* A headless browser (QtWebEngine, in a child process with a timeout: this file run as a
  script): the page loads with no console error and no request leaving file://, the animation
  advances when played, a click on the time slider moves the robot (read back from the page's
  JavaScript state and plotly's live trace data), the map slider cuts another slice.
* ``workbench report --interactive/--static`` and the printed size.

Run as a script, ``python tests/test_interactive_report.py PAGE.html OUT.json [SHOTS_DIR]``
drives the page and writes what it saw to OUT.json (and screenshots into SHOTS_DIR).
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

STUDY = """
schema_version = 1
kind = "study"
name = "interactive-small"
description = "small study for the interactive report tests"

[[robots]]
key = "orthoglide"
robot = "orthoglide"

[[robots]]
key = "prrr"
robot = "1prrr-2prpar"
overrides = { name = "PRRR <b>&amp;</b> </script><script>alert(1)</script>" }

[analyses.workspace]
step = 0.04
refine = false

[analyses.maps]
resolution = 21
grid_resolution = 17

[analyses.trajectory]
law = "quintic"
waypoints = [[-0.06, -0.05, -0.04], [0.06, 0.05, 0.04]]
duration = 0.6
time_step = 0.002

[analyses.dynamics]
gravity = 9.81

[analyses.pinocchio]
enabled = false

[analyses.pybullet]
enabled = false

[report]
title = "Interactive <small> study"
formats = ["html"]
sections = ["summary"]      # the static figures are tested elsewhere; this keeps the test fast
"""

EVIL = "</script><script>alert(1)</script>"


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    from workbench.studies.runner import run_study

    base = tmp_path_factory.mktemp("interactive")
    path = base / "small.toml"
    path.write_text(STUDY, encoding="utf-8")
    res = run_study(path, base / "out", formats=())
    return Path(res.out_dir)


@pytest.fixture(scope="module")
def page(run_dir):
    from workbench.reporting import render_report
    from workbench.studies.results import StudyResult

    paths = render_report(StudyResult.load(run_dir), formats=("html",), interactive=True)
    return paths["html"]


def figure_data(html: str) -> dict:
    """``{figure id: payload}`` parsed out of the page's ``wb-data-*`` script blocks."""
    out = {}
    for m in re.finditer(r'<script type="application/json" id="wb-data-([\w-]+)">(.*?)</script>',
                         html, flags=re.S):
        out[m.group(1)] = json.loads(m.group(2))
    return out


def import_html():
    import html

    return html


def _load(run_dir):
    """results.json and arrays[robot][analysis][name], read through StudyResult.load."""
    from workbench.reporting.report import _interactive_inputs
    from workbench.studies.results import StudyResult

    return _interactive_inputs(StudyResult.load(run_dir))


# --- the embedded data ------------------------------------------------------------------------
def test_platform_follows_the_trajectory_at_every_frame(page, run_dir):
    from workbench.robots import build_robot, parse_robot

    html = page.read_text(encoding="utf-8")
    figs = figure_data(html)
    results, arrays = _load(run_dir)
    assert {"robot-0", "robot-1", "workspace", "maps", "dynamics"} <= set(figs)
    for i, r in enumerate(results["robots"]):
        d = figs[f"robot-{i}"]
        ex = d["extra"]
        x = arrays[r["key"]]["trajectory"]["x"]          # m, the saved trajectory
        t = arrays[r["key"]]["trajectory"]["t"]
        frames = d["figure"]["frames"]
        assert 2 <= len(frames) <= 121 and len(frames) == len(ex["sample"])
        assert ex["sample"][0] == 0 and ex["sample"][-1] == len(t) - 1
        robot = build_robot(parse_robot(r["description"]))
        tr = ex["traces"]
        for n, (f, k) in enumerate(zip(frames, ex["sample"])):
            assert f["name"] == str(n) and ex["t"][n] == pytest.approx(t[k], abs=1e-6)
            by_trace = dict(zip(f["traces"], f["data"]))
            p = by_trace[tr["platform_point"]]
            P = np.array([p["x"][0], p["y"][0], p["z"][0]]) * 1e-3          # mm -> m
            np.testing.assert_allclose(P, x[k], rtol=0, atol=1e-9)
            c = by_trace[tr["platform_joints"]]
            C = np.stack([c["x"], c["y"], c["z"]], -1) * 1e-3
            for leg, Ci in zip(robot.legs, C):   # each leg's joint is at P + r e_leg
                np.testing.assert_allclose(Ci - leg.c, x[k], rtol=0, atol=1e-9)
        # the frame's platform equals the initial trace's at frame 0
        base = d["figure"]["data"][tr["platform_point"]]
        np.testing.assert_allclose(np.array([base["x"][0], base["y"][0], base["z"][0]]) * 1e-3,
                                   x[0], rtol=0, atol=1e-9)


def test_every_slider_box_sits_at_its_actuator_coordinate(page, run_dir):
    """The animated slider boxes are centred where the saved actuator coordinates q put the
    slider joints (the drawing is built from the saved leg coordinates theta)."""
    from workbench.reporting.interactive import robot_solids
    from workbench.robots import build_robot, parse_robot

    figs = figure_data(page.read_text(encoding="utf-8"))
    results, arrays = _load(run_dir)
    for i, r in enumerate(results["robots"]):
        robot = build_robot(parse_robot(r["description"]))
        th = arrays[r["key"]]["trajectory"]["theta"][:1]
        spans = {name: (a, b) for name, a, b in robot_solids(robot, th, "#000000")["parts"]}
        d = figs[f"robot-{i}"]
        ex = d["extra"]
        q = arrays[r["key"]]["trajectory"]["q"]
        moved = 0.0
        for f, k in zip(d["figure"]["frames"], ex["sample"]):
            b = dict(zip(f["traces"], f["data"]))[ex["traces"]["bodies"]]
            V = np.stack([b["x"], b["y"], b["z"]], -1) * 1e-3
            for j, leg in enumerate(robot.legs):
                lo, hi = spans[leg.body_names[0]]
                assert hi - lo == 8
                centre = V[lo:hi].mean(0)
                B = leg.slider_position(np.array([q[k, j]]))[0]
                np.testing.assert_allclose(centre, B, rtol=0, atol=2e-6)   # 1e-3 mm rounding
                moved = max(moved, abs(q[k, j] - q[0, j]))
        assert moved > 0.05          # the sliders did travel (m)


def test_maps_and_dynamics_carry_the_saved_values(page, run_dir):
    import base64
    import zlib

    figs = figure_data(page.read_text(encoding="utf-8"))
    results, arrays = _load(run_dir)
    m = figs["maps"]["extra"]
    for r, mr in zip(results["robots"], m["robots"]):
        saved = arrays[r["key"]]["maps"]["grid_inverse_condition_igm"]
        raw = zlib.decompress(base64.b64decode(mr["fields"]["inverse_condition"]))
        a = np.frombuffer(raw, "u1").reshape(4, -1).T.copy().view("<f4").reshape(saved.shape)
        fin = np.isfinite(saved)
        assert np.array_equal(fin, np.isfinite(a))
        np.testing.assert_allclose(a[fin], saved[fin], rtol=2 ** -16, atol=0)
        np.testing.assert_allclose(mr["axes"][2], arrays[r["key"]]["maps"]["grid_z"] * 1e3,
                                   atol=1e-3)
    dyn = figs["dynamics"]
    traces = dyn["figure"]["data"]
    assert dyn["extra"]["rows"] == ["F", "power", "energy"]
    # one shared time axis: every row's x axis matches the first
    lay = dyn["figure"]["layout"]
    assert lay["xaxis2"]["matches"] == "x" and lay["xaxis3"]["matches"] == "x"
    for i, r in enumerate(results["robots"]):
        F = arrays[r["key"]]["dynamics"]["F"]
        tr = traces[9 * i]                 # robot i, force row, q1
        np.testing.assert_allclose(tr["y"], F[:, 0], atol=6e-5)


def test_trilinear_is_scipys_regular_grid_interpolator():
    """The page's det A = 0 filter interpolates as scipy does (NaN corners, outside)."""
    from scipy.interpolate import RegularGridInterpolator

    from workbench.reporting.interactive import trilinear

    rng = np.random.default_rng(3)
    axes = [np.sort(rng.uniform(-1, 1, n)) for n in (7, 5, 9)]
    F = rng.normal(size=(7, 5, 9))
    F[rng.random(F.shape) < 0.1] = np.nan
    X = np.concatenate([rng.uniform(-1.2, 1.2, (2000, 3)),
                        np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)])
    ref = RegularGridInterpolator(axes, F, bounds_error=False, fill_value=np.nan)(X)
    got = trilinear(axes, F, X)
    np.testing.assert_array_equal(np.isnan(got), np.isnan(ref))
    ok = ~np.isnan(ref)
    np.testing.assert_allclose(got[ok], ref[ok], rtol=1e-12, atol=1e-14)


def test_user_strings_are_escaped_and_rerender_is_identical(page, run_dir, tmp_path):
    from workbench.reporting import render_report
    from workbench.studies.results import StudyResult

    html = page.read_text(encoding="utf-8")
    results, _ = _load(run_dir)
    name = results["robots"][1]["name"]
    assert EVIL in name and EVIL not in html and "<script>alert" not in html
    # the figure data hold the name as text for plotly (entities), never as markup
    figs = figure_data(html)
    shown = [tr["name"] for tr in figs["dynamics"]["figure"]["data"] if "PRRR" in tr["name"]]
    assert shown and all("<" not in s and import_html().unescape(s).startswith(name)
                         for s in shown)
    copy = tmp_path / "copy"
    copy.mkdir()
    for name in ("results.json", "arrays.npz"):
        shutil.copy(run_dir / name, copy / name)
    again = render_report(StudyResult.load(copy), formats=("html",),
                          interactive=True)["html"].read_bytes()
    assert again == page.read_bytes()


def test_report_command_interactive_and_static(run_dir, tmp_path, capsys):
    from workbench.cli import main

    d = tmp_path / "r"
    d.mkdir()
    for name in ("results.json", "arrays.npz"):
        shutil.copy(run_dir / name, d / name)
    assert main(["report", str(d), "--format", "html", "--static"]) == 0
    err = capsys.readouterr().err
    static = (d / "report.html").read_text(encoding="utf-8")
    assert "<script" not in static and 'id="interactive"' not in static
    assert re.search(r"report\.html: \d+(\.\d)? (kB|MB) \(static; figures drawn in \d+ process", err)
    assert main(["report", str(d), "--format", "html"]) == 0     # interactive by default
    cap = capsys.readouterr()
    page = (d / "report.html").read_text(encoding="utf-8")
    assert 'id="interactive"' in page and "wb-data-robot-0" in page
    size = (d / "report.html").stat().st_size
    m = re.search(r"report\.html: (\d+(?:\.\d)?) MB \(interactive; ", cap.err)
    assert m and abs(float(m.group(1)) - size / 1e6) <= 0.05
    assert cap.out.strip().splitlines()[-1] == str(d / "report.html")
    # the static sections are all still there (the PDF prints them)
    assert page.count('<figure id="fig-') == static.count('<figure id="fig-')
    with pytest.raises(SystemExit) as exc:            # one or the other
        main(["report", str(d), "--static", "--interactive"])
    assert exc.value.code == 2


def test_run_writes_the_interactive_report_and_prints_the_static_one(tmp_path, capsys):
    """``workbench run``: the interactive HTML by default (the same bytes as ``workbench
    report``), the PDF printed from the static page; ``--static`` and the study's ``[report]
    interactive = false`` opt out."""
    from workbench.cli import main
    from workbench.reporting import render_html
    from workbench.studies.results import StudyResult

    study = tmp_path / "small.toml"
    study.write_text(STUDY.replace('formats = ["html"]', 'formats = ["html", "pdf"]'),
                     encoding="utf-8")
    out = tmp_path / "out"
    assert main(["run", str(study), "-o", str(out), "--quiet"]) == 0
    capsys.readouterr()
    page = (out / "report.html").read_bytes()
    assert b'id="interactive"' in page and b"wb-data-robot-0" in page
    assert page.count(b"Plotly") > 0 and len(page) > 3e6        # plotly.js inlined
    assert render_html(StudyResult.load(out), interactive=True).encode("utf-8") == page
    assert (out / "report.pdf").stat().st_size > 10_000
    assert sorted(p.name for p in out.iterdir() if p.name.startswith(".")) == []
    assert main(["run", str(study), "-o", str(out), "--quiet", "--static",
                 "--format", "html"]) == 0
    assert b"<script" not in (out / "report.html").read_bytes()
    study.write_text(STUDY.replace('formats = ["html"]', 'formats = ["html"]\ninteractive = false'),
                     encoding="utf-8")
    assert main(["run", str(study), "-o", str(out), "--quiet"]) == 0
    assert b"<script" not in (out / "report.html").read_bytes()
    assert main(["run", str(study), "-o", str(out), "--quiet", "--interactive"]) == 0
    assert b'id="interactive"' in (out / "report.html").read_bytes()
    # `workbench report` follows the study's setting unless told otherwise
    assert main(["report", str(out), "--format", "html"]) == 0
    assert b"<script" not in (out / "report.html").read_bytes()
    capsys.readouterr()


# --- the browser ------------------------------------------------------------------------------
def browse(html_path, shots=None, timeout=150.0) -> dict:
    """Run this file as a script on ``html_path`` in a child process; what it saw."""
    out = Path(str(html_path) + ".browser.json")
    env = dict(os.environ, QT_QPA_PLATFORM="offscreen", QTWEBENGINE_DISABLE_SANDBOX="1",
               QTWEBENGINE_CHROMIUM_FLAGS="--ignore-gpu-blocklist")
    # offscreen only: with an X display at hand (the suite runs under xvfb-run) Chromium's GPU
    # process picks GLX on Mesa's software rasterizer and dies (SIGTRAP)
    for k in ("DISPLAY", "WAYLAND_DISPLAY", "XAUTHORITY"):
        env.pop(k, None)
    cmd = [sys.executable, __file__, str(html_path), str(out)] + ([str(shots)] if shots else [])
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=timeout)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(out.read_text(encoding="utf-8"))


@pytest.fixture(scope="module")
def seen(page):
    return browse(page)


def test_page_loads_offline_without_console_errors(seen):
    assert "scenario_error" not in seen, seen.get("scenario_error")
    assert seen["loaded"] and seen["ready"], seen
    assert seen["errors"] == [], seen["errors"]          # the page's own error list
    assert [m for m in seen["console"] if m["level"] == "error"] == []
    assert seen["requests"], "the interceptor saw nothing: it is not installed"
    left = [u for u in seen["requests"] if not u.startswith(("file://", "data:", "blob:"))]
    assert left == []
    assert sorted(seen["plotted"]) == sorted(["robot-0", "robot-1", "workspace", "maps",
                                              "dynamics"])
    assert seen["webgl"] is True


def test_animation_advances_when_played(seen):
    assert seen["frame_before_play"] == 0
    assert seen["playing_after_click"] is True
    assert seen["frame_after_play"] > 2
    assert seen["frame_after_pause"] >= seen["frame_after_play"]
    # the live trace follows the frames: after pause the shown P is the shown frame's P
    np.testing.assert_allclose(seen["P_after_pause"], seen["P_of_frame_after_pause"], atol=1e-9)


def test_slider_moves_the_robot(seen, page):
    figs = figure_data(page.read_text(encoding="utf-8"))
    d = figs["robot-0"]
    k = seen["frame_after_slider"]
    n = len(d["figure"]["frames"])
    assert 0.5 * n < k < 0.9 * n          # the click was at 70 % of the rail
    f = d["figure"]["frames"][k]
    p = dict(zip(f["traces"], f["data"]))[d["extra"]["traces"]["platform_point"]]
    np.testing.assert_allclose(seen["P_after_slider"], [p["x"][0], p["y"][0], p["z"][0]],
                               atol=1e-9)
    assert np.linalg.norm(np.subtract(seen["P_after_slider"], seen["P_at_start"])) > 10  # mm
    assert f"t = {d['extra']['t'][k]:.3f} s" in seen["table_after_slider"]


def test_map_slider_cuts_another_slice(seen):
    a, b = seen["map_level_before"], seen["map_level_after"]
    assert a is not None and b is not None and b > a
    assert seen["map_z_changed"] is True
    assert seen["map_hover_fields"] >= 8    # x, y, z, 1/kappa, psi_min, psi_max, det A, det B


# --- the child: drive the page in QtWebEngine -------------------------------------------------
def _scenario(shots: bool):
    """What a person does with the page, as a generator of commands for :func:`_child`.

    Yields ``("js", code)`` (receives the JSON-decoded value of ``code``), ``("wait", ms)``,
    ``("click", x, y)`` (a real Qt mouse click at page coordinates), ``("shot", name)``.
    """
    seen = {}
    ids = ["robot-0", "robot-1", "workspace", "maps", "dynamics"]
    ST = "window.workbenchReport.state['robot-0']"
    P = ("(function(){var gd=document.getElementById('wb-plot-robot-0');"
         "var i=JSON.parse(document.getElementById('wb-data-robot-0').textContent)"
         ".extra.traces.platform_point;var t=gd.data[i];return [t.x[0],t.y[0],t.z[0]];})()")
    FRAME_P = ("(function(k){var d=JSON.parse(document.getElementById('wb-data-robot-0')"
               ".textContent);var f=d.figure.frames[k];var i=f.traces.indexOf("
               "d.extra.traces.platform_point);var t=f.data[i];"
               "return [t.x[0],t.y[0],t.z[0]];})(%d)")

    def rail(fid):
        return (f"(function(){{var r=document.querySelector('#wb-plot-{fid} .slider-rail-rect')"
                ".getBoundingClientRect();return [r.left, r.top, r.width, r.height];})()")

    def scroll(fid):
        return f"(document.getElementById('wb-{fid}').scrollIntoView(), true)"

    for _ in range(600):                  # every wait is bounded: the child must end
        if (yield "js", "!!(window.workbenchReport && window.workbenchReport.started)"):
            break
        yield "wait", 100
    seen["started_s"] = yield "js", "performance.now() / 1000"
    seen["webgl"] = yield "js", "!!document.createElement('canvas').getContext('webgl')"
    # scroll through the figures: each is plotted as it comes into view
    for fid in ids:
        yield "js", scroll(fid)
        for _ in range(600):
            if (yield "js", f"window.workbenchReport.plotted.indexOf('{fid}') >= 0 || "
                            f"window.workbenchReport.errors.length > 0"):
                break
            yield "wait", 100
    seen["ready_s"] = yield "js", "performance.now() / 1000"
    wb = yield "js", "window.workbenchReport"
    seen.update(ready=wb["ready"], errors=wb["errors"], plotted=wb["plotted"],
                timings=wb["timings"])
    # the robot: play, pause, then a click on the time slider
    yield "js", scroll("robot-0")
    yield "wait", 300
    seen["P_at_start"] = yield "js", P
    seen["frame_before_play"] = yield "js", f"{ST}.frame"
    if shots:
        yield "shot", "interactive-1-start.png"
    yield "js", ("document.querySelectorAll('#wb-plot-robot-0 .updatemenu-button')[0]"
                 ".dispatchEvent(new MouseEvent('click', {bubbles: true}))")
    yield "wait", 200
    seen["playing_after_click"] = yield "js", f"{ST}.playing"
    for _ in range(300):                  # 30 s at most: software WebGL on a busy machine
        seen["frame_after_play"] = yield "js", f"{ST}.frame"
        if seen["frame_after_play"] > 3:
            break
        yield "wait", 100
    yield "js", ("document.querySelectorAll('#wb-plot-robot-0 .updatemenu-button')[1]"
                 ".dispatchEvent(new MouseEvent('click', {bubbles: true}))")
    for _ in range(300):
        if not (yield "js", f"{ST}.playing"):
            break
        yield "wait", 100
    yield "wait", 300
    k = seen["frame_after_pause"] = yield "js", f"{ST}.frame"
    seen["P_after_pause"] = yield "js", P
    seen["P_of_frame_after_pause"] = yield "js", FRAME_P % k
    x, y, w, h = yield "js", rail("robot-0")
    yield "click", x + 0.7 * w, y + h / 2
    for _ in range(100):
        yield "wait", 100
        k2 = yield "js", f"{ST}.frame"
        if k2 != k and not (yield "js", f"{ST}.playing"):
            break
    yield "wait", 500
    seen["frame_after_slider"] = yield "js", f"{ST}.frame"
    seen["P_after_slider"] = yield "js", P
    seen["table_after_slider"] = yield "js", "document.getElementById('wb-now-robot-0').textContent"
    if shots:
        yield "shot", "interactive-2-slider.png"
        yield "js", scroll("workspace")
        yield "wait", 500
        yield "shot", "interactive-4-workspace.png"
    # the maps: the slice slider
    yield "js", scroll("maps")
    yield "wait", 300
    MAP = "window.workbenchReport.state['maps']"
    Z = "JSON.stringify(document.getElementById('wb-plot-maps').data[0].z)"
    seen["map_level_before"] = yield "js", f"{MAP}.level"
    z0 = yield "js", Z
    seen["map_hover_fields"] = yield "js", ("document.getElementById('wb-plot-maps').data[0]"
                                             ".customdata[0][0].length")
    x, y, w, h = yield "js", rail("maps")
    yield "click", x + 0.85 * w, y + h / 2
    for _ in range(100):
        yield "wait", 100
        if (yield "js", f"{MAP}.level") != seen["map_level_before"]:
            break
    yield "wait", 300
    seen["map_level_after"] = yield "js", f"{MAP}.level"
    seen["map_z_changed"] = (yield "js", Z) != z0
    if shots:
        # a hover over the middle of the first map shows its values
        r = yield "js", ("(function(){var r=document.querySelector('#wb-plot-maps .nsewdrag')"
                         ".getBoundingClientRect();return [r.left, r.top, r.width, r.height];})()")
        yield "move", r[0] + 0.55 * r[2], r[1] + 0.45 * r[3]
        yield "wait", 800
        yield "shot", "interactive-3-maps.png"
    return seen


def _child(html_file: str, out_file: str, shots: str | None) -> int:
    from PySide6.QtCore import QPoint, QPointF, Qt, QTimer, QUrl
    from PySide6.QtGui import QMouseEvent
    from PySide6.QtTest import QTest
    from PySide6.QtWebEngineCore import (QWebEnginePage, QWebEngineProfile,
                                         QWebEngineUrlRequestInterceptor)
    from PySide6.QtWebEngineWidgets import QWebEngineView
    from PySide6.QtWidgets import QApplication

    app = QApplication(["interactive-report-test"])
    seen: dict = {"console": [], "requests": []}

    class Interceptor(QWebEngineUrlRequestInterceptor):
        def interceptRequest(self, info):
            url = info.requestUrl().toString()
            seen["requests"].append(url)
            if not url.startswith(("file://", "data:", "blob:")):
                info.block(True)

    levels = {QWebEnginePage.JavaScriptConsoleMessageLevel.InfoMessageLevel: "info",
              QWebEnginePage.JavaScriptConsoleMessageLevel.WarningMessageLevel: "warning",
              QWebEnginePage.JavaScriptConsoleMessageLevel.ErrorMessageLevel: "error"}

    class Page(QWebEnginePage):
        def javaScriptConsoleMessage(self, level, message, line, source):
            seen["console"].append({"level": levels.get(level, str(level)), "message": message,
                                    "line": line, "source": source[-60:]})

    profile = QWebEngineProfile()            # off the record: no cache, no stored state
    interceptor = Interceptor()
    profile.setUrlRequestInterceptor(interceptor)
    view = QWebEngineView()
    page = Page(profile, view)
    view.setPage(page)
    view.resize(*((1400, 1000) if shots else (1100, 800)))   # fewer pixels: faster software GL
    view.show()
    t0 = time.perf_counter()
    gen = _scenario(bool(shots))

    def finish(extra=None):
        seen["elapsed_s"] = time.perf_counter() - t0
        if extra:
            seen.update(extra)
        Path(out_file).write_text(json.dumps(seen, indent=1), encoding="utf-8")
        app.quit()

    def step(value=None):
        try:
            cmd = gen.send(value)
        except StopIteration as stop:
            finish(stop.value)
            return
        except Exception as exc:             # report, do not hang
            finish({"scenario_error": f"{type(exc).__name__}: {exc}"})
            return
        seen["last_command"] = [str(c)[:200] for c in cmd]
        if cmd[0] == "js":
            code = ("(function(){try{return JSON.stringify({v: (%s)});}catch(e){"
                    "return JSON.stringify({error: String(e)});}})()" % cmd[1])
            page.runJavaScript(code, 0, lambda s: _got(s, cmd[1]))
        elif cmd[0] == "wait":
            QTimer.singleShot(int(cmd[1]), step)
        elif cmd[0] in ("click", "move"):
            target = view.focusProxy() or view
            pos = QPoint(int(cmd[1]), int(cmd[2]))
            if cmd[0] == "click":
                QTest.mouseClick(target, Qt.MouseButton.LeftButton,
                                 Qt.KeyboardModifier.NoModifier, pos)
            else:
                QTest.mouseMove(target, pos)
                ev = QMouseEvent(QMouseEvent.Type.MouseMove, QPointF(pos), QPointF(pos),
                                 Qt.MouseButton.NoButton, Qt.MouseButton.NoButton,
                                 Qt.KeyboardModifier.NoModifier)
                app.sendEvent(target, ev)
            QTimer.singleShot(50, step)
        elif cmd[0] == "shot":      # let the compositor deliver the scrolled page first
            QTimer.singleShot(2500, lambda: (view.grab().save(str(Path(shots) / cmd[1])),
                                             QTimer.singleShot(0, step)))

    def _got(s, code):
        r = json.loads(s) if s else {"error": "no result"}
        if "error" in r:
            finish({"scenario_error": f"{r['error']} in {code[:200]}"})
            return
        step(r.get("v"))

    def loaded(ok):
        seen["load_finished_s"] = time.perf_counter() - t0
        seen["loaded"] = bool(ok)
        step()

    page.loadFinished.connect(loaded)
    QTimer.singleShot(140_000, lambda: finish({"scenario_error": "timed out"}))
    page.load(QUrl.fromLocalFile(os.path.abspath(html_file)))
    app.exec()
    return 0


if __name__ == "__main__":
    sys.exit(_child(sys.argv[1], sys.argv[2], sys.argv[3] if len(sys.argv) > 3 else None))
