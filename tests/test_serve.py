"""``workbench serve``: the shared world over the network.

Every test starts the real command in a child process (``workbench serve STUDY --port 0``),
talks to it as the page does (``tests/serve_client.py``: viser's wire protocol) and kills it in
a ``finally``; every wait has a timeout. The numbers a client reads back are compared with the
model computed here, independently of the server (``robot.inverse_kinematics``, the
trajectory's own plan) and with the ``workbench ik`` command.

* the page and what is refused over HTTP (other paths, ``..``);
* a drag gives the pose and q of ``workbench ik`` at that pose (1e-12), every client sees it,
  20 clients at once; a client that takes its own pose moves alone;
* 1000 random and malformed messages: the server still answers a valid client exactly, and
  the fuzzing client's connection is still open;
* a non-loopback bind (this machine's own address): no token or a wrong one, 403; a view-only
  token watches but cannot move anything; the control token moves;
* a client that disconnects mid-drag; SIGTERM: exit 3, no child left;
* the toggles' surfaces arrive, the trajectory plays along the study's path;
* the process never loads Qt.
"""

from __future__ import annotations

import json
import os
import random
import signal
import socket
import subprocess
import sys
import time
import urllib.error
import urllib.request
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).parent))
from serve_client import Client  # noqa: E402

STUDY = ROOT / "studies" / "paper-comparison.toml"
WB = [sys.executable, "-m", "workbench"]


class Server:
    """``workbench serve`` in a child process; its URLs and its log."""

    def __init__(self, *args, study=STUDY, tmp=None):
        self.log_path = Path(tmp or "/tmp") / f"serve-{os.getpid()}-{time.monotonic_ns()}.log"
        self.err = open(self.log_path, "w")
        self.proc = subprocess.Popen(WB + ["serve", str(study), "--port", "0", *args],
                                     stdout=subprocess.PIPE, stderr=self.err, text=True,
                                     cwd=ROOT)
        self.urls = []
        end = time.monotonic() + 90
        host = args[args.index("--host") + 1] if "--host" in args else "127.0.0.1"
        n = 2 if "--token" in args or not _loopback(host) else 1
        while len(self.urls) < n:
            if time.monotonic() > end or self.proc.poll() is not None:
                self.kill()
                raise RuntimeError(f"serve did not start: {self.log()}")
            line = self.proc.stdout.readline()
            if line:
                self.urls.append(line.strip())

    def ws(self, which=0, token=True):
        u = self.urls[which].replace("http://", "ws://")
        return u if token else u.split("?")[0]

    def log(self) -> str:
        if not self.err.closed:
            self.err.flush()
        return self.log_path.read_text(encoding="utf-8", errors="replace")

    def wait_log(self, text, timeout=20.0):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if text in self.log():
                return True
            time.sleep(0.05)
        raise AssertionError(f"{text!r} not in the log:\n{self.log()[-3000:]}")

    def kill(self):
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(10)
        self.proc.stdout.close()
        self.err.close()


def _get(url) -> bytes:
    with urllib.request.urlopen(url, timeout=10) as r:
        return r.read()


def _status(url) -> int:
    try:
        with urllib.request.urlopen(url, timeout=10) as r:
            return r.status
    except urllib.error.HTTPError as exc:
        exc.close()
        return exc.code


def _loopback(host):
    return host.startswith("127.") or host in ("localhost", "::1")


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    s = Server(tmp=tmp_path_factory.mktemp("serve"))
    try:
        yield s
    finally:
        s.kill()


@pytest.fixture(scope="module")
def robots():
    from workbench.robots import load_robot
    return {"orthoglide": load_robot("orthoglide"), "prrr-2prpar": load_robot("1prrr-2prpar")}


def _ik_cli(robot, P):
    p = subprocess.run(WB + ["ik", robot, *(repr(float(x)) for x in P)], capture_output=True,
                       text=True, timeout=60, cwd=ROOT)
    assert p.returncode == 0, p.stderr
    return json.loads(p.stdout)


