"""The front door of ``workbench serve``: tokens, the page, and every client message checked.

viser (the 3D server) authenticates no one and decodes whatever a websocket sends (its limit is
50 MB a message; a share-link request opens a tunnel to a public relay). So viser listens on a
loopback port that only this process uses, and clients reach it through :class:`Gate`, a small
server written on the same ``websockets`` library that:

* answers HTTP itself: ``GET /`` (or ``/index.html``) returns viser's own client page, read
  once from the installed package (one self-contained file: the page fetches nothing else, so
  it works offline); every other path is a 404; no path from a request is ever opened;
* refuses a request without a valid token with 403 *before* any websocket exists, when tokens
  are required (any non-loopback bind, or ``--token`` given): the token comes as ``?token=``
  in the page's URL (the page's answer sets it as a cookie, HttpOnly and SameSite=Strict, which
  the page's websocket then carries) or as ``?token=`` on the websocket URL; compared in
  constant time. A control token moves things; a view-only token only watches;
* opens one upstream websocket to viser per client and relays: viser's frames go to the client
  untouched; each client frame goes through :func:`workbench.serve.messages.check` (type,
  fields, ranges, size) and a rate limit, and only the re-encoded checked message goes on. A
  refused frame is dropped with a log line (at most one line a second per client, with a
  count); the connection stays open. A frame over :data:`HARD_LIMIT` closes that client's
  connection (websockets does, code 1009), nobody else's;
* caps the clients at :data:`MAX_CLIENTS`.

The 3D server learns each client's role through :meth:`Gate.role_of_upstream`: the gate keeps
the local port of each upstream connection it opened, with that client's role; a connection to
viser that the gate did not open has no role and is closed by the world.
"""

from __future__ import annotations

import asyncio
import hmac
import http
import ipaddress
import secrets
import time
from collections import Counter
from pathlib import Path
from urllib.parse import parse_qs, urlsplit

from workbench.serve import messages

#: frames larger than this close the sender's connection (websockets' own limit)
HARD_LIMIT = 1 << 20
#: most clients at once
MAX_CLIENTS = 64
#: sustained client messages a second, and the burst allowed above it
RATE, BURST = 240.0, 480.0


def new_token() -> str:
    """A URL-safe random token (128 bits)."""
    return secrets.token_urlsafe(16)


def is_loopback(host: str) -> bool:
    """True for 127.0.0.0/8, ::1 and ``localhost``."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def client_page() -> bytes:
    """viser's client page (``client/build/index.html`` of the installed package)."""
    import viser

    return (Path(viser.__file__).resolve().parent / "client" / "build" / "index.html").read_bytes()


class _Bucket:
    def __init__(self, rate: float = RATE, burst: float = BURST):
        self.rate, self.burst, self.level, self.t = rate, burst, burst, time.monotonic()

    def take(self) -> bool:
        now = time.monotonic()
        self.level = min(self.burst, self.level + (now - self.t) * self.rate)
        self.t = now
        if self.level >= 1.0:
            self.level -= 1.0
            return True
        return False


