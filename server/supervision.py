"""What has failed in the server's loop, and how a frame says so (issue 17, supervised runtime).

Each part of the runtime (server/runtime.py) records its failure where it happens, as a `Fault`
of its component, and clears it when the part works again (restarted or retried). Every frame the
loop publishes carries the faults of the moment in its status and `status_reasons`: a `failed`
fault makes the frame `failed` (no bands, phi_max null, as any failed frame: docs/INTERFACES.md),
a `degraded` one turns `ok` into `degraded`.
"""

from __future__ import annotations

import threading
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Literal

from core.estimator.frame import LimitsFrame, Tape

Severity = Literal["degraded", "failed"]


@dataclass(frozen=True)
class Fault:
    severity: Severity
    reason: str


class Faults:
    """component -> its current Fault; any thread."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._faults: dict[str, Fault] = {}

    def set(self, component: str, severity: Severity, reason: str) -> None:
        with self._lock:
            self._faults[component] = Fault(severity, reason)

    def clear(self, component: str) -> None:
        with self._lock:
            self._faults.pop(component, None)

    def snapshot(self) -> dict[str, Fault]:
        with self._lock:
            return dict(self._faults)


def failed_frame(frame: LimitsFrame, reasons: list[str]) -> LimitsFrame:
    """The frame as `failed`: the limits it showed are not known to hold any more."""
    empty = Tape(amber=[], red=[])
    return frame.model_copy(
        update={
            "status": "failed",
            "status_reasons": reasons,
            "speed_tape": empty,
            "vs_tape": empty,
            "bank": frame.bank.model_copy(update={"phi_max_deg": None}),
        }
    )


def with_faults(frame: LimitsFrame, faults: Iterable[Fault]) -> LimitsFrame:
    """The frame with the faults' reasons after its own (each once: a failed computation re-publishes
    the last frame, which carries them already), and its status no better than theirs."""
    faults = list(faults)
    if not faults:
        return frame
    reasons = frame.status_reasons + [f.reason for f in faults if f.reason not in frame.status_reasons]
    if frame.status == "failed" or any(f.severity == "failed" for f in faults):
        return failed_frame(frame, reasons)
    return frame.model_copy(update={"status": "degraded", "status_reasons": reasons})


def stale_reason(age_s: float, limit_s: float) -> str:
    return f"frame loop stalled: no new frame for {age_s:.1f} s (limit {limit_s:g} s)"