def _at(P):
    return lambda c: (e := c.exact()) is not None and np.allclose(e["P"], P, rtol=0,
                                                                   atol=1e-15) and e


def _connected(url, n=1):
    cs = []
    try:
        for _ in range(n):
            c = Client(url)
            cs.append(c)
        for c in cs:
            c.wait(lambda c: c.ready(), 30)
        return cs
    except BaseException:
        for c in cs:
            c.close()
        raise


# --- HTTP ---------------------------------------------------------------------------------------
def test_page_is_viser_client_and_nothing_else_is_served(server):
    import viser

    url = server.urls[0]
    page = _get(url)
    built = (Path(viser.__file__).parent / "client" / "build" / "index.html").read_bytes()
    assert page == built
    for bad in ("index.js", "../pyproject.toml", "%2e%2e/%2e%2e/etc/passwd", "assets/x.jpg",
                "results.json"):
        assert _status(url + bad) == 404, bad


# --- the model ----------------------------------------------------------------------------------
def test_a_drag_gives_the_pose_and_q_of_workbench_ik(server, robots):
    c, d = _connected(server.ws(), 2)
    try:
        P = np.array([0.0213, -0.0131, 0.0087])
        c.drag_handle(P, "start")
        c.drag_handle(P + [0.001, 0, 0])
        P = P + [0.002, 0.001, 0.0]
        c.drag_handle(P, "end")
        for client in (c, d):                      # the dragging one and a watcher
            e = client.wait(_at(P), 20)
            for r in e["robots"]:
                assert r["P"] == e["P"]
                ref = _ik_cli({"orthoglide": "orthoglide",
                               "prrr-2prpar": "1prrr-2prpar"}[r["key"]], r["P"])
                np.testing.assert_allclose(r["q"], ref["q"], rtol=1e-12, atol=0)
                assert r["condition_number"] == pytest.approx(ref["condition_number"],
                                                              rel=1e-12)
                q = robots[r["key"]].inverse_kinematics(np.array([r["P"]]))
                np.testing.assert_allclose(r["q"], q[0].data, rtol=1e-12, atol=0)
        # once the drag ended, the exact distance to the nearest singularity (the analysis'
        # ray search) replaces the drag's estimate, as in the desktop window
        from workbench.analysis.singularities import distance_to_singularity
        e = c.wait(lambda c: (e := c.exact()) and all(r["distance_method"] == "exact"
                                                      for r in e["robots"]) and e, 30)
        for r in e["robots"]:
            dist = distance_to_singularity(robots[r["key"]], np.array([r["P"]]))[0][0]
            assert r["distance_to_singularity"] == pytest.approx(float(dist), rel=1e-12)
        server.wait_log("moved the platform handle of the shared view")
    finally:
        c.close()
        d.close()


def test_a_pose_beyond_the_workspace_is_clamped_on_the_way(server, robots):
    (c,) = _connected(server.ws())
    try:
        c.drag_handle([0.0, 0.0, 0.0], "start")
        c.wait(_at([0.0, 0.0, 0.0]), 20)
        c.drag_handle([0.5, 0.0, 0.0], "end")           # far outside both workspaces
        e = c.wait(lambda c: (e := c.exact()) and e["P"][0] > 0.01 and e, 20)
        x = e["P"][0]
        assert 0.03 < x < 0.5
        from workbench.gui.state import feasible
        for r in robots.values():           # accepted there, refused just beyond
            assert feasible(r, np.array([[x, 0, 0]]))[0]
        assert not all(feasible(r, np.array([[x + 1e-4, 0, 0]]))[0] for r in robots.values())
    finally:
        c.close()


