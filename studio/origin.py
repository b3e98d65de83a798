"""Only the studio's own page may drive it: a same-origin check on every HTTP and websocket request.

Browsers let any web page open a websocket to ``ws://127.0.0.1:PORT`` (there is no CORS for
websockets), so a page the user visits could otherwise drive a studio running on their machine:
edit, upload, start long work. Every request is checked before viser sees it:

* the ``Host`` header must name this machine in a way DNS cannot rebind: ``localhost``, an IP
  literal (``127.0.0.1``, ``[::1]``, a LAN address when the studio is served on one), or the host the
  studio was started with; otherwise 403;
* an ``Origin`` header, which browsers send with every websocket handshake and cross-site request,
  must be the page's own origin, ``http://`` + the Host header; otherwise 403.

Requests without an Origin (a command-line client, a same-origin page load) pass. People who put the
studio behind a proxy name the proxy's origin with ``--allow-origin`` (repeatable).

viser does not expose the websocket server's hooks, so :func:`guarded_server` wraps
``websockets.asyncio.server.serve`` while a :class:`viser.ViserServer` starts (its constructor
blocks until the server listens) and adds the check to viser's own ``process_request``.
"""

from __future__ import annotations

import http
import ipaddress
import logging
import threading
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any
from urllib.parse import urlsplit

log = logging.getLogger(__name__)
_PATCH_LOCK = threading.Lock()


def _hostname(host_header: str) -> str:
    """The hostname of a Host header value ('[::1]:8080' -> '::1', 'localhost:80' -> 'localhost')."""
    h = host_header.strip()
    if h.startswith("["):
        return h[1 : h.find("]")] if "]" in h else h
    return h.rsplit(":", 1)[0] if h.count(":") == 1 else h


def _is_ip(name: str) -> bool:
    try:
        ipaddress.ip_address(name)
    except ValueError:
        return False
    return True


@dataclass(frozen=True)
class OriginPolicy:
    """Which requests the studio answers (module docstring).

    Attributes:
        bind_host: the host the studio was started with (a name there is trusted as a Host header).
        allowed_origins: extra origins accepted as they are, e.g. ``https://studio.example.org``.
    """

    bind_host: str = "127.0.0.1"
    allowed_origins: tuple[str, ...] = ()

    def refusal(self, headers: Any) -> str | None:
        """Why a request with these headers is refused, or None when it is allowed (a Host or Origin
        header given twice is refused: which one a proxy or browser meant cannot be known)."""
        for name in ("Host", "Origin"):
            values = headers.get_all(name) if hasattr(headers, "get_all") else (
                [headers[name]] if name in headers else [])
            if len(values) > 1:
                return f"{len(values)} {name} headers (expected at most one)"
        origin = headers.get("Origin")
        if origin is not None and origin.rstrip("/") in {o.rstrip("/") for o in self.allowed_origins}:
            return None
        host = headers.get("Host")
        if host is None:
            return "no Host header"
        name = _hostname(host).lower()
        if not (name == "localhost" or _is_ip(name) or name == self.bind_host.lower()):
            return f"Host {host!r} is not this machine's address (expected localhost or an IP address)"
        if origin is None:
            return None
        parts = urlsplit(origin)
        if parts.scheme not in ("http", "https") or parts.netloc.lower() != host.lower():
            return f"Origin {origin!r} is not the studio's own page (http://{host})"
        return None

    def wrap(self, inner: Callable[..., Any] | None) -> Callable[..., Any]:
        """A ``process_request`` hook: 403 for a refused request, else ``inner``'s answer."""
        from websockets.datastructures import Headers
        from websockets.http11 import Response

        def process_request(connection: Any, request: Any) -> Any:
            why = self.refusal(request.headers)
            if why is not None:
                log.warning("refused a request for %s: %s", request.path, why)
                body = f"refused: {why}\n".encode()
                return Response(http.HTTPStatus.FORBIDDEN.value, "Forbidden",
                                Headers({"Content-Type": "text/plain; charset=utf-8",
                                         "Content-Length": str(len(body))}), body)
            return inner(connection, request) if inner is not None else None

        return process_request


@contextmanager
def guarded_server(policy: OriginPolicy) -> Iterator[None]:
    """While this is open, every websocket server started gets ``policy``'s check (see module doc)."""
    import websockets.asyncio.server as wss

    original = wss.serve

    def serve(handler: Any, *args: Any, process_request: Any = None, **kwargs: Any) -> Any:
        return original(handler, *args, process_request=policy.wrap(process_request), **kwargs)

    with _PATCH_LOCK:
        wss.serve = serve  # type: ignore[assignment,misc]  # restored below; viser reads it at start
        try:
            yield
        finally:
            wss.serve = original  # type: ignore[misc]


def policy_for(host: str, allowed_origins: Sequence[str] = ()) -> OriginPolicy:
    """The policy of a studio served on ``host``."""
    return OriginPolicy(bind_host=host, allowed_origins=tuple(allowed_origins))


def format_url(host: str, port: int) -> str:
    """The URL a browser on this machine opens: wildcard hosts as loopback, IPv6 in brackets."""
    if host in ("0.0.0.0", ""):
        host = "127.0.0.1"
    elif host == "::":
        host = "::1"
    return f"http://[{host}]:{port}" if ":" in host else f"http://{host}:{port}"
