"""The shared world of ``workbench serve``: a study's robots live in a viser scene.

Every number comes from the same Python model as the desktop workbench: each pose is moved and
clamped by :class:`workbench.gui.state.Manipulator` (the Qt-free state class of the desktop
window), and each robot's q, J_h, κ, ψ, distance to the nearest singularity, warnings and way
out come from its :func:`~workbench.gui.state.pose_status` and
:func:`~workbench.gui.state.escape_direction`; the bodies are drawn by
:func:`workbench.reporting.interactive.robot_solids` (the interactive report's solids) from
``robot.body_frames``.

* A :class:`Session` owns a pose (a :class:`Manipulator`) and the scene nodes showing it: the
  *shared* session lives in the server's scene, which every client sees; a client that takes
  its own pose gets a session in its own scene (viser's client-scoped nodes of the same names
  shadow the shared ones for that client only), until it joins the shared view again.
* Each client has its own panel (:class:`ClientView`): which view it follows, the robots'
  status, the controls. Controls act on the client's session: dragging the yellow handle (a
  transform gizmo) or any body moves the platform through the inverse kinematics of every
  shown robot; the robots dropdown overlays them (one pose for all) or shows one robot alone
  (its own limits); the trajectory plays; the workspace, the ψ-cube and the singularity
  surface det A = 0 are toggles.
* All model work runs on one worker thread (:class:`Pump`), never on viser's event loop: a
  drag message only posts a job, and a newer drag of the same session replaces a job not yet
  started, so a fast drag never queues up. The jobs update the scene and the panels, then flush
  viser's send buffer (no 1/60 s batching window on a drag).
* Clients are identified through the gate (:mod:`workbench.serve.gate`): a connection the gate
  did not open is closed; a viewer gets a panel without controls and no handle.

Every value from a client is checked again here (finite, within the box the robots can reach,
one of the offered choices); an invalid one is dropped with a log line and the widget is set
back.
"""

from __future__ import annotations

import html
import json
import math
import threading
import time
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from workbench.gui.state import (LIMIT, OK, WARN, BodyDrag, Manipulator, escape_direction,
                                 robot_drawing)

#: poses a client may ask for lie within this distance of the origin (m)
MAX_REACH = 2.0
#: playback frames a second
FPS = 30.0
#: what the status says of each warning level
LEVEL_WORDS = {OK: "ok", WARN: "warning", LIMIT: "limit"}
#: the initial camera (m): position, look-at point, vertical field of view (rad)
CAMERA_POSITION = (0.75, -0.95, 0.55)
CAMERA_LOOK_AT = (0.0, 0.0, 0.0)
CAMERA_FOV = math.radians(50.0)
#: the handle's size (m)
HANDLE_SCALE = 0.12


def _rgb(hex_colour: str) -> tuple[int, int, int]:
    return tuple(int(hex_colour[k:k + 2], 16) for k in (1, 3, 5))


def _mm(v) -> str:
    return ", ".join(f"{1e3 * float(x):.2f}" for x in np.atleast_1d(v))


# --- the worker ----------------------------------------------------------------------------------
class Pump(threading.Thread):
    """One thread that runs the world's jobs in order.

    :meth:`post` with ``coalesce=True`` replaces the newest pending job of the same key when
    it is a coalescing one with no other job of that key after it (a drag update superseding
    one not yet started). A job's exception is logged, never raised.
    """

    def __init__(self, log):
        super().__init__(name="workbench-serve-world", daemon=True)
        self.log = log
        self._jobs: deque = deque()
        self._cv = threading.Condition()
        self._stop = False
        self.busy = 0.0

    def post(self, key, fn, coalesce: bool = False) -> None:
        with self._cv:
            if coalesce:
                for job in reversed(self._jobs):
                    if job[0] == key:
                        if job[2]:
                            job[1] = fn
                            return
                        break
            self._jobs.append([key, fn, coalesce])
            self._cv.notify()

    def run(self):
        while True:
            with self._cv:
                while not self._jobs and not self._stop:
                    self._cv.wait()
                if self._stop:
                    return
                _key, fn, _c = self._jobs.popleft()
            t = time.perf_counter()
            try:
                fn()
            except Exception as exc:  # noqa: BLE001 - a failing job must not end the world
                self.log(f"error: {type(exc).__name__}: {exc}")
            self.busy += time.perf_counter() - t

    def stop(self):
        with self._cv:
            self._stop = True
            self._cv.notify()

    def drain(self, timeout: float = 10.0) -> bool:
        """Wait until no job is pending (tests)."""
        done = threading.Event()
        self.post(object(), done.set)
        return done.wait(timeout)


# --- the scene of one robot ------------------------------------------------------------------------
@dataclass
class _Parts:
    """How :func:`robot_solids`' one mesh splits into the drawn meshes of one robot."""

    names: list          # mesh name suffixes: "legs" (sliders and links), "platform"
    vertices: list       # vertex indices of each mesh
    faces: list          # faces of each mesh (indices into its own vertices)
    leg: list            # a leg index for the legs' mesh, -1 for the platform's