def test_dragging_a_leg_moves_the_platform_so_that_the_grabbed_point_follows(server, robots):
    from workbench.gui.state import robot_drawing

    (c,) = _connected(server.ws())
    try:
        c.drag_handle([0.0, 0.0, 0.0], "start")
        c.drag_handle([0.0, 0.0, 0.0], "end")
        c.wait(_at([0.0, 0.0, 0.0]), 20)
        r = robots["orthoglide"]
        th = r.joint_coordinates(np.zeros((1, 3)))[0][0]
        a, b = robot_drawing(r, th).segments[0]
        X0 = 0.5 * (a + b)
        T = X0 + np.array([0.012, -0.008, 0.0])      # in the plane facing the camera (+z)

        def msg(phase, end):
            return {"type": "SceneNodeDragMessage", "phase": phase,
                    "name": "/robots/orthoglide/legs", "instance_index": None,
                    "start_position": [float(x) for x in X0], "start_screen_pos": [0.5, 0.5],
                    "end_position": [float(x) for x in end], "end_screen_pos": [0.5, 0.5],
                    "button": "left", "modifier": None, "owner": ""}
        c.send(msg("start", X0))
        c.send(msg("update", T))
        c.send(msg("end", T))
        e = c.wait(lambda c: (e := c.exact()) and e["P"] != [0.0, 0.0, 0.0] and e, 20)
        server.wait_log("moved a body of the shared view")
        time.sleep(0.3)
        e = c.exact()
        P = np.array(e["P"])
        th = r.joint_coordinates(P[None])[0][0]
        a, b = robot_drawing(r, th).segments[0]
        np.testing.assert_allclose(0.5 * (a + b), T, atol=2e-4)   # damped Gauss-Newton
        q = r.inverse_kinematics(P[None])[0].data
        np.testing.assert_allclose(e["robots"][0]["q"], q, rtol=1e-12, atol=0)
    finally:
        c.close()


def test_twenty_clients_see_one_drag(server):
    cs = _connected(server.ws(), 20)
    try:
        P = [-0.0123, 0.0234, -0.0111]
        cs[7].drag_handle(P, "start")
        cs[7].drag_handle(P, "end")
        for c in cs:
            c.wait(_at(P), 30)
    finally:
        for c in cs:
            c.close()


def test_own_pose_moves_alone(server):
    a, b = _connected(server.ws(), 2)
    try:
        P0 = [0.005, 0.005, 0.005]
        a.drag_handle(P0, "end")
        b.wait(_at(P0), 20)
        a.set_value("View", "my own pose")
        e = a.wait(lambda c: (e := c.exact()) and e["view"] == "own" and e, 20)
        assert e["P"] == P0
        owner = a.wait(lambda c: next((n["owner"] for k, n in c.nodes.items()
                                       if k == "/handle" and n.get("owner")), None), 20)
        P1 = [-0.02, 0.01, 0.0]
        a.drag_handle(P1, "end", owner=owner)
        a.wait(_at(P1), 20)
        time.sleep(0.5)
        assert b.exact()["P"] == P0 and b.exact()["view"] == "shared"
        a.set_value("View", "shared")
        a.wait(lambda c: (e := c.exact()) and e["view"] == "shared" and e["P"] == P0, 20)
    finally:
        a.close()
        b.close()


def test_toggles_and_playback(server):
    from workbench.analysis.trajectory import plan
    from workbench.studies.study import load_study

    (c,) = _connected(server.ws())
    try:
        server.wait_log("surfaces of 1PRRR+2PRPaR", 60)
        c.set_value("Workspace", True)
        c.set_value("ψ-cube", True)
        c.set_value("Singularity surface det A = 0", True)
        for key in ("orthoglide", "prrr-2prpar"):
            for what in ("workspace", "cube", "singular"):
                c.wait(lambda c: f"/extras/{key}/{what}" in c.nodes, 30)
        server.wait_log("turned the singularity surface on")
        tr = plan(load_study(STUDY).settings("trajectory"))
        c.set_value("Time (s)", 0.3)
        P = [float(np.interp(0.3, tr.t, tr.x[:, k])) for k in range(3)]
        c.wait(lambda c: (e := c.exact()) and np.allclose(e["P"], P, rtol=0, atol=1e-12)
               and e, 20)
        c.send({"type": "GuiUpdateMessage", "uuid": c.widget("Play (¼ speed)"),
                "updates": {"value": True}})
        seen = set()
        end = time.monotonic() + 20
        while time.monotonic() < end and len(seen) < 4:
            e = c.exact()
            seen.add(tuple(e["P"]))
            time.sleep(0.05)
        assert len(seen) >= 4                         # the pose moves
        for p in seen:                                # along the study's path
            k = np.argmin(np.linalg.norm(tr.x - np.array(p), axis=1))
            assert np.linalg.norm(tr.x[k] - p) < 2e-3
        server.wait_log("played the trajectory")
        for label in ("Workspace", "ψ-cube", "Singularity surface det A = 0"):
            c.set_value(label, False)
    finally:
        c.close()


