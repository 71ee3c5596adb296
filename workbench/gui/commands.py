"""``workbench gui [STUDY]``: open the desktop workbench (Qt is imported only when run).

Before Qt starts, :func:`startup_problem` checks what would otherwise make Qt abort the
process (no display, an X server that cannot be reached, the X client libraries Qt's xcb
platform needs) or what would waste the start (a study file that does not exist): each is one
line on stderr and exit code 2.
"""

from __future__ import annotations

import argparse
import ctypes
import os
import sys
from pathlib import Path

#: shared libraries Qt's xcb platform plugin loads (Debian package names in the message)
XCB_LIBRARIES = {
    "libxcb.so.1": "libxcb1", "libxcb-cursor.so.0": "libxcb-cursor0",
    "libxcb-icccm.so.4": "libxcb-icccm4", "libxcb-keysyms.so.1": "libxcb-keysyms1",
    "libxcb-image.so.0": "libxcb-image0", "libxcb-randr.so.0": "libxcb-randr0",
    "libxcb-render-util.so.0": "libxcb-render-util0", "libxcb-shape.so.0": "libxcb-shape0",
    "libxcb-xkb.so.1": "libxcb-xkb1", "libxkbcommon-x11.so.0": "libxkbcommon-x11-0",
}


def add_arguments(parser: argparse.ArgumentParser, name: str = "gui") -> None:
    parser.add_argument("study", nargs="?", help="study file to open (a new comparison otherwise)")
    parser.add_argument("--no-gl", action="store_true",
                        help="do not use OpenGL (the 3D view is replaced by a note)")
    parser.add_argument("--screenshot", metavar="PNG",
                        help="open, save a screenshot of the window to PNG and quit")


def display_problem(env=None) -> str | None:
    """Why no Qt window can be opened here (one line), or None.

    Qt's offscreen and minimal platforms need no display. Otherwise (xcb, the default on
    Linux) ``DISPLAY`` must be set, the X server must accept a connection and the xcb client
    libraries must load; under Wayland ``WAYLAND_DISPLAY`` must be set.
    """
    env = os.environ if env is None else env
    platform = env.get("QT_QPA_PLATFORM", "").split(":")[0].strip().lower()
    if platform in ("offscreen", "minimal", "vnc", "eglfs", "linuxfb"):
        return None
    if platform.startswith("wayland"):
        return None if env.get("WAYLAND_DISPLAY") else (
            "no display: QT_QPA_PLATFORM is wayland but WAYLAND_DISPLAY is not set")
    if not sys.platform.startswith("linux"):
        return None
    display = env.get("DISPLAY", "")
    if not display:
        if env.get("WAYLAND_DISPLAY") and not platform:
            return None
        return ("no display: DISPLAY is not set (run it on a desktop, under xvfb-run, or with "
                "QT_QPA_PLATFORM=offscreen for a window without the 3D view)")
    missing = []
    for lib, pkg in XCB_LIBRARIES.items():
        try:
            ctypes.CDLL(lib)
        except OSError:
            missing.append(pkg)
    if missing:
        return f"cannot open a window: missing X client libraries (Debian: {' '.join(missing)})"
    xcb = ctypes.CDLL("libxcb.so.1")
    xcb.xcb_connect.restype = ctypes.c_void_p
    xcb.xcb_connect.argtypes = [ctypes.c_char_p, ctypes.c_void_p]
    xcb.xcb_connection_has_error.argtypes = [ctypes.c_void_p]
    xcb.xcb_disconnect.argtypes = [ctypes.c_void_p]
    conn = xcb.xcb_connect(display.encode(), None)
    try:
        if not conn or xcb.xcb_connection_has_error(conn):
            return f"no display: cannot connect to the X server at DISPLAY={display!r}"
    finally:
        if conn:
            xcb.xcb_disconnect(conn)
    return None


def startup_problem(args, env=None) -> str | None:
    """The first reason ``workbench gui`` cannot start (one line), or None."""
    if args.study is not None and not Path(args.study).is_file():
        return f"{args.study}: no such study file"
    return display_problem(env)


def run(args) -> int:
    problem = startup_problem(args)
    if problem:
        print(f"workbench gui: {problem}", file=sys.stderr)
        return 2
    from workbench.gui.app import launch
    return launch(args)


def main(argv=None) -> int:
    """Entry point of the ``workbench-gui`` console script (the checks of ``workbench gui``
    first: no display or a missing study file is one line and exit 2, never a Qt abort)."""
    parser = argparse.ArgumentParser(prog="workbench-gui", description="The desktop workbench.")
    add_arguments(parser)
    args = parser.parse_args(argv)
    from workbench.startup import prepare_process

    prepare_process()
    return run(args)


if __name__ == "__main__":
    sys.exit(main())
