"""Token for the control endpoints (`POST /api/scenario`, `/api/inject`, `/api/reset`).

A token is required when the server is bound to anything but loopback, or whenever one is given
(`--token T` or `$SFE_TOKEN`). Bound off loopback without one, a token is generated and printed at
start. Clients send `Authorization: Bearer <token>`; the comparison is constant-time
(`secrets.compare_digest`). Read-only endpoints (health, limits, scenarios, the stream, the PFD)
stay open.
"""
from __future__ import annotations

import ipaddress
import os
import secrets

from fastapi import HTTPException, Request

TOKEN_ENV = "SFE_TOKEN"


def is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False     # a host name other than localhost may resolve anywhere


def resolve_token(host: str, token: str | None) -> tuple[str | None, bool]:
    """(token or None when none is required, whether it was generated here)."""
    token = token or os.environ.get(TOKEN_ENV) or None
    if token is not None:
        return token, False
    if is_loopback(host):
        return None, False
    return secrets.token_urlsafe(24), True


class TokenGuard:
    """FastAPI dependency: 401 unless the request carries the bearer token (when one is set)."""

    def __init__(self, token: str | None):
        self._token = None if token is None else token.encode()

    @property
    def required(self) -> bool:
        return self._token is not None

    def __call__(self, request: Request) -> None:
        if self._token is None:
            return
        scheme, _, given = request.headers.get("authorization", "").partition(" ")
        if scheme.lower() != "bearer" or not secrets.compare_digest(given.strip().encode(), self._token):
            raise HTTPException(status_code=401, detail="control endpoint: send 'Authorization: Bearer <token>'",
                                headers={"WWW-Authenticate": "Bearer"})