# --- hostile input ----------------------------------------------------------------------------------
def _fuzz_messages(rng: random.Random, uuids: list[str], n: int) -> list:
    """``n`` random and malformed messages, each of a category; returns [(category, bytes)]."""
    import msgspec

    enc = msgspec.msgpack.encode
    valid = {"type": "TransformControlsUpdateMessage", "name": "/handle",
             "wxyz": [1.0, 0, 0, 0], "position": [0.0, 0.0, 0.0], "owner": ""}
    kinds = ["ShareUrlRequest", "FileTransferStartUpload", "GetRenderResponseMessage",
             "RunJavascriptMessage", "GuiModalMessage", "ResetGuiMessage", "x" * 500, "", 7]

    def rand_value(depth=0):
        r = rng.random()
        if depth > 3 or r < 0.2:
            return rng.choice([None, True, 1, -1, 2 ** 63 - 1, -2 ** 63, 1e308, float("nan"),
                               float("inf"), "", "a" * rng.randint(0, 300), "\x00\x1b"])
        if r < 0.5:
            return [rand_value(depth + 1) for _ in range(rng.randint(0, 6))]
        return {rng.randint(-9, 9) if rng.random() < 0.1 else f"k{rng.randint(0, 9)}":
                rand_value(depth + 1) for _ in range(rng.randint(0, 5))}

    out = []
    for i in range(n):
        cat = i % 10
        if cat == 0:                          # bytes that are not msgpack, or truncated
            b = bytes(rng.getrandbits(8) for _ in range(rng.randint(0, 64)))
            out.append(("random bytes", b))
        elif cat == 1:
            out.append(("truncated msgpack", enc(valid)[:rng.randint(1, 40)]))
        elif cat == 2:                        # types the page never sends, or not strings
            out.append(("forbidden type", enc({"type": rng.choice(kinds), "x": 1})))
        elif cat == 3:                        # a valid type with a field of another type
            m = dict(valid)
            m[rng.choice(["position", "wxyz", "name"])] = rand_value()
            out.append(("wrong field type", enc(m)))
        elif cat == 4:                        # out of range: NaN, inf, far away, not unit
            m = dict(valid)
            m["position"] = rng.choice([[float("nan"), 0, 0], [1e300, 0, 0], [0, 0, float("inf")],
                                        [3.0, 0, 0], [0, 0]])
            if rng.random() < 0.3:
                m["wxyz"] = [2.0, 0, 0, 0]
            out.append(("out of range", enc(m)))
        elif cat == 5:                        # a widget property other than its value
            out.append(("gui property", enc({"type": "GuiUpdateMessage",
                                             "uuid": rng.choice(uuids),
                                             "updates": {rng.choice(["disabled", "max",
                                                                     "options", "label"]): 1e9}})))
        elif cat == 6:                        # a widget value of any kind
            out.append(("gui value", enc({"type": "GuiUpdateMessage", "uuid": rng.choice(uuids),
                                          "updates": {"value": rand_value()}})))
        elif cat == 7:                        # deep nesting, extra fields, huge frames
            r = rng.random()
            if r < 0.3:
                b = b"\x91" * 10000 + b"\xc0"
            elif r < 0.6:
                m = dict(valid, extra=rand_value())
                b = enc(m)
            else:
                b = enc({"type": "ViewerCameraMessage", "pad": "x" * 40000})
            out.append(("nested, extra or large", b))
        elif cat == 8:                        # a random map
            out.append(("random map", enc(rand_value() if rng.random() < 0.3 else
                                          {"type": "SceneNodeDragMessage", **{
                                              f"k{j}": rand_value() for j in range(4)}})))
        else:                                 # text frames
            out.append(("text frame", "".join(chr(rng.randint(1, 0x2FF)) for _ in range(20))))
    return out


