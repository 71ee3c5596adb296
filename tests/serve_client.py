"""A small client of ``workbench serve`` speaking viser's wire protocol, for the tests and the
latency benchmark.

It does what the page does on the wire: connects with the ``viser-v<version>`` subprotocol,
sends its camera (viser counts a client as connected after its first camera message), decodes
the server's frames (16-byte header, zstd-compressed msgpack, raw binary buffers) and keeps the
state the tests read: the GUI elements (by uuid) and the scene nodes' positions. Sends are plain
msgpack maps, as the page's ``msgpack.encode(message)``.
"""

from __future__ import annotations

import json
import re
import threading
import time
import html as _html


def _decode(frame: bytes) -> list[dict]:
    import msgspec
    import zstandard

    n_inner = int.from_bytes(frame[0:8], "little")
    n_comp = int.from_bytes(frame[8:16], "little")
    inner = zstandard.ZstdDecompressor().decompress(frame[16:16 + n_comp],
                                                    max_output_size=n_inner)
    return msgspec.msgpack.decode(inner)["messages"]


class Client:
    """One connection. ``url``: ``ws://host:port/`` (with ``?token=...`` when needed)."""

    def __init__(self, url: str, timeout: float = 20.0, camera: bool = True):
        import viser
        from websockets.sync.client import connect

        self.ws = connect(url, subprotocols=[f"viser-v{viser.__version__}"], open_timeout=timeout,
                          max_size=None, compression=None)
        self.gui: dict[str, dict] = {}
        self.nodes: dict[str, dict] = {}
        self.frames = 0
        self.cv = threading.Condition()
        self.closed = None
        self.events: list = []       # (time, message type, name or uuid), the last 1000
        self.exact_t = None
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()
        if camera:
            self.camera()

    # receiving
    def _read(self):
        from websockets.exceptions import ConnectionClosed

        try:
            for frame in self.ws:
                t = time.perf_counter()
                msgs = _decode(frame)
                with self.cv:
                    for m in msgs:
                        self._apply(m, t)
                    self.frames += 1
                    self.cv.notify_all()
        except ConnectionClosed as exc:
            with self.cv:
                self.closed = exc
                self.cv.notify_all()
        except Exception as exc:  # noqa: BLE001 - a decoding error ends this client only
            with self.cv:
                self.closed = exc
                self.cv.notify_all()
        with self.cv:
            if self.closed is None:
                self.closed = "closed"
            self.cv.notify_all()

    def _apply(self, m: dict, t: float):
        kind = m.get("type", "")
        if kind.startswith("Gui") and "uuid" in m and "props" in m:
            self.gui[m["uuid"]] = dict(m["props"], type=kind)
        elif kind == "GuiUpdateMessage":
            self.gui.setdefault(m["uuid"], {}).update(m["updates"])
            c = m["updates"].get("content")
            if isinstance(c, str) and "data-wb-exact" in c:
                self.exact_t = t              # when a panel's exact values last changed
            self.events.append((t, kind, m["uuid"]))
            del self.events[:-1000]
        elif kind == "GuiRemoveMessage":
            self.gui.pop(m.get("uuid"), None)
        elif kind == "TransformControlsMessage":
            self.nodes[m["name"]] = {"owner": m.get("owner", ""), "kind": "transform",
                                     "position": None}
        elif "name" in m and "props" in m:          # a scene node was created
            self.nodes[m["name"]] = {"owner": m.get("owner", ""), "kind": kind}
        elif kind == "SetPositionMessage":
            self.nodes.setdefault(m["name"], {})["position"] = list(m["position"])
            self.events.append((t, kind, m["name"]))
            del self.events[:-1000]

    def wait(self, pred, timeout: float = 20.0):
        """Wait until ``pred(self)`` is true (called under the lock); its value."""
        end = time.monotonic() + timeout
        with self.cv:
            while True:
                v = pred(self)
                if v:
                    return v
                left = end - time.monotonic()
                if left <= 0 or (self.closed is not None and not v):
                    raise TimeoutError(f"condition not met (closed: {self.closed!r})")
                self.cv.wait(left)

    # what the page shows
    def exact(self) -> dict | None:
        """The exact values of the view this client follows (its own pose's panel when it
        has one, else the shared view's), or None before the panel arrived."""
        found = {}
        for g in self.gui.values():
            c = g.get("content")
            if isinstance(c, str) and "data-wb-exact" in c:
                m = re.search(r'<pre data-wb-exact="(\w+)"[^>]*>(.*)</pre>', c, re.S)
                found[m.group(1)] = m.group(2)
        v = found.get("own") or found.get("shared")
        return json.loads(_html.unescape(v)) if v else None

    def ready(self) -> bool:
        """The server built this client's own panel (its controls): it listens to it now."""
        return self.exact() is not None and any(g.get("label") == "Robots"
                                                for g in self.gui.values())

    def widget(self, label: str) -> str:
        """The uuid of the GUI element labelled ``label``."""
        with self.cv:
            for uuid, g in self.gui.items():
                if g.get("label") == label:
                    return uuid
        raise KeyError(label)

    # sending
    def send(self, msg) -> None:
        import msgspec

        self.ws.send(msg if isinstance(msg, (bytes, str)) else msgspec.msgpack.encode(msg))

    def camera(self, position=(0.75, -0.95, 0.55), look_at=(0.0, 0.0, 0.0)):
        self.send({"type": "ViewerCameraMessage", "wxyz": [1.0, 0.0, 0.0, 0.0],
                   "position": list(position), "fov": 0.87, "near": 0.01, "far": 100.0,
                   "image_height": 600, "image_width": 800, "look_at": list(look_at),
                   "up_direction": [0.0, 0.0, 1.0]})

    def drag_handle(self, P, phase="update", owner=""):
        """What the page sends while the gizmo is dragged."""
        if phase == "start":
            self.send({"type": "TransformControlsDragStartMessage", "name": "/handle",
                       "owner": owner})
        self.send({"type": "TransformControlsUpdateMessage", "name": "/handle",
                   "wxyz": [1.0, 0.0, 0.0, 0.0], "position": [float(x) for x in P],
                   "owner": owner})
        if phase == "end":
            self.send({"type": "TransformControlsDragEndMessage", "name": "/handle",
                       "owner": owner})

    def set_value(self, label: str, value):
        self.send({"type": "GuiUpdateMessage", "uuid": self.widget(label),
                   "updates": {"value": value}})

    def close(self):
        try:
            self.ws.close()
        except Exception:  # noqa: BLE001
            pass