def _split(robot, solids) -> _Parts:
    labels = {leg.label: i for i, leg in enumerate(robot.legs)}
    groups: dict[str, list] = {}
    owner: dict[str, int] = {}
    for label, a, b in solids["parts"]:
        key, leg = "platform", -1
        for lab, i in labels.items():
            if label == robot.legs[i].body_names[0] or label.endswith(f"of leg {lab}"):
                key, leg = "legs", i
        groups.setdefault(key, []).extend(range(a, b))
        owner[key] = leg
    T = solids["triangles"]
    names, verts, faces, legs = [], [], [], []
    for key, idx in groups.items():
        idx = np.array(idx)
        remap = np.full(solids["vertices"].shape[1], -1)
        remap[idx] = np.arange(len(idx))
        keep = np.all(remap[T] >= 0, axis=1)
        names.append(key)
        verts.append(idx)
        faces.append(remap[T[keep]].astype(np.uint32))
        legs.append(owner[key])
    return _Parts(names, verts, faces, legs)


def solids(robot, theta) -> np.ndarray:
    """The vertices (V, 3) of :func:`workbench.reporting.interactive.robot_solids` at one
    pose ``theta`` (n_theta,), in its layout, with every link's prism built in one batched
    call (the report builds them one by one: 10 ms a pose, here about 1 ms).
    ``tests/test_serve.py`` checks the two against each other."""
    from workbench.reporting.interactive import _box, _prism, _slab

    th = np.asarray(theta, float).reshape(1, -1)
    frames = robot.body_frames(th)
    P = frames["platform"][1]
    boxes, links, arms, Cs, order = [], [], [], [], []
    for sl, leg in zip(robot.leg_slices, robot.legs):
        R, B = frames[leg.body_names[0]]
        boxes.append(_box(R, B, (0.06, 0.045, 0.045))[0][0])
        segs, _j, C = leg.skeleton(th[:, sl])
        Cs.append(C[0])
        order.append(("box", len(boxes) - 1))
        for k in range(segs.shape[1]):
            links.append(segs[0, k])
            order.append(("link", len(links) - 1))
        arms.append((P[0], C[0]))
        order.append(("arm", len(arms) - 1))
    L = np.array(links) if links else np.zeros((0, 2, 3))
    A = np.array(arms)
    VL = _prism(L[:, 0], L[:, 1], 0.006)[0] if len(L) else np.zeros((0, 12, 3))
    VA = _prism(A[:, 0], A[:, 1], 0.005)[0]
    out = [boxes[i] if kind == "box" else VL[i] if kind == "link" else VA[i]
           for kind, i in order]
    out.append(_slab(np.array(Cs)[None], 0.008)[0][0])
    return np.concatenate(out, 0)


@dataclass
class Extras:
    """What the toggles show of one robot (computed once, after the start)."""

    workspace: tuple | None = None        # (V, T) m
    cube: tuple | None = None             # (centre (3,), side) m
    singular: tuple | None = None         # (V, T) m