def test_fuzz_1000_messages_then_a_valid_client_is_answered_exactly(tmp_path, robots):
    s = Server(tmp=tmp_path)
    try:
        (good,) = _connected(s.ws())
        (bad,) = _connected(s.ws())
        uuids = [u for u, g in bad.gui.items() if "label" in g] or ["nope"]
        rng = random.Random(28)
        msgs = _fuzz_messages(rng, uuids, 1000)
        cats = {c for c, _ in msgs}
        assert len(cats) == 10
        for _cat, raw in msgs:
            bad.send(raw)
            time.sleep(0.001)
        P = [0.0111, -0.0222, 0.0133]
        good.drag_handle(P, "start")
        good.drag_handle(P, "end")
        e = good.wait(_at(P), 30)
        for r in e["robots"]:
            q = robots[r["key"]].inverse_kinematics(np.array([P]))
            np.testing.assert_allclose(r["q"], q[0].data, rtol=1e-12, atol=0)
        # the fuzzing client was dropped message by message, not disconnected
        assert bad.closed is None
        bad.wait(_at(P), 30)
        bad.close()                           # its last count is logged as it leaves
        import re
        end = time.monotonic() + 20
        while True:
            log = s.log()
            n = sum(int(k) for k in re.findall(r"dropped (\d+) messages?", log))
            if n >= 700 or time.monotonic() > end:
                break
            time.sleep(0.1)
        assert n >= 700, log[-3000:]          # the rest were valid (a widget's value, ...)
        assert "not msgpack" in log and "Traceback" not in log
        assert "client 0: refused" not in log  # nothing of the fuzzer's is taken for client 0
        assert s.proc.poll() is None
    finally:
        for c in ("good", "bad"):
            if c in locals():
                locals()[c].close()
        s.kill()


def test_rate_limit_drops_a_flood_without_closing(server):
    (c,) = _connected(server.ws())
    try:
        for _ in range(3000):
            c.camera()
        P = [0.004, -0.003, 0.002]
        time.sleep(2.5)                            # the bucket refills
        c.drag_handle(P, "end")
        c.wait(_at(P), 30)
        server.wait_log("over the rate limit")
        assert c.closed is None
    finally:
        c.close()


def _host_address() -> str | None:
    """A non-loopback address of this machine (``hostname -I``), or None."""
    try:
        out = subprocess.run(["hostname", "-I"], capture_output=True, text=True, timeout=10).stdout
    except (OSError, subprocess.SubprocessError):
        out = ""
    for a in out.split():
        if "." in a and not a.startswith("127."):
            return a
    try:      # no hostname -I: the address the default route would use (no packet is sent)
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sk:
            sk.connect(("10.255.255.255", 1))
            a = sk.getsockname()[0]
        return None if a.startswith("127.") else a
    except OSError:
        return None


