"""What a client of ``workbench serve`` may send, checked before the 3D server sees it.

The page is viser's own client; it speaks msgpack maps with a ``"type"`` key (viser's
``_messages`` classes). :func:`check` accepts only the few message types the page sends while
someone looks at and drags the robots, and only fields of the expected types and ranges; it
returns the message rebuilt from the checked fields alone (so that nothing unchecked goes on),
or the reason it was refused. Everything else (a share-link request that would open a tunnel,
file uploads, render replies, property updates other than a widget's value, text frames,
unknown types or fields) is refused.

A viewer (view-only token) may only send its camera.
"""

from __future__ import annotations

import math

#: the largest message accepted (bytes); the page's largest, a camera or a drag, is ~300 B
MAX_BYTES = 16 * 1024
#: longest string field (scene node names, widget ids)
MAX_STR = 200
#: largest |coordinate| in a position or a ray origin, m
MAX_COORD = 1e4

_MODIFIERS = (None, "cmd/ctrl", "shift", "alt", "cmd/ctrl+shift", "cmd/ctrl+alt", "shift+alt",
              "cmd/ctrl+shift+alt")


class Refused(ValueError):
    """A message that is not passed on; ``str()`` says why (one line)."""


def _str(v, name):
    if not isinstance(v, str) or len(v) > MAX_STR:
        raise Refused(f"{name}: expected a string of at most {MAX_STR} characters")
    if any(ord(c) < 32 for c in v):
        raise Refused(f"{name}: control characters")
    return v


def _num(v, name, lo=-MAX_COORD, hi=MAX_COORD):
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise Refused(f"{name}: expected a number")
    v = float(v)
    if not math.isfinite(v) or not lo <= v <= hi:
        raise Refused(f"{name}: expected a finite number in [{lo:g}, {hi:g}]")
    return v


def _int(v, name, lo=0, hi=100000):
    if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
        raise Refused(f"{name}: expected an integer in [{lo}, {hi}]")
    return int(v)


def _vec(v, name, n, lo=-MAX_COORD, hi=MAX_COORD):
    if not isinstance(v, (list, tuple)) or len(v) != n:
        raise Refused(f"{name}: expected {n} numbers")
    return [_num(x, f"{name}[{i}]", lo, hi) for i, x in enumerate(v)]


def _opt(fn):
    def check(v, name, *a):
        return None if v is None else fn(v, name, *a)
    return check


def _choice(*options):
    def check(v, name):
        if v not in options:
            raise Refused(f"{name}: expected one of {', '.join(map(repr, options))}")
        return v
    return check


def _quat(v, name):
    q = _vec(v, name, 4, -1.5, 1.5)
    if abs(math.fsum(x * x for x in q) - 1.0) > 1e-3:
        raise Refused(f"{name}: expected a unit quaternion")
    return q


def _value(v, name):
    """A widget value: a bool, a finite number, a short string, or up to 4 numbers."""
    if isinstance(v, bool) or v is None:
        return v
    if isinstance(v, (int, float)):
        return _num(v, name, -1e9, 1e9)
    if isinstance(v, str):
        return _str(v, name)
    if isinstance(v, (list, tuple)) and len(v) <= 4:
        return [_num(x, f"{name}[{i}]", -1e9, 1e9) for i, x in enumerate(v)]
    raise Refused(f"{name}: expected a bool, a number, a string or up to 4 numbers")


def _updates(v, name):
    if not isinstance(v, dict) or set(v) != {"value"}:
        raise Refused(f"{name}: only a widget's value may be changed")
    return {"value": _value(v["value"], f"{name}.value")}


_S = _str
_SCREEN = lambda v, n: _vec(v, n, 2, -1e3, 1e3)   # noqa: E731 - screen positions (0..1, margin)