# --- a session: one pose and its scene ---------------------------------------------------------------
class Session:
    """A pose (a :class:`Manipulator` over the study's robots) and the scene nodes showing it.

    Parameters
    ----------
    world : World
    scene : viser SceneApi
        The server's (shared session) or one client's.
    owner : int or None
        The client whose own pose this is; None for the shared view.
    P : array-like, shape (3,), optional
        Start pose.
    """

    def __init__(self, world, scene, owner=None, P=None, shown="overlay", toggles=()):
        self.world, self.scene, self.owner = world, scene, owner
        self.m = Manipulator(world.robots, P=P)
        self.clients: set = set()
        self.nodes: dict = {}
        self.shown = "overlay"
        self.toggles: set = set()
        self.closed = False
        self.drags: dict = {}                # client id -> BodyDrag or "handle"
        self.playing = None                  # a playback thread's stop event
        self.t = 0.0
        self._warned: dict = {}              # robot -> its legs drawn as warned
        self._way: dict = {}                 # robot -> (way out direction or None, rate)
        self._build()
        self.set_shown(shown, log=False)
        for t in toggles:
            self.toggle(t, True, log=False)
        self.render()

    @property
    def name(self) -> str:
        return "the shared view" if self.owner is None else f"client {self.owner}'s own view"

    # nodes
    def _build(self):
        w = self.world
        for i, robot in enumerate(w.robots):
            key = w.keys[i]
            colour = _rgb(w.colours[i])
            V, T = w.rails[i]
            self.nodes[f"rails/{i}"] = self.scene.add_mesh_simple(
                f"/robots/{key}/rails", V.astype(np.float32), T.astype(np.uint32),
                color=(150, 150, 150))
            parts = w.parts[i]
            for k, name in enumerate(parts.names):
                c = (80, 80, 80) if parts.leg[k] < 0 else colour
                V0 = np.zeros((len(parts.vertices[k]), 3), np.float32)
                node = self.scene.add_mesh_simple(f"/robots/{key}/{name}", V0, parts.faces[k],
                                                  color=c, flat_shading=True)
                node.on_drag(self._on_body_drag(i))
                self.nodes[f"mesh/{i}/{k}"] = node
            self.nodes[f"way/{i}"] = self.scene.add_line_segments(
                f"/robots/{key}/way-out", np.zeros((1, 2, 3), np.float32), (0, 200, 220),
                thickness=0.004, visible=False)
        self.handle = self.scene.add_transform_controls(
            "/handle", scale=HANDLE_SCALE, disable_rotations=True, depth_test=False,
            line_width=3.0, position=tuple(self.m.P))
        self.handle.on_update(self._on_handle)

    def remove(self):
        """Take this session's nodes out of its scene (a client's own view ends)."""
        self.closed = True
        self.stop_playing()
        for n in list(self.nodes.values()) + [self.handle]:
            try:
                n.remove()
            except Exception:  # noqa: BLE001 - the client may be gone already
                pass
        self.nodes.clear()

    # viser callbacks: checked, then posted to the worker
    async def _on_handle(self, event):
        client = event.client
        if client is None or self.closed:
            return
        view = self.world.views.get(client.client_id)
        if view is None or view.role != "control" or view.session is not self:
            return
        P = np.asarray(event.target.position, float)
        phase = event.phase
        cid = client.client_id
        if not self.world.valid_point(P):
            self.world.refuse(cid, f"handle position {P.tolist()!r} (outside {MAX_REACH:g} m)")
            self.world.pump.post(self, self.render, coalesce=True)
            return
        # the gizmo's pose is one state for every client: only an update carries the pose
        # this client's own message just set (start and end carry whoever moved it last)
        if phase == "start":
            self.drags[cid] = "handle"
        elif phase == "update":
            self.world.pump.post(self, lambda: self._move(cid, P, "handle"), coalesce=True)
        if phase == "end":
            gone = cid not in self.world.server.get_clients()   # viser ends a left drag
            self.world.pump.post(self, lambda: self._drag_done(cid, "the platform handle",
                                                               gone))

    def _on_body_drag(self, robot_index):
        async def cb(event):
            client = event.client
            if client is None or self.closed:
                return
            cid = client.client_id
            view = self.world.views.get(cid)
            if view is None or view.role != "control" or view.session is not self:
                return
            X0 = np.asarray(event.start_position, float)
            T = np.asarray(event.end_position, float)
            if not (self.world.valid_point(X0) and self.world.valid_point(T)):
                self.world.refuse(cid, f"body drag (a point outside {MAX_REACH:g} m)")
                return
            cam = client.camera
            n = _camera_forward(cam.wxyz)
            phase = event.phase
            if phase == "start":
                self.world.pump.post(self, lambda: self._body_start(cid, robot_index, X0, n))
            elif phase == "update":
                self.world.pump.post(self, lambda: self._body_move(cid, T), coalesce=True)
            else:
                gone = cid not in self.world.server.get_clients()
                if not gone:
                    self.world.pump.post(self, lambda: self._body_move(cid, T), coalesce=True)
                self.world.pump.post(self, lambda: self._drag_done(cid, "a body", gone))
        return cb

    # jobs (worker thread)
    def _move(self, cid, P, what):
        if self.closed:
            return
        self.m.move_to(P)
        self.render()

    def _body_start(self, cid, i, X0, n):
        if self.closed:
            return
        robot = self.world.robots[i]
        if self.m.independent and i != self.m.active:
            return
        seg = robot_drawing(robot, self.m.status[i].theta).segments
        a, b = seg[:, 0], seg[:, 1]
        ab = b - a
        L2 = np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-18)
        s = np.clip(np.einsum("ij,ij->i", X0 - a, ab) / L2, 0.0, 1.0)
        d = np.linalg.norm(a + s[:, None] * ab - X0, axis=1)
        k = int(np.argmin(d))
        X = a[k] + s[k] * ab[k]
        self.drags[cid] = BodyDrag(i, k, float(s[k]), X, (X - n, n))

    def _body_move(self, cid, T):
        if self.closed:
            return
        drag = self.drags.get(cid)
        if not isinstance(drag, BodyDrag):
            return
        n = drag.normal
        self.m.drag_body(drag, T - n, n)
        self.render()

    def _drag_done(self, cid, what, gone=False):
        if self.drags.pop(cid, None) is None and what != "the platform handle":
            return
        if self.closed:
            return
        if "handle" not in self.drags.values():     # where the move ended (clamped or not)
            self.handle.position = tuple(float(x) for x in self.m.P)
            self.world.server.flush()
        clamped = " (clamped)" if self.m.last_move and self.m.last_move.clamped else ""
        if gone:
            self.world.log(f"client {cid} disconnected mid-drag of {what}: {self.name} stays "
                           f"at ({_mm(self.m.P)}) mm, its last accepted pose{clamped}")
        else:
            self.world.log(f"client {cid} moved {what} of {self.name}: platform at "
                           f"({_mm(self.m.P)}) mm{clamped}")
        self.settle()

    def drop_client(self, cid):
        """A client left: forget its drag (the pose stays where the last update put it)."""
        drag = self.drags.pop(cid, None)
        self.clients.discard(cid)
        return drag is not None

    # state changes (worker thread)
    def set_shown(self, shown: str, log: bool = True, who=None):
        """``"overlay"``: every robot at one pose; a robot key: that robot alone, with its own
        limits (the manipulator's independent poses, that robot active)."""
        keys = self.world.keys
        if shown != "overlay" and shown not in keys:
            raise ValueError(shown)
        self.shown = shown
        if shown == "overlay":
            self.m.set_independent(False)
        else:
            self.m.set_independent(True)
            self.m.set_active(keys.index(shown))
        for i, key in enumerate(keys):
            vis = shown in ("overlay", key)
            for k in range(len(self.world.parts[i].names)):
                self.nodes[f"mesh/{i}/{k}"].visible = vis
            self.nodes[f"rails/{i}"].visible = vis
            for t in ("workspace", "cube", "singular"):
                n = self.nodes.get(f"{t}/{i}")
                if n is not None:
                    n.visible = vis and t in self.toggles
        self.sync_views()
        if log:
            self.world.log(f"client {who} showed "
                           f"{'every robot overlaid' if shown == 'overlay' else shown} in "
                           f"{self.name}")

    def toggle(self, what: str, on: bool, log: bool = True, who=None):
        if what not in ("workspace", "cube", "singular"):
            raise ValueError(what)
        (self.toggles.add if on else self.toggles.discard)(what)
        self.show_extras()
        self.sync_views()
        if log:
            words = {"workspace": "the workspace", "cube": "the ψ-cube",
                     "singular": "the singularity surface"}[what]
            self.world.log(f"client {who} turned {words} {'on' if on else 'off'} in {self.name}")

    def show_extras(self):
        """Add the toggled surfaces that are ready, and set every one's visibility."""
        w = self.world
        for i, key in enumerate(w.keys):
            ex = w.extras[i]
            vis = self.shown in ("overlay", key)
            colour = _rgb(w.colours[i])
            for t in ("workspace", "cube", "singular"):
                name = f"{t}/{i}"
                want = t in self.toggles
                if name not in self.nodes and want:
                    if t == "workspace" and ex.workspace is not None:
                        V, T = ex.workspace
                        self.nodes[name] = self.scene.add_mesh_simple(
                            f"/extras/{key}/workspace", V.astype(np.float32), T.astype(np.uint32),
                            color=colour, opacity=0.22, side="double", cast_shadow=False,
                            receive_shadow=False)
                    elif t == "cube" and ex.cube is not None:
                        self.nodes[name] = self.scene.add_line_segments(
                            f"/extras/{key}/cube", _cube_edges(*ex.cube), colour,
                            thickness=0.003)
                    elif t == "singular" and ex.singular is not None:
                        V, T = ex.singular
                        self.nodes[name] = self.scene.add_mesh_simple(
                            f"/extras/{key}/singular", V.astype(np.float32), T.astype(np.uint32),
                            color=(220, 0, 180), opacity=0.45, side="double",
                            cast_shadow=False, receive_shadow=False)
                n = self.nodes.get(name)
                if n is not None:
                    n.visible = want and vis

    def sync_views(self):
        """Every client of this session shows its state in its controls."""
        for cid in list(self.clients):
            v = self.world.views.get(cid)
            if v is not None:
                v.sync()

    def step_away(self, who=None):
        res = self.m.escape(0.005)
        if res is None:
            self.world.log(f"client {who}: no way out defined at ({_mm(self.m.P)}) mm")
        else:
            self.world.log(f"client {who} stepped away from the singularity in {self.name}: "
                           f"platform at ({_mm(self.m.P)}) mm")
        self.render()
        self.settle()

    def set_policy(self, around: bool, who=None):
        self.m.singularity_policy = "around" if around else "stop"
        self.sync_views()
        self.world.log(f"client {who} set the singularity policy of {self.name} to "
                       f"{self.m.singularity_policy}")

    def goto(self, P, who=None):
        self.m.move_to(np.asarray(P, float))
        self.world.log(f"client {who} moved {self.name} to ({_mm(self.m.P)}) mm"
                       f"{' (clamped)' if self.m.last_move and self.m.last_move.clamped else ''}")
        self.render()
        self.settle()

    def set_time(self, t: float):
        tr = self.world.trajectory
        self.t = float(np.clip(t, tr[0][0], tr[0][-1]))
        P = np.array([np.interp(self.t, tr[0], tr[1][:, k]) for k in range(3)])
        self.m.move_to(P)
        self.render()

    def play(self, who=None, speed: float = 0.25):
        """Play the trajectory from the current time (from the start at its end)."""
        self.stop_playing()
        tr = self.world.trajectory
        if self.t >= tr[0][-1] - 1e-12:
            self.t = float(tr[0][0])
        stop = threading.Event()
        self.playing = stop
        self.world.log(f"client {who} played the trajectory in {self.name}")
        t0, start = time.monotonic(), self.t

        def loop():
            while not stop.wait(1.0 / FPS):
                t = start + speed * (time.monotonic() - t0)
                last = t >= tr[0][-1]
                self.world.pump.post((self, "play"), lambda t=t: (
                    None if stop.is_set() and not last else self.set_time(t)), coalesce=True)
                if last:
                    break
            if self.playing is stop:
                self.playing = None

        threading.Thread(target=loop, name="workbench-serve-play", daemon=True).start()

    def stop_playing(self):
        if self.playing is not None:
            self.playing.set()
            self.playing = None

    def panel(self):
        """``(status HTML, exact-values HTML)`` of the panel of this session's clients: each
        shown robot's q, κ, ψ, distance to the nearest singularity, warnings and way out;
        every user string escaped."""
        w = self.world
        m = self.m
        st = m.status
        rows = []
        exact = {"view": "shared" if self.owner is None else "own", "shown": self.shown,
                 "P": [float(x) for x in m.P], "robots": []}
        for i, r in enumerate(w.robots):
            if self.shown not in ("overlay", w.keys[i]):
                continue
            p = st[i]
            col = w.colours[i]
            warn = "".join(f"<li>{html.escape(msg)}</li>" for msg in p.messages)
            way = ""
            g, rate = self._way.get(i, (None, 0.0))
            if g is not None:
                way = (f"<div>way out: along ({g[0]:+.2f}, {g[1]:+.2f}, {g[2]:+.2f}) "
                       f"(1/κ grows {rate:.1f} per m), the cyan arrow</div>")
            dist = (f"{1e3 * p.dist_sing:.1f} mm ({p.dist_method})"
                    if math.isfinite(p.dist_sing) else "–")
            rows.append(
                f'<div style="border-left:4px solid {col};padding-left:6px;margin:4px 0">'
                f"<b>{html.escape(r.name)}</b> · {LEVEL_WORDS[p.level]}<br>"
                f"q = ({_mm(p.q)}) mm<br>"
                f"κ(J_h) = {p.cond:.3f}, 1/κ = {p.inv_cond:.3f}<br>"
                f"ψ = {', '.join(f'{x:.3f}' for x in p.psi)}<br>"
                f"nearest singularity: {dist}"
                + (f"<ul style='margin:2px 0;padding-left:16px'>{warn}</ul>" if warn else "")
                + way + "</div>")
            exact["robots"].append({"key": w.keys[i], "name": r.name,
                                    "P": [float(x) for x in m.pose(i)],
                                    "q": [float(x) for x in p.q],
                                    "condition_number": float(p.cond)
                                    if math.isfinite(p.cond) else None,
                                    "reachable": bool(p.reachable), "level": LEVEL_WORDS[p.level],
                                    "distance_to_singularity": float(p.dist_sing)
                                    if math.isfinite(p.dist_sing) else None,
                                    "distance_method": p.dist_method})
        head = f"<div>platform P = ({_mm(m.P)}) mm"
        if m.last_move is not None and m.last_move.clamped:
            head += " · <b style='color:#c00'>clamped</b>: " + html.escape(
                "; ".join(m.last_move.reasons)[:300])
        head += "</div>"
        return (head + "".join(rows),
                f'<pre data-wb-exact="{"shared" if self.owner is None else "own"}" '
                'style="font-size:10px;white-space:pre-wrap;margin:0">'
                + html.escape(json.dumps(exact, separators=(",", ":"))) + "</pre>")

    # drawing (worker thread)
    def render(self):
        """Show the current pose: the bodies, the handle, the way out, every panel."""
        if self.closed:
            return
        w = self.world
        st = self.m.status
        with w.server.atomic():
            for i, robot in enumerate(w.robots):
                V = solids(robot, st[i].theta).astype(np.float32)
                parts = w.parts[i]
                warn = st[i].level != OK
                for k in range(len(parts.names)):
                    node = self.nodes[f"mesh/{i}/{k}"]
                    node.vertices = V[parts.vertices[k]]
                    if parts.leg[k] >= 0 and self._warned.get(i) != warn:
                        node.color = (255, 0, 200) if warn else _rgb(w.colours[i])
                self._warned[i] = warn
                way = self.nodes[f"way/{i}"]
                g = None
                if st[i].inv_cond < self.m.warn_inv_cond:
                    g, rate = escape_direction(robot, self.m.pose(i))
                    if rate == 0.0:
                        g = None
                self._way[i] = (g, rate if g is not None else 0.0)
                if g is not None:
                    P = self.m.pose(i)
                    way.points = np.array([[P, P + 0.08 * g]], np.float32)
                vis = g is not None and self.shown in ("overlay", w.keys[i])
                if way.visible != vis:
                    way.visible = vis
            if "handle" not in self.drags.values():
                # not while a client drags it: the callback reads the position viser set
                # from that client's message, and this write would race with it
                self.handle.position = tuple(float(x) for x in self.m.P)
        self._show_panel()

    def _show_panel(self):
        w = self.world
        panel = self.panel()
        if self.owner is None:          # one panel for everyone, in the broadcast
            w.shared_status.content, w.shared_exact.content = panel
        w.server.flush()
        for cid in list(self.clients):
            v = w.views.get(cid)
            if v is not None and (self.owner == cid or self.playing is not None):
                v.show_status(panel)
                v.client.flush()        # its own panel is not in the broadcast buffer

    def settle(self):
        """The pose came to rest (a drag ended, a typed pose, a step away): the distance to
        the nearest singularity by the analysis package's ray search replaces the drag's
        local estimate, as in the desktop window."""
        if self.closed or self.playing is not None:
            return
        self.m.exact_distances()
        self._show_panel()