def test_non_loopback_bind_needs_the_token_and_a_viewer_moves_nothing(tmp_path):
    host = _host_address()
    assert host is not None, "this machine has no non-loopback address to bind to"
    s = Server("--host", host, tmp=tmp_path)
    try:
        control, view = s.urls
        assert f"http://{host}:" in control and "?token=" in control and control != view
        base = control.split("?")[0]
        for url in (base, base + "?token=wrong-token-aaaaaaaa"):
            assert _status(url) == 403
        from websockets.exceptions import InvalidStatus
        for url in (s.ws(token=False), s.ws(token=False) + "?token=wrong-token-aaaaaaaa"):
            with pytest.raises(InvalidStatus) as exc:
                Client(url)
            assert exc.value.response.status_code == 403
        s.wait_log("websocket without a valid token")
        # the page sets the token as a cookie for its websocket
        with urllib.request.urlopen(control, timeout=10) as r:
            cookie = r.headers["Set-Cookie"]
        assert "HttpOnly" in cookie and "SameSite=Strict" in cookie
        (c,) = _connected(s.ws(0))
        (v,) = _connected(s.ws(1))
        P0 = c.exact()["P"]
        v.drag_handle([0.02, 0.02, 0.02], "start")
        v.drag_handle([0.02, 0.02, 0.02], "end")
        v.set_value("View", "my own pose")
        s.wait_log("from a view-only client")
        time.sleep(0.5)
        assert c.exact()["P"] == P0 and v.exact()["P"] == P0 and v.exact()["view"] == "shared"
        P = [0.012, 0.0, -0.01]
        c.drag_handle(P, "end")
        v.wait(_at(P), 20)
        log = s.log()
        assert "(view)" in log and "(control)" in log
    finally:
        for n in ("c", "v"):
            if n in locals():
                locals()[n].close()
        s.kill()


def test_token_flags_are_checked(tmp_path):
    for args, text in ((["--token", "short"], "16 to 128 characters"),
                       (["--port", "70000"], "[0, 65535]"),
                       (["--host", "a b"], "host")):
        p = subprocess.run(WB + ["serve", str(STUDY), *args], capture_output=True, text=True,
                           timeout=60, cwd=ROOT)
        assert p.returncode == 2 and text in p.stderr and "Traceback" not in p.stderr, p.stderr
    p = subprocess.run(WB + ["serve", str(tmp_path / "missing.toml")], capture_output=True,
                       text=True, timeout=60, cwd=ROOT)
    assert p.returncode == 2 and len(p.stderr.strip().splitlines()) == 1


# --- robustness ---------------------------------------------------------------------------------
def test_disconnect_mid_drag_then_another_client_drags(tmp_path):
    s = Server(tmp=tmp_path)
    try:
        a, b = _connected(s.ws(), 2)
        P = [0.01, 0.0, 0.0]
        a.drag_handle(P, "start")
        a.drag_handle([0.012, 0.0, 0.0])
        b.wait(_at([0.012, 0.0, 0.0]), 20)
        a.ws.socket.shutdown(socket.SHUT_RDWR)      # gone without a close frame
        a.ws.socket.close()
        s.wait_log("disconnected mid-drag")
        P = [-0.01, 0.005, 0.0]
        b.drag_handle(P, "start")
        b.drag_handle(P, "end")
        b.wait(_at(P), 20)
        (c,) = _connected(s.ws())                   # a newcomer sees the same pose
        assert c.exact()["P"] == P
        c.close()
        b.close()
    finally:
        s.kill()


def _children(pid: int) -> list[int]:
    out = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                stat = (d / "stat").read_text()
            except OSError:
                continue
            if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
                out.append(int(d.name))
    return out


def test_sigterm_exits_3_with_no_child_left_and_no_qt(tmp_path):
    s = Server(tmp=tmp_path)
    try:
        cs = _connected(s.ws(), 3)
        maps = Path(f"/proc/{s.proc.pid}/maps").read_text()
        assert "libQt6" not in maps and "PySide6" not in maps
        kids = _children(s.proc.pid)
        s.proc.send_signal(signal.SIGTERM)
        assert s.proc.wait(20) == 3
        for c in cs:
            c.wait(lambda c: c.closed is not None, 10)
        for k in kids:
            assert not Path(f"/proc/{k}").exists() or \
                "Z" in (Path(f"/proc/{k}") / "stat").read_text().split(")")[1][:3]
        log = s.log()
        assert "stopping (signal)" in log and "stopped" in log and "Traceback" not in log
        assert log.count("connected from") == 3
    finally:
        s.kill()


