"""HTTP connections that never finish their request head are closed (issue 17 item 5).

uvicorn times a connection out only between requests (`timeout_keep_alive`, armed after a
response): a connection that opens and sends nothing, or sends a request head a few bytes at a
time and never its blank line (slowloris), stays open for good, and a few hundred of them hold
file descriptors and a place under `limit_concurrency`. `HeadTimeoutProtocol` (passed to
`uvicorn.run(http=...)` by `sfe serve`) closes a connection whose request head is not complete
`HEAD_TIMEOUT_S` after the connection opened, or after the first byte of a later request on a
kept-alive connection. The deadline is not moved by bytes that arrive meanwhile, so trickling a
header line now and then does not keep a connection open. Bodies, responses and WebSocket
streams (upgraded once their head is complete) are not timed here.
"""

from __future__ import annotations

import asyncio
import logging

from uvicorn.protocols.http.httptools_impl import HttpToolsProtocol

log = logging.getLogger("sfe.serve")

HEAD_TIMEOUT_S = 5.0


class HeadTimeoutProtocol(HttpToolsProtocol):
    """uvicorn's httptools protocol (what `uvicorn[standard]` runs) with a request-head deadline."""

    head_timeout_s = HEAD_TIMEOUT_S
    _head_timer: asyncio.TimerHandle | None = None

    def connection_made(self, transport: asyncio.Transport) -> None:  # type: ignore[override]
        super().connection_made(transport)
        self._arm_head_timer()

    def on_message_begin(self) -> None:
        super().on_message_begin()
        self._arm_head_timer()  # a later request on a kept-alive connection: from its first byte

    def on_headers_complete(self) -> None:
        self._cancel_head_timer()  # before an upgrade hands the transport to the WebSocket protocol
        super().on_headers_complete()

    def connection_lost(self, exc: Exception | None) -> None:
        self._cancel_head_timer()
        super().connection_lost(exc)

    def _arm_head_timer(self) -> None:
        if self._head_timer is None:
            self._head_timer = self.loop.call_later(self.head_timeout_s, self._head_timed_out)

    def _cancel_head_timer(self) -> None:
        if self._head_timer is not None:
            self._head_timer.cancel()
            self._head_timer = None

    def _head_timed_out(self) -> None:
        self._head_timer = None
        if not self.transport.is_closing():
            log.debug("%s: no complete request head within %g s: closed", self.client, self.head_timeout_s)
            self.transport.close()
