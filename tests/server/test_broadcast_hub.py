"""The WebSocket fan-out's slow-client rules and frame queues (issue 17 item 5 and the soak's
delivery goal), on the Hub itself with in-memory sockets.

The end-to-end test in test_server_api.py shows a never-reading TCP client does not disturb the
others, but the kernel's socket buffers absorb its frames for minutes, so it cannot show the drop
itself. Here a socket whose send never completes stands in for a client whose buffers are full.
"""

from __future__ import annotations

import asyncio

from starlette.websockets import WebSocketState

from server.broadcast import CLOSE_POLICY_VIOLATION, QUEUE_FRAMES, Hub


class MemorySocket:
    """The part of starlette's WebSocket the Hub uses. `stuck`: send_text never returns."""

    def __init__(self, stuck: bool = False, send_s: float = 0.0):
        self.stuck, self.send_s = stuck, send_s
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
        if self.send_s:
            await asyncio.sleep(self.send_s)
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
    stats = hub.stats()
    assert stats.pop("skipped") > 0  # the stuck client's full queue, until it was dropped
    assert stats == {"clients": 0, "dropped": 1, "rejected": 0}


def frame(seq: int) -> str:
    return f'{{"seq": {seq}}}'


async def _publish_in_bursts(hub: Hub, ws: MemorySocket, bursts: int, burst: int, pause_s: float) -> tuple[int, int]:
    """`bursts` x `burst` frames, each burst published back to back without yielding to the event
    loop, as the runtime's call_soon_threadsafe publishes run when the loop was starved; the
    client is hung up once it has caught up. Returns (frames published, the deepest client queue
    seen after a publish)."""
    session = asyncio.create_task(hub.serve(ws))
    await asyncio.sleep(0)
    seq = deepest = 0
    for _ in range(bursts):
        for _ in range(burst):
            hub.publish({"seq": seq}, frame(seq))
            seq += 1
            deepest = max([deepest, *(len(c.queue) for c in hub.clients)])
        await asyncio.sleep(pause_s)
    await asyncio.sleep(0.2)
    ws.hang_up()
    await asyncio.wait_for(session, 2.0)
    return seq, deepest


def test_back_to_back_publishes_reach_every_client():
    """Two publishes that run before the client's sender does: a one-frame slot (queue_frames=1,
    the stream before this queue) loses the first of each pair (the soak's 99.754 % delivery, the
    same frames missing at every client); the hub's queue delivers them all."""
    slot = MemorySocket()
    asyncio.run(_publish_in_bursts(Hub(queue_frames=1), slot, bursts=50, burst=2, pause_s=0.005))
    assert slot.received == [frame(k) for k in range(1, 100, 2)]

    hub, ws = Hub(), MemorySocket()
    published, _ = asyncio.run(_publish_in_bursts(hub, ws, bursts=50, burst=QUEUE_FRAMES, pause_s=0.005))
    assert ws.received == [frame(k) for k in range(published)]
    assert hub.skipped == 0


def test_a_slow_reader_gets_the_newest_frames_and_its_queue_stays_bounded():
    """A client whose sends take 30 ms while frames come every 5 ms: not dropped (each send
    completes within the send timeout), it skips the oldest frames of its full queue, receives
    frames in order, ends with the newest, and every frame is either sent or counted skipped."""
    hub, ws = Hub(), MemorySocket(send_s=0.03)
    published, deepest = asyncio.run(_publish_in_bursts(hub, ws, bursts=100, burst=1, pause_s=0.005))
    seqs = [int(text.split()[1].rstrip("}")) for text in ws.received]
    assert seqs == sorted(set(seqs)) and seqs[-1] == published - 1
    assert deepest == QUEUE_FRAMES
    assert 0 < hub.skipped == published - len(seqs)
    assert hub.dropped == 0