# --- a real browser -------------------------------------------------------------------------------
def browse(url, shot=None, drag=True, timeout=170):
    """``tests/serve_browser.py`` in a child process (QtWebEngine, offscreen: with an X display
    Chromium's GPU process picks GLX on Mesa's software rasterizer and dies, see
    test_interactive_report.py); what it saw."""
    out = Path(str(shot or f"/tmp/serve-browser-{os.getpid()}") + ".json")
    env = dict(os.environ, QT_QPA_PLATFORM="offscreen", QTWEBENGINE_DISABLE_SANDBOX="1",
               QTWEBENGINE_CHROMIUM_FLAGS="--ignore-gpu-blocklist")
    for k in ("DISPLAY", "WAYLAND_DISPLAY", "XAUTHORITY"):
        env.pop(k, None)
    cmd = [sys.executable, str(Path(__file__).parent / "serve_browser.py"), url, str(out)]
    cmd += ([str(shot)] if shot else []) + (["--drag"] if drag else [])
    p = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=timeout)
    assert p.returncode == 0, p.stderr[-3000:]
    return json.loads(out.read_text(encoding="utf-8"))


def test_browser_drags_the_handle_and_reads_back_the_pose_and_q_of_workbench_ik(tmp_path):
    """The page from `serve` in QtWebEngine: real mouse events on the x arrow of the handle
    (Chromium's own pointer events drive the gizmo's drag code, which sends the messages);
    the pose and q read back from the page equal `workbench ik` at that pose."""
    s = Server(tmp=tmp_path)
    try:
        seen = browse(s.urls[0])
        assert "scenario_error" not in seen, seen.get("scenario_error")
        assert seen["webgl"] and seen["exact_before"] is not None
        base = s.urls[0].rstrip("/")
        assert seen["requests"] and all(u.startswith((base, base.replace("http", "ws"),
                                                      "data:", "blob:"))
                                        for u in seen["requests"]), seen["requests"]
        before, after = seen["exact_before"], seen["exact_after"]
        P0, P = np.array(before["P"]), np.array(after["P"])
        assert P[0] - P0[0] > 1e-3, (seen["press"], P0, P)   # moved along +x ...
        np.testing.assert_allclose(P[1:], P0[1:], rtol=0, atol=1e-9)   # ... only
        names = {"orthoglide": "orthoglide", "prrr-2prpar": "1prrr-2prpar"}
        for r in after["robots"]:
            assert r["P"] == after["P"]
            ref = _ik_cli(names[r["key"]], r["P"])
            np.testing.assert_allclose(r["q"], ref["q"], rtol=1e-12, atol=0)
        s.wait_log("moved the platform handle of the shared view")
    finally:
        s.kill()


# --- in-process parts ---------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["orthoglide", "1prrr-2prpar", "2prrr-1prpar", "3prrr",
                                  "linear-delta"])
def test_served_bodies_are_the_report_solids(name):
    """The served meshes' batched builder gives the interactive report's solids."""
    from workbench.reporting.interactive import robot_solids
    from workbench.robots import load_robot
    from workbench.serve.world import solids

    r = load_robot(name)
    rng = np.random.default_rng(5)
    P = rng.uniform(-0.03, 0.03, (6, 3))
    theta, ok = r.joint_coordinates(P)
    assert ok.any()
    for th in theta[ok]:
        ref = robot_solids(r, th[None], "#123456")["vertices"][0]
        np.testing.assert_allclose(solids(r, th), ref, rtol=0, atol=1e-12)


