"""The WebSocket fan-out's slow-client rules (issue 5), on the Hub itself with in-memory sockets.

The end-to-end test in test_server_api.py shows a never-reading TCP client does not disturb the
others, but the kernel's socket buffers absorb its frames for minutes, so it cannot show the drop
itself. Here a socket whose send never completes stands in for a client whose buffers are full.
"""
from __future__ import annotations

import asyncio

from starlette.websockets import WebSocketState

from server.broadcast import CLOSE_POLICY_VIOLATION, Hub


class MemorySocket:
    """The part of starlette's WebSocket the Hub uses. `stuck`: send_text never returns."""

    def __init__(self, stuck: bool = False):
        self.stuck = stuck
        self.headers: dict[str, str] = {"host": "127.0.0.1:8000"}
        self.scope = {"server": ("127.0.0.1", 8000)}
        self.client = None
        self.received: list[str] = []
        self.closed_with: tuple[int, str] | None = None
        self.application_state = WebSocketState.CONNECTING
        self._gone = asyncio.Event()

    async def accept(self):
        self.application_state = WebSocketState.CONNECTED

    async def send_text(self, text: str):
        if self.stuck:
            await asyncio.Event().wait()
        self.received.append(text)

    async def receive(self):
        await self._gone.wait()
        return {"type": "websocket.disconnect"}

    async def close(self, code: int, reason: str):
        self.closed_with = (code, reason)
        self.application_state = WebSocketState.DISCONNECTED
        self._gone.set()

    def hang_up(self):
        self._gone.set()


async def _fan_out(frames: int, rate_hz: float, send_timeout_s: float):
    hub = Hub(send_timeout_s=send_timeout_s)
    good, stuck = MemorySocket(), MemorySocket(stuck=True)
    sessions = [asyncio.create_task(hub.serve(ws)) for ws in (good, stuck)]
    await asyncio.sleep(0)
    clients_at_start = len(hub.clients)
    for seq in range(frames):
        hub.publish({"seq": seq}, f'{{"seq": {seq}}}')
        await asyncio.sleep(1.0 / rate_hz)
    await asyncio.sleep(0.05)
    clients_at_end = len(hub.clients)
    good.hang_up()
    await asyncio.wait_for(asyncio.gather(*sessions), 2.0)
    return hub, good, stuck, clients_at_start, clients_at_end


def test_stuck_client_is_dropped_after_the_send_timeout_and_the_other_gets_every_frame():
    hub, good, stuck, at_start, at_end = asyncio.run(_fan_out(frames=40, rate_hz=50.0, send_timeout_s=0.2))
    assert at_start == 2
    assert hub.dropped == 1 and at_end == 1
    assert stuck.closed_with is not None and stuck.closed_with[0] == CLOSE_POLICY_VIOLATION
    assert "does not read" in stuck.closed_with[1]
    assert stuck.received == []
    assert good.received == [f'{{"seq": {k}}}' for k in range(40)]
    assert hub.stats() == {"clients": 0, "dropped": 1, "rejected": 0}