def _camera_forward(wxyz) -> np.ndarray:
    """The viewing direction (+z of the OpenCV camera frame) of a camera orientation."""
    q0, q1, q2, q3 = (float(x) for x in wxyz)
    d = np.array([2 * (q1 * q3 + q0 * q2), 2 * (q2 * q3 - q0 * q1), 1 - 2 * (q1 * q1 + q2 * q2)])
    n = np.linalg.norm(d)
    return d / n if n > 0 else np.array([0.0, 0.0, -1.0])


def _cube_edges(centre, side) -> np.ndarray:
    c = np.asarray(centre, float)
    h = 0.5 * float(side)
    corners = np.array([[x, y, z] for x in (-h, h) for y in (-h, h) for z in (-h, h)]) + c
    edges = [(a, b) for a in range(8) for b in range(a + 1, 8)
             if np.count_nonzero(np.abs(corners[a] - corners[b]) > 1e-12) == 1]
    return np.array([[corners[a], corners[b]] for a, b in edges], np.float32)


# --- one client's panel ----------------------------------------------------------------------------
class ClientView:
    """The panel of one client: its view (shared or own), the robots' status, the controls."""

    def __init__(self, world, client, role: str, peer: str):
        self.world, self.client, self.role, self.peer = world, client, role, peer
        self.cid = client.client_id
        self.session: Session = world.shared
        self.session.clients.add(self.cid)
        self._build()

    def _build(self):
        w, gui = self.world, self.client.gui
        control = self.role == "control"
        if not control:      # a viewer: no handle (a hidden node of its name shadows it)
            self._no_handle = self.client.scene.add_frame("/handle", show_axes=False,
                                                          visible=False)
        gui.add_markdown(f"**{html.escape(w.title)}**  \n"
                         + ("Drag the handle (an arrow: along its axis; a square: in its "
                            "plane) or any body." if control else
                            "View only: this link watches the shared view."))
        self.view = gui.add_dropdown("View", ("shared", "my own pose"), initial_value="shared",
                                     disabled=not control)
        self.view.on_update(self._guard(self._on_view))
        options = ("overlay",) + tuple(w.keys)
        self.shown = gui.add_dropdown("Robots", options, initial_value="overlay",
                                      disabled=not control)
        self.shown.on_update(self._guard(self._on_shown))
        with gui.add_folder("Show"):
            self.ws = gui.add_checkbox("Workspace", False, disabled=not control)
            self.cube = gui.add_checkbox("ψ-cube", False, disabled=not control)
            self.sing = gui.add_checkbox("Singularity surface det A = 0", False,
                                         disabled=not control)
        for box, what in ((self.ws, "workspace"), (self.cube, "cube"), (self.sing, "singular")):
            box.on_update(self._guard(lambda e, what=what: self._on_toggle(e, what)))
        tr = w.trajectory
        with gui.add_folder("Trajectory"):
            self.play = gui.add_button("Play (¼ speed)", disabled=not control)
            self.pause = gui.add_button("Pause", disabled=not control)
            self.time = gui.add_slider("Time (s)", float(tr[0][0]), float(tr[0][-1]),
                                       step=float(max(1e-3, (tr[0][-1] - tr[0][0]) / 300)),
                                       initial_value=float(tr[0][0]), disabled=not control)
        self.play.on_click(self._guard(lambda e: self._post(
            lambda s=None: self.session.play(self.cid))))
        self.pause.on_click(self._guard(lambda e: self._post(self._pause)))
        self.time.on_update(self._guard(self._on_time))
        with gui.add_folder("Pose"):
            self.target = gui.add_vector3("Go to (mm)", (0.0, 0.0, 0.0), step=0.5,
                                          disabled=not control)
            self.go = gui.add_button("Go", disabled=not control)
            self.around = gui.add_checkbox("Go around singularities", False,
                                           disabled=not control)
            self.away = gui.add_button("Step away (way out)", disabled=not control)
        self.go.on_click(self._guard(self._on_go))
        self.around.on_update(self._guard(self._on_around))
        self.away.on_click(self._guard(lambda e: self._post(
            lambda: self.session.step_away(self.cid))))
        if control and w.gate is not None:      # what the gate lets through for each widget
            tr0, tr1 = float(tr[0][0]), float(tr[0][-1])
            kinds = [(self.view, ("choice", ("shared", "my own pose"))),
                     (self.shown, ("choice", options)), (self.ws, ("bool",)),
                     (self.cube, ("bool",)), (self.sing, ("bool",)), (self.play, ("button",)),
                     (self.pause, ("button",)), (self.time, ("number", tr0, tr1)),
                     (self.target, ("vec3",)), (self.go, ("button",)),
                     (self.around, ("bool",)), (self.away, ("button",))]
            self._uuids = []
            for h, kind in kinds:
                u = _uuid(h)
                if u is not None:
                    w.gate.widgets[u] = kind
                    self._uuids.append(u)
        self.own_panel = None      # (folder, status, exact) while this client has its own pose
        self.sync()

    # helpers
    def _post(self, fn, coalesce=False):
        s = self.session
        self.world.pump.post(s, fn, coalesce=coalesce)

    def _guard(self, fn):
        """Callbacks run only for a control client of this view (viewers' messages never
        reach here: the gate drops them; this is the second check)."""
        def cb(event):
            if self.role != "control" or event.client is None or \
                    event.client.client_id != self.cid:
                return
            try:
                fn(event)
            except (ValueError, TypeError) as exc:
                self.world.refuse(self.cid, str(exc))
        return cb

    def _pause(self):
        self.session.stop_playing()
        self.world.log(f"client {self.cid} paused {self.session.name}")

    # callbacks (viser's threads): check, then post
    def _on_view(self, e):
        v = self.view.value
        if v not in ("shared", "my own pose"):
            self.view.value = "shared" if self.session.owner is None else "my own pose"
            raise ValueError(f"view {str(v)[:40]!r}")
        self.world.pump.post(self.world, lambda: self.world.set_own(self, v == "my own pose"))

    def _on_shown(self, e):
        v = self.shown.value
        if v != "overlay" and v not in self.world.keys:
            self.shown.value = self.session.shown
            raise ValueError(f"robot {str(v)[:40]!r}")
        self._post(lambda: (self.session.set_shown(v, who=self.cid), self.session.render()))

    def _on_toggle(self, e, what):
        box = {"workspace": self.ws, "cube": self.cube, "singular": self.sing}[what]
        on = box.value
        if not isinstance(on, bool):
            box.value = what in self.session.toggles
            raise ValueError(f"{what} = {str(on)[:40]!r}")
        self._post(lambda: self.session.toggle(what, on, who=self.cid))

    def _on_time(self, e):
        t = self.time.value
        tr = self.world.trajectory
        if not (isinstance(t, (int, float)) and math.isfinite(t)
                and tr[0][0] <= t <= tr[0][-1]):
            self.time.value = self.session.t
            raise ValueError(f"time {str(t)[:40]!r}")
        if self.session.playing is not None:
            return                 # the slider follows the playback
        self._post(lambda: self.session.set_time(float(t)), coalesce=True)

    def _on_go(self, e):
        P = np.asarray(self.target.value, float) * 1e-3
        if P.shape != (3,) or not self.world.valid_point(P):
            raise ValueError(f"target {str(self.target.value)[:80]}")
        self._post(lambda: self.session.goto(P, who=self.cid))

    def _on_around(self, e):
        on = self.around.value
        if not isinstance(on, bool):
            raise ValueError(f"go around = {str(on)[:40]!r}")
        self._post(lambda: self.session.set_policy(on, who=self.cid))

    # drawing (worker thread)
    def sync(self):
        """Set the controls to the session's state (another client may have changed it)."""
        s = self.session
        self.view.value = "shared" if s.owner is None else "my own pose"
        self.shown.value = s.shown
        self.ws.value = "workspace" in s.toggles
        self.cube.value = "cube" in s.toggles
        self.sing.value = "singular" in s.toggles
        self.around.value = s.m.singularity_policy == "around"

    def show_status(self, panel=None):
        """Show the panel texts of this client's own pose (the shared view's status is one
        panel that the server broadcasts to everyone) and the playback time."""
        s = self.session
        if s.owner == self.cid:
            if self.own_panel is None:
                gui = self.client.gui
                folder = gui.add_folder("Your own pose", order=5e8)
                with folder:
                    st = gui.add_html("")
                    ex = gui.add_html("")
                self.own_panel = (folder, st, ex)
            status, exact = panel if panel is not None else s.panel()
            self.own_panel[1].content = status
            self.own_panel[2].content = exact
        elif self.own_panel is not None:
            self.own_panel[0].remove()
            self.own_panel = None
        if s.playing is not None:
            self.time.value = float(s.t)

    def drop(self):
        if self.world.gate is not None:
            for u in getattr(self, "_uuids", ()):
                self.world.gate.widgets.pop(u, None)
        was_dragging = self.session.drop_client(self.cid)
        if self.session.owner == self.cid:
            self.session.remove()
        return was_dragging


