"""WebSocket fan-out of the `limits` frames (`WS /ws/pfd`).

One slow or dead client never delays the others: each client has a queue of the newest
`queue_frames` frames not yet sent (a full queue drops its oldest) and its own sender task; a send
that does not complete within `send_timeout_s` drops that client. The queue is a few frames deep,
not one, because publishes arrive through `loop.call_soon_threadsafe` from the runtime's frame
thread: when the event loop is starved (the GIL held by the simulator, estimator and identifier
threads on a busy machine) two or more publishes run back to back before any sender task does, and
a one-frame slot would lose all but the last of them for every client alike. A new client gets
the latest frame at once (snapshot), then every frame. Frames are serialised once, in the
runtime's thread, and the same text goes to every client; each carries the runtime's sequence
number `seq`, so a client sees what it skipped.

The stream is read-only: a client that sends anything is closed with code 1003 and a reason.

Admission. A refused handshake is accepted and at once closed with a code and a reason the client
can read (a bare HTTP 403 before the handshake tells a browser nothing):
* 1008 (policy): a Host that is not one of the server's names, or an Origin that is not the
  server's own (`http://<bound name>:<port>`) nor one of `--allow-origin` (cross-site WebSocket
  hijacking; checked against the bound names, never against the request's own Host header);
  requests without an Origin (non-browser clients) pass (server/security.py).
* 1013 (try again later): `max_clients` connected, or `max_per_address` from the client's address.
A client that does not read is dropped: a send that does not complete within `send_timeout_s`
(2 s), or a keepalive ping unanswered for the `sfe serve` ping interval plus timeout (uvicorn's
ws_ping_interval / ws_ping_timeout, 5 s + 5 s), whichever comes first.
"""

from __future__ import annotations

import asyncio
import logging
from collections import Counter, deque
from dataclasses import dataclass, field

from starlette.websockets import WebSocket, WebSocketDisconnect, WebSocketState

from server.security import SameOrigin

log = logging.getLogger("sfe.broadcast")

CLOSE_UNSUPPORTED_DATA = 1003
CLOSE_POLICY_VIOLATION = 1008
CLOSE_TRY_AGAIN = 1013
MAX_REASON_BYTES = 123
LOOPBACK_ONLY = SameOrigin()  # bound to 127.0.0.1, no extra origins
# A stalled loop's back-to-back publishes up to 4 deep reach every client; a client that reads
# slower than the frame rate is at most 4 frames (160 ms at 25 Hz) behind before it skips. The
# queues hold references to the one serialised text per frame, so their memory is that of 4 frames.
QUEUE_FRAMES = 4


@dataclass(eq=False)
class Client:
    ws: WebSocket
    peer: str
    queue_frames: int = QUEUE_FRAMES
    queue: deque[str] = field(init=False)
    ready: asyncio.Event = field(default_factory=asyncio.Event)
    sent: int = 0
    skipped: int = 0

    def __post_init__(self) -> None:
        self.queue = deque(maxlen=self.queue_frames)

    def offer(self, text: str) -> bool:
        """Queue a frame; True when that pushed out the oldest one, not yet sent."""
        full = len(self.queue) == self.queue_frames
        self.skipped += full
        self.queue.append(text)
        self.ready.set()
        return full


