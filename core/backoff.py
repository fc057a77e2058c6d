"""Restart delays that grow while something keeps failing (supervised workers and threads)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass
class Backoff:
    """initial_s, then factor times the previous delay, at most max_s; `succeeded` starts over.
    A failure that repeats at once (a worker dying in its start-up) is retried ever less often
    instead of in a tight loop that fills the log and takes the CPU from the frame loop."""

    initial_s: float = 0.5
    max_s: float = 30.0
    factor: float = 2.0
    failures: int = 0

    def failed(self) -> float:
        """The delay before the next try, counting this failure."""
        delay = min(self.max_s, self.initial_s * self.factor**self.failures)
        self.failures += 1
        return delay

    def succeeded(self) -> None:
        self.failures = 0
