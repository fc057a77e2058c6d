"""Who may reach the server: bound names, same-origin control, the token, framing headers.

* **Host** (every HTTP request and the WebSocket): the Host header must name the server as bound,
  `127.0.0.1`, `localhost`, `[::1]` or the `--host` name, with the server's port (a missing port
  reads as 80). A page on `evil.example` whose name was re-pointed at 127.0.0.1 (DNS rebinding)
  sends `Host: evil.example:8000` and gets 400. Bound to a wildcard (`0.0.0.0`, `::`), the
  address a connection arrived on is a bound name too.
* **Control POSTs** (`/api/scenario`, `/api/inject`, `/api/reset`): an `Origin` header, where
  a browser sends one, must be `http://<bound name>:<port>` (403 otherwise: another site's page);
  the `Content-Type` must be `application/json` (415 otherwise: a cross-site HTML form can only
  send form and text/plain bodies, and JSON from another origin needs a CORS preflight this server
  never grants), unless the request has neither a body nor a Content-Type (`curl -X POST
  .../api/reset`: nothing to interpret); and the bearer token where one is set (401).
* **Token**: required when the server is bound to anything but loopback, or whenever one is given
  (`--token T` or `$SFE_TOKEN`). Bound off loopback without one, a token is generated and printed
  at start. Loopback is what `ipaddress` calls loopback, the whole 127.0.0.0/8 and ::1, plus the
  name `localhost`: a server bound to 127.0.0.2 is not reachable from another host either.
  Clients send `Authorization: Bearer <token>`; the comparison is constant-time.
* **Every response** carries `Content-Security-Policy: frame-ancestors 'none'`, `X-Frame-Options:
  DENY` (no page may frame the PFD and click its buttons) and `X-Content-Type-Options: nosniff`.

Read-only endpoints (health, limits, scenarios, the stream, the PFD) need no token. The
WebSocket's Host and Origin rules are `SameOrigin.refusal` (used by server/broadcast.py).
"""

from __future__ import annotations

import ipaddress
import json
import os
import secrets
from dataclasses import dataclass
from email.message import Message
from urllib.parse import urlsplit

from server.api_models import error_body

TOKEN_ENV = "SFE_TOKEN"
LOOPBACK_NAMES = ("127.0.0.1", "localhost", "[::1]")
WILDCARD_HOSTS = ("0.0.0.0", "::", "")
CONTROL_PATHS = frozenset({"/api/scenario", "/api/inject", "/api/reset"})
FRAMING_HEADERS = (
    (b"content-security-policy", b"frame-ancestors 'none'"),
    (b"x-frame-options", b"DENY"),
    (b"x-content-type-options", b"nosniff"),
)


def is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False  # a host name other than localhost may resolve anywhere


def resolve_token(host: str, token: str | None) -> tuple[str | None, bool]:
    """(token or None when none is required, whether it was generated here)."""
    token = token or os.environ.get(TOKEN_ENV) or None
    if token is not None:
        return token, False
    if is_loopback(host):
        return None, False
    return secrets.token_urlsafe(24), True


def _host_name(host: str) -> str:
    """A host as it appears in a Host header: IPv6 literals in brackets, lower case."""
    host = host.lower()
    return f"[{host}]" if ":" in host and not host.startswith("[") else host


def _with_port(authority: str) -> str:
    """'name:port' of a Host header or URL authority; a missing port is HTTP's default, 80."""
    authority = authority.lower()
    name, sep, port = authority.rpartition(":")
    if sep and port.isdigit() and not name.endswith(":"):  # not the inside of a bare IPv6 literal
        return authority
    return f"{authority}:80"