# --- the world --------------------------------------------------------------------------------------
class World:
    """A study's robots served by viser (see the module doc).

    Parameters
    ----------
    study : workbench.studies.study.Study
    robots : list of ParallelRobot
    server : viser.ViserServer
    gate : workbench.serve.gate.Gate or None
        Who each connection is; None: every client controls (tests of the world alone).
    log : callable(str)
    """

    def __init__(self, study, robots, keys, server, gate=None, log=print):
        from workbench.reporting.interactive import _rails, robot_solids
        from workbench.reporting.palette import robot_colour

        self.study, self.robots, self.keys = study, list(robots), list(keys)
        self.server, self.gate, self.log = server, gate, log
        self.title = study.report.title or study.name
        self.colours = [robot_colour(i) for i in range(len(self.robots))]
        self.rails = [_rails(r) for r in self.robots]
        self.parts = []
        for i, r in enumerate(self.robots):
            th, _ = r.joint_coordinates(np.zeros((1, 3)))
            self.parts.append(_split(r, robot_solids(r, th, self.colours[i])))
        self.extras = [Extras() for _ in self.robots]
        self.trajectory = _trajectory(study, self.robots)
        self.views: dict[int, ClientView] = {}
        self._refused: dict = {}
        self.pump = Pump(log)
        self.pump.start()
        server.initial_camera.position = CAMERA_POSITION
        server.initial_camera.look_at = CAMERA_LOOK_AT
        server.initial_camera.fov = CAMERA_FOV
        server.scene.add_grid("/floor", width=1.0, height=1.0, cell_size=0.05,
                              position=(0.0, 0.0, -0.35))
        with server.gui.add_folder("Shared view", order=1e9):
            self.shared_status = server.gui.add_html("")
            self.shared_exact = server.gui.add_html("")
        self.shared = Session(self, server.scene)
        server.on_client_connect(self._connect)
        server.on_client_disconnect(self._disconnect)

    def refuse(self, cid, text: str) -> None:
        """Log a refused request of client ``cid``: at most one line a second per client
        (with how many were refused meanwhile)."""
        now = time.monotonic()
        last, n = self._refused.get(cid, (0.0, 0))
        if now - last >= 1.0:
            self.log(f"client {cid}: refused {text}" + (f" (and {n} more refused before)"
                                                         if n else ""))
            self._refused[cid] = (now, 0)
        else:
            self._refused[cid] = (last, n + 1)

    def valid_point(self, P) -> bool:
        P = np.asarray(P, float)
        return P.shape == (3,) and bool(np.all(np.isfinite(P))) and \
            float(np.linalg.norm(P)) <= MAX_REACH

    # clients (viser's event loop)
    async def _connect(self, client):
        who = self._identify(client)
        cid = client.client_id
        if who is None:
            self.log(f"client {cid}: not opened through the gate: closed")
            await _close(self.server, cid)
            return
        role, peer = who
        self.log(f"client {cid} connected from {peer} ({role})")
        self.pump.post(self, lambda: self._add_view(client, role, peer))

    def _add_view(self, client, role, peer):
        v = ClientView(self, client, role, peer)
        self.views[client.client_id] = v
        self.server.flush()

    def _identify(self, client):
        if self.gate is None:
            return ("control", "local")
        port = _upstream_port(self.server, client.client_id)
        return None if port is None else self.gate.role_of_upstream(port)

    async def _disconnect(self, client):
        cid = client.client_id

        def gone():
            v = self.views.pop(cid, None)
            if v is None:
                return
            mid = v.drop()
            where = v.session.name if v.session.owner is None else "its own view"
            self.log(f"client {cid} disconnected"
                     + (f" mid-drag: {where} stays at ({_mm(v.session.m.P)}) mm" if mid else ""))
        self.pump.post(self, gone)

    def set_own(self, view: ClientView, own: bool):
        """Worker thread: ``view``'s client takes its own pose (a copy of the shared one) or
        joins the shared view again."""
        if own == (view.session.owner == view.cid):
            return
        if own:
            sh = self.shared
            s = Session(self, view.client.scene, owner=view.cid, P=sh.m.P.copy(),
                        shown=sh.shown, toggles=sh.toggles)
            sh.clients.discard(view.cid)
            view.session = s
            s.clients.add(view.cid)
            self.log(f"client {view.cid} took its own pose")
        else:
            view.session.remove()
            view.session = self.shared
            self.shared.clients.add(view.cid)
            self.log(f"client {view.cid} joined the shared view")
        view.sync()
        view.session.render()
        view.show_status()
        self.server.flush()

    # the toggles' surfaces
    def compute_extras(self, progress=None, max_nodes: int = 48):
        """Workspace surfaces, ψ-cubes and singularity surfaces of every robot, on grids of
        at most ``max_nodes`` nodes a side (bounded whatever the study's steps), then shown
        where toggled."""
        from workbench.analysis.geometry3d import workspace_mesh
        from workbench.analysis.workspace import WorkspaceSettings, default_box, run_workspace
        from workbench.gui.surfaces import singularity_surface

        ws_set = self.study.settings("workspace") if "workspace" in self.study.analyses else \
            WorkspaceSettings()
        for i, r in enumerate(self.robots):
            t = time.perf_counter()
            box = np.asarray(ws_set.box, float) if ws_set.box is not None else default_box(r)
            step = max(float(ws_set.step), float(np.max(box[:, 1] - box[:, 0])) / max_nodes)
            ws = run_workspace(r, WorkspaceSettings(box=tuple(map(tuple, box)), step=step,
                                                   psi_min=ws_set.psi_min, psi_max=ws_set.psi_max,
                                                   refine=False))
            V, T = workspace_mesh(ws, r, steps=6) if ws.reachable.any() else \
                (np.zeros((0, 3)), np.zeros((0, 3), int))
            self.extras[i].workspace = (V, T)
            if np.isfinite(ws.cube_side) and ws.cube_side > 0:
                self.extras[i].cube = (np.asarray(ws.cube_centre, float), float(ws.cube_side))
            self.extras[i].singular = singularity_surface(r, box=box, n=min(40, max_nodes))
            self.log(f"surfaces of {r.name}: workspace {len(T)} triangles (step "
                     f"{step * 1e3:.1f} mm), ψ-cube {1e3 * ws.cube_side:.1f} mm, singularity "
                     f"surface {len(self.extras[i].singular[1])} triangles, "
                     f"{time.perf_counter() - t:.1f} s")
        self.pump.post(self, self._extras_ready)

    def _extras_ready(self):
        sessions = {id(self.shared): self.shared}
        for v in self.views.values():
            sessions[id(v.session)] = v.session
        for s in sessions.values():
            s.show_extras()
        self.server.flush()

    def close(self):
        self.shared.stop_playing()
        for v in list(self.views.values()):
            v.session.stop_playing()
        self.pump.stop()