class Hub:
    """Holds the latest frame and the connected clients; lives on the event loop."""

    def __init__(
        self,
        send_timeout_s: float = 2.0,
        policy: SameOrigin = LOOPBACK_ONLY,
        max_clients: int = 256,
        max_per_address: int = 32,
        queue_frames: int = QUEUE_FRAMES,
    ):
        self.send_timeout_s = send_timeout_s
        self.queue_frames = queue_frames
        self.policy = policy
        self.max_clients, self.max_per_address = max_clients, max_per_address
        self.clients: set[Client] = set()
        self.per_address: Counter[str] = Counter()
        self.latest_text: str | None = None
        self.latest: dict | None = None
        self.dropped = 0
        self.rejected = 0
        self.skipped = 0

    def publish(self, frame: dict, text: str) -> None:
        """Called on the event loop (the runtime uses loop.call_soon_threadsafe)."""
        self.latest, self.latest_text = frame, text
        self.skipped += sum(client.offer(text) for client in self.clients)

    def refusal(self, ws: WebSocket, address: str) -> tuple[int, str] | None:
        """(close code, reason) for a handshake that is not admitted, or None."""
        reason = self.policy.refusal(ws.scope, {k.lower(): v for k, v in ws.headers.items()})
        if reason is not None:
            return CLOSE_POLICY_VIOLATION, reason
        if len(self.clients) >= self.max_clients:
            return CLOSE_TRY_AGAIN, f"too many clients (limit {self.max_clients}); retry later"
        if self.per_address[address] >= self.max_per_address:
            return CLOSE_TRY_AGAIN, f"too many connections from {address} (limit {self.max_per_address}); retry later"
        return None

    async def serve(self, ws: WebSocket) -> None:
        address = ws.client.host if ws.client else "?"
        refused = self.refusal(ws, address)
        await ws.accept()
        if refused is not None:
            self.rejected += 1
            log.warning("websocket from %s refused: %s", address, refused[1])
            client = Client(ws=ws, peer=address)
            await self._close(client, *refused)
            return
        client = Client(ws=ws, peer=f"{address}:{ws.client.port}" if ws.client else "?", queue_frames=self.queue_frames)
        if self.latest_text is not None:
            client.offer(self.latest_text)  # snapshot on connect
        self.clients.add(client)
        self.per_address[address] += 1
        log.info("websocket client %s connected (%d clients)", client.peer, len(self.clients))
        sender = asyncio.create_task(self._send_loop(client))
        receiver = asyncio.create_task(self._receive_loop(client))
        try:
            await asyncio.wait({sender, receiver}, return_when=asyncio.FIRST_COMPLETED)
        finally:
            self.clients.discard(client)
            self.per_address[address] -= 1
            if self.per_address[address] <= 0:
                del self.per_address[address]
            for task in (sender, receiver):
                task.cancel()
            await asyncio.gather(sender, receiver, return_exceptions=True)
            log.info(
                "websocket client %s gone after %d frames, %d skipped (%d clients)",
                client.peer,
                client.sent,
                client.skipped,
                len(self.clients),
            )

    async def _send_loop(self, client: Client) -> None:
        while True:
            await client.ready.wait()
            client.ready.clear()
            while client.queue:
                if not await self._send(client, client.queue.popleft()):
                    return

    async def _send(self, client: Client, text: str) -> bool:
        """Send one frame; False when the client is gone or was dropped for not reading."""
        try:
            await asyncio.wait_for(client.ws.send_text(text), self.send_timeout_s)
        except TimeoutError:
            self.dropped += 1
            log.warning("websocket client %s stuck for %.1f s: dropped", client.peer, self.send_timeout_s)
            await self._close(client, CLOSE_POLICY_VIOLATION, "send timeout: client does not read")
            return False
        except (WebSocketDisconnect, RuntimeError, OSError):
            return False
        client.sent += 1
        return True

    async def _receive_loop(self, client: Client) -> None:
        while True:
            msg = await client.ws.receive()
            if msg["type"] == "websocket.disconnect":
                return
            log.info("websocket client %s sent a message on the read-only stream: closed", client.peer)
            await self._close(
                client, CLOSE_UNSUPPORTED_DATA, "read-only stream: /ws/pfd accepts no messages (use the REST API)"
            )
            return

    async def _close(self, client: Client, code: int, reason: str) -> None:
        if client.ws.application_state == WebSocketState.CONNECTED:
            # RFC 6455 5.5: a control frame's payload is at most 125 bytes, 2 of them the code
            reason = reason.encode()[:MAX_REASON_BYTES].decode(errors="ignore")
            try:
                await asyncio.wait_for(client.ws.close(code=code, reason=reason), 1.0)
            except (TimeoutError, RuntimeError, OSError):
                pass

    def stats(self) -> dict:
        return {
            "clients": len(self.clients),
            "dropped": self.dropped,
            "rejected": self.rejected,
            "skipped": self.skipped,
        }
