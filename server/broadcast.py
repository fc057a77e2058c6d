"""WebSocket fan-out of the `limits` frames (`WS /ws/pfd`).

One slow or dead client never delays the others: each client has a latest-frame slot (a newer
frame overwrites one not yet sent) and its own sender task; a send that does not complete within
`send_timeout_s` drops that client. A new client gets the latest frame at once (snapshot), then
every frame. Frames are serialised once, in the runtime's thread, and the same text goes to every
client; each carries the runtime's sequence number `seq`, so a client sees what it skipped.

The stream is read-only: a client that sends anything is closed with code 1003 and a reason.
`Origin` is checked before the handshake is accepted (cross-site WebSocket hijacking): allowed are
requests without an Origin (non-browser clients), same-origin pages (Origin host equals the Host
header) and the configured `allowed_origins`.
"""
from __future__ import annotations

import asyncio
import logging
from dataclasses import dataclass, field
from urllib.parse import urlsplit

from starlette.websockets import WebSocket, WebSocketDisconnect, WebSocketState

log = logging.getLogger("sfe.broadcast")

CLOSE_UNSUPPORTED_DATA = 1003
CLOSE_POLICY_VIOLATION = 1008
CLOSE_TRY_AGAIN = 1013


@dataclass(eq=False)
class Client:
    ws: WebSocket
    peer: str
    slot: str | None = None
    ready: asyncio.Event = field(default_factory=asyncio.Event)
    sent: int = 0
    overwritten: int = 0

    def offer(self, text: str) -> None:
        if self.slot is not None:
            self.overwritten += 1
        self.slot = text
        self.ready.set()


def origin_allowed(origin: str | None, host: str | None, allowed_origins: tuple[str, ...]) -> bool:
    if origin is None:
        return True
    if origin in allowed_origins or "*" in allowed_origins:
        return True
    parts = urlsplit(origin)
    return bool(host) and parts.scheme in ("http", "https") and parts.netloc == host


class Hub:
    """Holds the latest frame and the connected clients; lives on the event loop."""

    def __init__(self, send_timeout_s: float = 2.0, allowed_origins: tuple[str, ...] = (),
                 max_clients: int = 256):
        self.send_timeout_s = send_timeout_s
        self.allowed_origins = allowed_origins
        self.max_clients = max_clients
        self.clients: set[Client] = set()
        self.latest_text: str | None = None
        self.latest: dict | None = None
        self.dropped = 0
        self.rejected = 0

    def publish(self, frame: dict, text: str) -> None:
        """Called on the event loop (the runtime uses loop.call_soon_threadsafe)."""
        self.latest, self.latest_text = frame, text
        for client in self.clients:
            client.offer(text)

    async def serve(self, ws: WebSocket) -> None:
        origin = ws.headers.get("origin")
        if not origin_allowed(origin, ws.headers.get("host"), self.allowed_origins):
            self.rejected += 1
            log.warning("websocket from origin %r rejected", origin)
            await ws.close(code=CLOSE_POLICY_VIOLATION, reason=f"origin {origin!r} not allowed")
            return
        if len(self.clients) >= self.max_clients:
            self.rejected += 1
            await ws.close(code=CLOSE_TRY_AGAIN, reason=f"too many clients (limit {self.max_clients})")
            return
        await ws.accept()
        client = Client(ws=ws, peer=f"{ws.client.host}:{ws.client.port}" if ws.client else "?")
        if self.latest_text is not None:
            client.offer(self.latest_text)          # snapshot on connect
        self.clients.add(client)
        log.info("websocket client %s connected (%d clients)", client.peer, len(self.clients))
        sender = asyncio.create_task(self._send_loop(client))
        receiver = asyncio.create_task(self._receive_loop(client))
        try:
            await asyncio.wait({sender, receiver}, return_when=asyncio.FIRST_COMPLETED)
        finally:
            self.clients.discard(client)
            for task in (sender, receiver):
                task.cancel()
            await asyncio.gather(sender, receiver, return_exceptions=True)
            log.info("websocket client %s gone after %d frames (%d clients)", client.peer, client.sent,
                     len(self.clients))

    async def _send_loop(self, client: Client) -> None:
        while True:
            await client.ready.wait()
            client.ready.clear()
            text, client.slot = client.slot, None
            try:
                await asyncio.wait_for(client.ws.send_text(text), self.send_timeout_s)
            except asyncio.TimeoutError:
                self.dropped += 1
                log.warning("websocket client %s stuck for %.1f s: dropped", client.peer, self.send_timeout_s)
                await self._close(client, CLOSE_POLICY_VIOLATION, "send timeout: client does not read")
                return
            except (WebSocketDisconnect, RuntimeError, OSError):
                return
            client.sent += 1

    async def _receive_loop(self, client: Client) -> None:
        while True:
            msg = await client.ws.receive()
            if msg["type"] == "websocket.disconnect":
                return
            log.info("websocket client %s sent a message on the read-only stream: closed", client.peer)
            await self._close(client, CLOSE_UNSUPPORTED_DATA,
                              "read-only stream: /ws/pfd accepts no messages (use the REST API)")
            return

    async def _close(self, client: Client, code: int, reason: str) -> None:
        if client.ws.application_state == WebSocketState.CONNECTED:
            try:
                await asyncio.wait_for(client.ws.close(code=code, reason=reason), 1.0)
            except (asyncio.TimeoutError, RuntimeError, OSError):
                pass

    def stats(self) -> dict:
        return {"clients": len(self.clients), "dropped": self.dropped, "rejected": self.rejected}