class Gate:
    """The public server (see the module doc).

    Parameters
    ----------
    host, port : str, int
        Where clients connect (port 0: any free port; :attr:`port` is the bound one).
    upstream_port : int
        viser's port on 127.0.0.1.
    control_token, view_token : str or None
        None for both: no token is asked for (loopback only).
    log : callable(str)
    """

    def __init__(self, host: str, port: int, upstream_port: int, control_token=None,
                 view_token=None, log=print):
        self.host, self.port, self.upstream_port = host, int(port), int(upstream_port)
        self.control_token, self.view_token = control_token, view_token
        self.log = log
        self.page = client_page()
        self._roles: dict[int, tuple[str, str]] = {}   # upstream local port -> (role, peer)
        #: the page's widgets, ``{uuid: kind}`` (see :func:`messages.check`), kept by the world
        self.widgets: dict[str, tuple] = {}
        self._n = 0
        self._server = None

    # --- who is who ---------------------------------------------------------------------------
    def role_of_upstream(self, local_port: int):
        """``(role, peer)`` of the client whose upstream connection has local port
        ``local_port``, or None (not a connection this gate opened)."""
        return self._roles.get(int(local_port))

    def _role(self, request) -> str | None:
        if self.control_token is None and self.view_token is None:
            return "control"
        given = self._token(request)
        if given is None:
            return None
        if self.control_token and hmac.compare_digest(given, self.control_token):
            return "control"
        if self.view_token and hmac.compare_digest(given, self.view_token):
            return "view"
        return None

    def _token(self, request) -> str | None:
        q = parse_qs(urlsplit(request.path).query).get("token")
        if q:
            return q[0][:200]
        cookie = request.headers.get("Cookie", "")
        for part in cookie.split(";"):
            k, _, v = part.strip().partition("=")
            if k == self._cookie_name():
                return v[:200]
        return None

    def _cookie_name(self) -> str:
        return f"wb_token_{self.port}"

    # --- HTTP ---------------------------------------------------------------------------------
    def _process_request(self, connection, request):
        from websockets.datastructures import Headers
        from websockets.http11 import Response

        peer = _peer(connection)
        path = urlsplit(request.path).path
        upgrade = request.headers.get("Upgrade", "").lower() == "websocket"
        role = self._role(request)
        if role is None:
            self.log(f"refused {peer}: {'websocket' if upgrade else 'page'} without a valid "
                     "token")
            return connection.respond(http.HTTPStatus.FORBIDDEN,
                                      "403: this page needs its access token (the URL that "
                                      "`workbench serve` printed)\n")
        if upgrade:
            if len(self._roles) >= MAX_CLIENTS:
                self.log(f"refused {peer}: {MAX_CLIENTS} clients already")
                return connection.respond(http.HTTPStatus.SERVICE_UNAVAILABLE,
                                          "503: too many clients\n")
            connection.wb_role = role
            return None
        if path not in ("/", "/index.html"):
            return connection.respond(http.HTTPStatus.NOT_FOUND, "404\n")
        headers = Headers({"Content-Type": "text/html; charset=utf-8",
                           "Content-Length": str(len(self.page)),
                           "Cache-Control": "no-store",
                           "X-Content-Type-Options": "nosniff",
                           "Referrer-Policy": "no-referrer"})
        token = self._token(request)
        if token is not None:
            headers["Set-Cookie"] = (f"{self._cookie_name()}={token}; Path=/; HttpOnly; "
                                     "SameSite=Strict")
        return Response(http.HTTPStatus.OK, "OK", headers, self.page)

    # --- websocket ----------------------------------------------------------------------------
    async def _handler(self, client):
        from websockets.asyncio.client import connect
        from websockets.exceptions import ConnectionClosed

        role = getattr(client, "wb_role", None)
        peer = _peer(client)
        if role is None:               # never: _process_request refused it
            await client.close(4003, "no role")
            return
        subs = [client.subprotocol] if client.subprotocol else None
        try:
            upstream = await connect(f"ws://127.0.0.1:{self.upstream_port}/", subprotocols=subs,
                                     max_size=None, compression=None, open_timeout=10,
                                     ping_interval=None)
        except (OSError, asyncio.TimeoutError) as exc:
            self.log(f"client {peer}: the 3D server did not answer ({exc})")
            await client.close(1011, "3D server unavailable")
            return
        local = upstream.local_address[1]
        self._roles[local] = (role, peer)
        dropped = {"why": Counter(), "last": 0.0}
        bucket = _Bucket()

        def say():
            why = dropped["why"]
            n = sum(why.values())
            self.log(f"client {peer} ({role}): dropped {n} message{'s' if n != 1 else ''}: "
                     + "; ".join(f"{k} ({c}×)" if c > 1 else k
                                 for k, c in why.most_common(6))
                     + ("; ..." if len(why) > 6 else ""))
            why.clear()
            dropped["last"] = time.monotonic()

        def drop(why: str):
            dropped["why"][why] += 1
            if time.monotonic() - dropped["last"] >= 1.0:
                say()

        async def up():
            import msgspec

            async for raw in client:
                if not bucket.take():
                    drop(f"over the rate limit ({RATE:g} a second)")
                    continue
                try:
                    msg = messages.check(raw, role, self.widgets)
                except messages.Refused as exc:
                    drop(str(exc))
                    continue
                await upstream.send(msgspec.msgpack.encode(msg))

        async def down():
            async for raw in upstream:
                await client.send(raw)

        tasks = [asyncio.create_task(up()), asyncio.create_task(down())]
        try:
            done, _ = await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
            for t in done:
                exc = t.exception()
                if exc is not None and not isinstance(exc, ConnectionClosed):
                    self.log(f"client {peer}: connection ended ({type(exc).__name__}: {exc})")
        finally:
            for t in tasks:
                t.cancel()
            await asyncio.gather(*tasks, return_exceptions=True)
            if dropped["why"]:
                say()
            await upstream.close()
            code = upstream.close_code if upstream.close_code not in (None, 1005, 1006) else 1000
            await client.close(code, (upstream.close_reason or "")[:120])
            self._roles.pop(local, None)

    async def start(self):
        from websockets.asyncio.server import serve

        self._server = await serve(
            self._handler, self.host, self.port, process_request=self._process_request,
            select_subprotocol=lambda _conn, offered: next(
                (p for p in offered if p.startswith("viser-v")), None),
            max_size=HARD_LIMIT, compression=None, ping_interval=20, ping_timeout=20,
            max_queue=64)
        self.port = self._server.sockets[0].getsockname()[1]
        return self

    async def close(self):
        if self._server is not None:
            self._server.close()
            await self._server.wait_closed()


def _peer(connection) -> str:
    try:
        a = connection.remote_address
        return f"{a[0]}:{a[1]}"
    except (AttributeError, TypeError, IndexError, OSError):
        return "?"