def test_message_check_accepts_what_the_page_sends_and_nothing_else():
    import msgspec

    from workbench.serve.messages import Refused, check

    enc = msgspec.msgpack.encode
    cam = {"type": "ViewerCameraMessage", "wxyz": [1.0, 0, 0, 0], "position": [1, 2, 3],
           "fov": 0.9, "near": 0.01, "far": 100.0, "image_height": 600, "image_width": 800,
           "look_at": [0, 0, 0], "up_direction": [0, 0, 1]}
    assert check(enc(cam), "view")["position"] == [1.0, 2.0, 3.0]
    drag = {"type": "SceneNodeDragMessage", "phase": "update", "name": "/robots/a/legs",
            "instance_index": None, "start_position": [0, 0, 0], "start_screen_pos": [0.5, 0.5],
            "end_position": [0.1, 0, 0], "end_screen_pos": [0.6, 0.5], "button": "left",
            "modifier": None, "owner": ""}
    assert check(enc(drag), "control")["end_position"] == [0.1, 0.0, 0.0]
    widgets = {"u1": ("choice", ("a", "b")), "u2": ("number", 0.0, 1.0), "u3": ("button",)}
    assert check(enc({"type": "GuiUpdateMessage", "uuid": "u1", "updates": {"value": "b"}}),
                 "control", widgets)["updates"] == {"value": "b"}
    bad = [(enc(drag), "view", "view-only"),
           (enc(dict(cam, type="ShareUrlRequest")), "control", "not accepted"),
           (enc(dict(cam, fov=float("nan"))), "control", "finite"),
           (enc(dict(cam, wxyz=[1.2, 0, 0, 0])), "control", "unit quaternion"),
           (enc(dict(cam, extra=1)), "control", "unexpected field"),
           (enc({k: v for k, v in cam.items() if k != "fov"}), "control", "missing"),
           (enc(dict(drag, phase="sideways")), "control", "expected one of"),
           (enc({"type": "GuiUpdateMessage", "uuid": "u1", "updates": {"value": "c"}}),
            "control", "offered choices"),
           (enc({"type": "GuiUpdateMessage", "uuid": "u2", "updates": {"value": 2.0}}),
            "control", "[0, 1]"),
           (enc({"type": "GuiUpdateMessage", "uuid": "u3", "updates": {"value": False}}),
            "control", "button"),
           (enc({"type": "GuiUpdateMessage", "uuid": "zz", "updates": {"value": 1}}),
            "control", "not a widget"),
           (enc({"type": "GuiUpdateMessage", "uuid": "u2", "updates": {"max": 9}}),
            "control", "only a widget's value"),
           (b"\xc1", "control", "not msgpack"), ("text", "control", "text frame"),
           (b"\x00" * 20000, "control", "bytes")]
    for raw, role, why in bad:
        with pytest.raises(Refused, match=__import__("re").escape(why)):
            check(raw, role, widgets)


def test_browser_with_a_token_connects_through_the_cookie_its_page_set(tmp_path):
    """On this machine's non-loopback address: the page opened with the view-only URL sets
    the token as a cookie, and the page's own websocket (whose URL has no token) is accepted
    as a viewer through it."""
    host = _host_address()
    assert host is not None, "this machine has no non-loopback address to bind to"
    s = Server("--host", host, tmp=tmp_path)
    try:
        seen = browse(s.urls[1], drag=False)
        assert "scenario_error" not in seen, seen.get("scenario_error")
        assert seen["exact_before"] is not None
        ws = [u for u in seen["requests"] if u.startswith("ws://")]
        assert ws and all("token" not in u for u in ws)
        s.wait_log("(view)")
        assert "refused 192" not in s.log() and "refused 127" not in s.log()
    finally:
        s.kill()


def test_user_strings_are_escaped_in_the_served_panel(tmp_path):
    evil = "<script>alert(1)</script> & <b>x</b>"
    study = tmp_path / "evil.toml"
    study.write_text(
        'schema_version = 1\nname = "evil"\n[[robots]]\nkey = "og"\nrobot = "orthoglide"\n'
        f'overrides = {{ name = {json.dumps(evil)} }}\n'
        f'[report]\ntitle = {json.dumps(evil)}\n', encoding="utf-8")
    s = Server("--no-surfaces", study=study, tmp=tmp_path)
    try:
        (c,) = _connected(s.ws())
        e = c.exact()
        assert e["robots"][0]["name"] == evil             # the text, exactly
        texts = [g.get("content", "") for g in c.gui.values() if isinstance(g.get("content"), str)]
        assert texts and not any("<script>alert" in t or "<b>x</b>" in t for t in texts)
        assert any("&lt;script&gt;alert(1)&lt;/script&gt; &amp; &lt;b&gt;x&lt;/b&gt;" in t
                   for t in texts)
        c.close()
    finally:
        s.kill()
