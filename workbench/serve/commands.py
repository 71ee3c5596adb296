"""``workbench serve STUDY [--host H] [--port P] [--token T] [--view-token V]``.

Serves the study's robots live in a web page (viser's client; see :mod:`workbench.serve`).
stdout: the page's URL (the control URL first; with tokens, the view-only URL on the next
line), then nothing else; stderr: the log (who connected, what they changed, what was
refused). Runs until SIGTERM or SIGINT: then every connection is closed and the command exits
with 3 (cancelled, as ``workbench run``). Exit 2: invalid input (study, host, port in use,
token).
"""

from __future__ import annotations

import argparse
import re
import sys
import time

from workbench.errors import InputError


def _port(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        v = -1
    if not 0 <= v <= 65535:
        raise argparse.ArgumentTypeError(f"expected a port number in [0, 65535], got "
                                         f"{text[:40]!r}")
    return v


def _token(text: str) -> str:
    if not re.fullmatch(r"[A-Za-z0-9_-]{16,128}", text):
        raise argparse.ArgumentTypeError("expected 16 to 128 characters from A-Z a-z 0-9 _ -")
    return text


def add_arguments(parser: argparse.ArgumentParser, name: str) -> None:
    parser.add_argument("study", help="study file (.toml)")
    parser.add_argument("--host", default="127.0.0.1",
                        help="address to listen on (default 127.0.0.1: this machine only); any "
                             "other address needs an access token")
    parser.add_argument("--port", type=_port, default=8080,
                        help="port (default 8080; 0: any free port)")
    parser.add_argument("--token", type=_token, default=None,
                        help="the access token that controls the robots (default: generated "
                             "when --host is not a loopback address; given here, it is "
                             "required on loopback too)")
    parser.add_argument("--view-token", type=_token, default=None,
                        help="the view-only token (default: generated whenever tokens are "
                             "required)")
    parser.add_argument("--no-surfaces", action="store_true",
                        help="do not compute the workspace, psi-cube and singularity surfaces "
                             "at the start (their toggles then show nothing)")


def run(args) -> int:
    import numpy as np  # noqa: F401 - imported before the threads start

    from workbench.serve.gate import is_loopback, new_token
    from workbench.studies.study import load_study

    host = str(args.host)
    if not re.fullmatch(r"[A-Za-z0-9.:_-]{1,253}", host):
        raise InputError(f"expected a host name or an IP address, got {host[:80]!r}", "--host")
    need = not is_loopback(host) or args.token is not None or args.view_token is not None
    control = (args.token or new_token()) if need else None
    view = (args.view_token or new_token()) if need else None
    if control is not None and control == view:
        raise InputError("the view-only token must differ from the control token",
                         "--view-token")
    study = load_study(args.study)
    from workbench.robots import build_robot

    robots = [build_robot(e.description) for e in study.robots]
    keys = [e.key for e in study.robots]
    return serve(study, robots, keys, host, args.port, control, view,
                 surfaces=not args.no_surfaces)


def _log(msg: str) -> None:
    print(f"serve {time.strftime('%H:%M:%S')}: {msg}", file=sys.stderr, flush=True)


def serve(study, robots, keys, host, port, control, view, surfaces=True, log=_log) -> int:
    """Run the server until SIGTERM or SIGINT; returns 3 then."""
    import asyncio
    import contextlib
    import io
    import signal
    import threading

    import viser

    from workbench.serve.gate import Gate
    from workbench.serve.world import World

    # four threads share the GIL here (viser's event loop, the gate's, the world's worker,
    # the surfaces): hand it over within 0.5 ms instead of 5, so that a drag job waits less
    sys.setswitchinterval(5e-4)
    with contextlib.redirect_stdout(io.StringIO()):     # viser prints its internal URL
        server = viser.ViserServer(host="127.0.0.1", port=0, label=study.name, verbose=False)
    server.gui.configure_theme(control_layout="fixed", control_width="medium",
                               show_share_button=False, show_logo=False)
    gate = Gate(host, port, server.get_port(), control, view, log=log)
    world = World(study, robots, keys, server, gate=gate, log=log)

    # the gate runs on viser's own event loop: a relayed frame then never waits for another
    # thread to get the GIL (one loop, its two servers; 10 clients' drag latency 60 -> 35 ms
    # on a loaded machine); the main thread waits for a signal. viser keeps its loop in
    # ``_event_loop`` (no public accessor): a release without it fails here, loudly.
    loop = server._event_loop
    stop = threading.Event()
    previous = {sig: signal.signal(sig, lambda *_: stop.set())
                for sig in (signal.SIGTERM, signal.SIGINT)}
    try:
        try:
            asyncio.run_coroutine_threadsafe(gate.start(), loop).result(30)
        except OSError as exc:
            raise InputError(f"cannot listen on {host}:{port}: {exc.strerror or exc}",
                             "--port") from None
        shown = host if host not in ("0.0.0.0", "::") else _this_host()
        base = f"http://{'[' + shown + ']' if ':' in shown else shown}:{gate.port}/"
        if control is None:
            print(base, flush=True)
        else:
            print(f"{base}?token={control}", flush=True)
            print(f"{base}?token={view}", flush=True)
        log(f"{study.source}: {len(robots)} robot(s) on {base}"
            + (" (control and view-only URLs above; a client without a token is refused)"
               if control else " (this machine only)"))
        if surfaces:
            def extras():
                try:
                    world.compute_extras()
                except Exception as exc:  # noqa: BLE001 - the toggles then show nothing
                    log(f"surfaces not computed ({type(exc).__name__}: {exc})")
            threading.Thread(target=extras, name="workbench-serve-surfaces",
                             daemon=True).start()
        while not stop.wait(0.5):
            pass
        log("stopping (signal): closing every connection")
        try:
            asyncio.run_coroutine_threadsafe(gate.close(), loop).result(10)
        except Exception as exc:  # noqa: BLE001 - stopping anyway
            log(f"closing the connections: {type(exc).__name__}: {exc}")
    finally:
        for sig, h in previous.items():
            signal.signal(sig, h)
        world.close()
        with contextlib.redirect_stdout(io.StringIO()):
            server.stop()
    log("stopped")
    return 3


def _this_host() -> str:
    import socket

    try:
        return socket.gethostname() or "localhost"
    except OSError:
        return "localhost"