def _trajectory(study, robots):
    """``(t (N,), P (N, 3))`` of the study's trajectory (its default when the study has none)."""
    from workbench.analysis.trajectory import TrajectorySettings, plan

    s = study.settings("trajectory") if "trajectory" in study.analyses else TrajectorySettings()
    try:
        tr = plan(s, robots[0] if robots else None)
    except Exception:  # noqa: BLE001 - limits the first robot cannot meet: plain timing
        tr = plan(s)
    t, x = np.asarray(tr.t, float), np.asarray(tr.x, float)
    if len(t) > 2000:                 # what a slider and 30 frames a second can use
        idx = np.unique(np.linspace(0, len(t) - 1, 2000).round().astype(int))
        t, x = t[idx], x[idx]
    return t, x


def _uuid(handle):
    """A GUI handle's id on the wire (viser keeps it in the handle's state)."""
    u = getattr(getattr(handle, "_impl", None), "uuid", None)
    return u if isinstance(u, str) else None


def _upstream_port(server, client_id):
    """The remote port of viser's connection to ``client_id`` (the gate's upstream socket).

    viser has no public API for a connection's address: this reads its websocket server's
    table of live connections. Anything unexpected gives None, and the client is closed (a
    test fails when a viser release changes it)."""
    try:
        conn = server._websock_server._live_connections[client_id]
        return int(conn.remote_address[1])
    except (AttributeError, KeyError, TypeError, IndexError, ValueError):
        return None


async def _close(server, client_id):
    try:
        await server._websock_server._live_connections[client_id].close(4003, "not allowed")
    except (AttributeError, KeyError):
        pass