#: type -> {field: (checker, required)}
SCHEMAS = {
    "ViewerCameraMessage": {
        "wxyz": (_quat, True), "position": (lambda v, n: _vec(v, n, 3), True),
        "fov": (lambda v, n: _num(v, n, 1e-3, math.pi), True),
        "near": (lambda v, n: _num(v, n, 0.0, 1e6), True),
        "far": (lambda v, n: _num(v, n, 0.0, 1e9), True),
        "image_height": (lambda v, n: _int(v, n, 0, 100000), True),
        "image_width": (lambda v, n: _int(v, n, 0, 100000), True),
        "look_at": (lambda v, n: _vec(v, n, 3), True),
        "up_direction": (lambda v, n: _vec(v, n, 3, -1.5, 1.5), True),
    },
    "TransformControlsUpdateMessage": {
        "name": (_S, True), "wxyz": (_quat, True),
        "position": (lambda v, n: _vec(v, n, 3), True), "owner": (_S, False),
    },
    "TransformControlsDragStartMessage": {"name": (_S, True), "owner": (_S, False)},
    "TransformControlsDragEndMessage": {"name": (_S, True), "owner": (_S, False)},
    "SceneNodeDragMessage": {
        "phase": (_choice("start", "update", "end"), True), "name": (_S, True),
        "instance_index": (_opt(_int), True),
        "start_position": (lambda v, n: _vec(v, n, 3), True),
        "start_screen_pos": (_SCREEN, True),
        "end_position": (lambda v, n: _vec(v, n, 3), True),
        "end_screen_pos": (_SCREEN, True),
        "button": (_choice("left", "middle", "right"), True),
        "modifier": (_choice(*_MODIFIERS), True), "owner": (_S, False),
    },
    "SceneNodeClickMessage": {
        "name": (_S, True), "instance_index": (_opt(_int), True),
        "ray_origin": (lambda v, n: _vec(v, n, 3), True),
        "ray_direction": (lambda v, n: _vec(v, n, 3, -1.5, 1.5), True),
        "screen_pos": (_SCREEN, True), "modifier": (_choice(*_MODIFIERS), True),
        "owner": (_S, False),
    },
    "GuiUpdateMessage": {"uuid": (_S, True), "updates": (_updates, True)},
}

#: what a viewer may send
VIEW_ONLY = frozenset({"ViewerCameraMessage"})


def _widget_value(kind, v, name):
    """A value for a widget of ``kind`` (:meth:`Gate.widgets` entries)."""
    what = kind[0]
    if what == "bool":
        if not isinstance(v, bool):
            raise Refused(f"{name}: expected true or false")
    elif what == "button":
        if v is not True:
            raise Refused(f"{name}: a button's value is true")
    elif what == "choice":
        if not isinstance(v, str) or v not in kind[1]:
            raise Refused(f"{name}: not one of the offered choices")
    elif what == "number":
        _num(v, name, kind[1], kind[2])
    elif what == "vec3":
        _vec(v, name, 3, -1e6, 1e6)
    else:
        raise Refused(f"{name}: this widget takes no value")
    return v


def check(raw, role: str, widgets=None) -> dict:
    """The message ``raw`` (bytes of one websocket frame) rebuilt from its checked fields.

    Parameters
    ----------
    raw : bytes or str
    role : {"control", "view"}
    widgets : mapping, optional
        ``{uuid: kind}`` of the widgets the page shows (``("bool",)``, ``("button",)``,
        ``("choice", options)``, ``("number", lo, hi)``, ``("vec3",)``): a value for any other
        uuid, or of another kind, is refused. Without it, any widget value of a plain type.

    Returns
    -------
    dict
        ``{"type": ..., field: value, ...}``, ready to encode again.

    Raises
    ------
    Refused
        With the reason, one line.
    """
    import msgspec

    if not isinstance(raw, (bytes, bytearray, memoryview)):
        raise Refused("text frame (the page sends binary msgpack)")
    if len(raw) > MAX_BYTES:
        raise Refused(f"{len(raw)} bytes (at most {MAX_BYTES})")
    try:
        msg = msgspec.msgpack.decode(bytes(raw))
    except (msgspec.DecodeError, ValueError, TypeError, RecursionError) as exc:
        raise Refused(f"not msgpack ({type(exc).__name__})") from None
    if not isinstance(msg, dict):
        raise Refused("expected a map")
    kind = msg.get("type")
    if not isinstance(kind, str) or kind not in SCHEMAS:
        shown = kind if isinstance(kind, str) and len(kind) <= 60 else type(kind).__name__
        raise Refused(f"message type {shown!r} is not accepted")
    if role != "control" and kind not in VIEW_ONLY:
        raise Refused(f"{kind} from a view-only client")
    schema = SCHEMAS[kind]
    extra = [k for k in msg if k != "type" and k not in schema]
    if extra:
        raise Refused(f"{kind}: unexpected field {str(extra[0])[:40]!r}")
    out = {"type": kind}
    for key, (fn, required) in schema.items():
        if key not in msg:
            if required:
                raise Refused(f"{kind}: missing field {key!r}")
            continue
        out[key] = fn(msg[key], f"{kind}.{key}")
    if kind == "GuiUpdateMessage" and widgets is not None:
        w = widgets.get(out["uuid"])
        if w is None:
            raise Refused("GuiUpdateMessage: not a widget of this page")
        _widget_value(w, out["updates"]["value"], "GuiUpdateMessage.updates.value")
    return out