@dataclass(frozen=True)
class SameOrigin:
    """The server's own names (see the module docstring) and the extra WebSocket origins."""

    bind_host: str = "127.0.0.1"
    extra_origins: tuple[str, ...] = ()

    def authorities(self, scope) -> frozenset[str]:
        """'name:port' values that address this server on the connection of `scope`."""
        local_host, port = scope.get("server") or ("", 0)
        names = {*LOOPBACK_NAMES, _host_name(self.bind_host)}
        if self.bind_host in WILDCARD_HOSTS and local_host:
            names.add(_host_name(local_host))
        return frozenset(f"{n}:{port}" for n in names)

    def host_refusal(self, scope, headers: dict[str, str]) -> str | None:
        host = headers.get("host")
        if host is not None and _with_port(host) in self.authorities(scope):
            return None
        return f"Host {host!r} is not one of this server's names"

    def same_origin(self, origin: str, scope) -> bool:
        parts = urlsplit(origin)
        return parts.scheme == "http" and bool(parts.netloc) and _with_port(parts.netloc) in self.authorities(scope)

    def origin_refusal(self, scope, headers: dict[str, str], extra: tuple[str, ...] = ()) -> str | None:
        origin = headers.get("origin")
        if origin is None or self.same_origin(origin, scope) or origin in extra or "*" in extra:
            return None
        return f"Origin {origin!r} is not this server's"

    def refusal(self, scope, headers: dict[str, str]) -> str | None:
        """Why a WebSocket handshake is refused (Host, then Origin against the bound names and the
        extra origins, never against the request's own Host), or None."""
        return self.host_refusal(scope, headers) or self.origin_refusal(scope, headers, self.extra_origins)


def is_json(content_type: str | None) -> bool:
    if content_type is None:
        return False
    msg = Message()
    msg["content-type"] = content_type
    return msg.get_content_type() == "application/json"


def _bodiless(headers: dict[str, str]) -> bool:
    return (
        "content-type" not in headers
        and headers.get("content-length", "0") == "0"
        and "transfer-encoding" not in headers
    )


def token_ok(authorization: str | None, token: bytes) -> bool:
    scheme, _, given = (authorization or "").partition(" ")
    return scheme.lower() == "bearer" and secrets.compare_digest(given.strip().encode(), token)


async def send_error(send, status: int, detail: list[dict], error: str, headers=()) -> None:
    """An `sfe/error/v1` answer sent straight from ASGI middleware (before any route runs)."""
    body = json.dumps(error_body(detail, error=error)).encode()
    await send(
        {
            "type": "http.response.start",
            "status": status,
            "headers": [(b"content-type", b"application/json"), (b"content-length", str(len(body)).encode()), *headers],
        }
    )
    await send({"type": "http.response.body", "body": body})


class Gate:
    """ASGI middleware: framing headers on every response, the Host rule on every HTTP request,
    and the Origin, content-type and token rules on control POSTs, in that order (400, 403, 415,
    401), before any body is read. WebSocket scopes pass to the stream, which refuses with a close
    reason the client can read (server/broadcast.py)."""

    def __init__(self, app, policy: SameOrigin, token: str | None):
        self.app, self.policy = app, policy
        self.token = None if token is None else token.encode()

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            return await self.app(scope, receive, send)

        async def framed(message):
            if message["type"] == "http.response.start":
                message = {**message, "headers": [*message.get("headers", []), *FRAMING_HEADERS]}
            await send(message)

        headers = {k.decode("latin-1").lower(): v.decode("latin-1") for k, v in scope.get("headers", [])}
        refusal = self.refusal(scope, headers)
        if refusal is None:
            return await self.app(scope, receive, framed)
        status, field, message, allowed, extra = refusal
        await send_error(framed, status, [{"field": field, "message": message, "allowed": allowed}], message, extra)

    def refusal(self, scope, headers: dict[str, str]):
        """(status, field, message, allowed, extra headers) of a refused request, or None."""
        host = self.policy.host_refusal(scope, headers)
        if host is not None:
            allowed = ", ".join(sorted(self.policy.authorities(scope)))
            return 400, "Host", host, allowed, ()
        if scope["method"] != "POST" or scope["path"] not in CONTROL_PATHS:
            return None
        origin = self.policy.origin_refusal(scope, headers)
        if origin is not None:
            return 403, "Origin", "control endpoint: " + origin, "absent, or this server's own origin", ()
        if not is_json(headers.get("content-type")) and not _bodiless(headers):
            return (
                415,
                "Content-Type",
                f"control endpoint: Content-Type {headers.get('content-type')!r}",
                "application/json",
                (),
            )
        if self.token is not None and not token_ok(headers.get("authorization"), self.token):
            return (
                401,
                "Authorization",
                "control endpoint: token missing or wrong",
                "Bearer <token>",
                ((b"www-authenticate", b"Bearer"),),
            )
        return None
