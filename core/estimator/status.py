"""Hysteresis on the frame status of the display server: the PFD's status changes only when its
condition has held for a stated time.

`core.estimator.pipeline.frame_status` judges one frame. On a loaded machine an exact re-solve can
take a little longer than the age limit, and a per-frame status flickers between ok and degraded
(57 changes in 344 s of nominal flight before this filter). `StatusFilter` turns the per-frame
judgement into the shown status:

* ok -> degraded once a degraded condition has held for `degrade_hold_s` (2 s): with the 1 s age
  limit, an envelope shown as current may be up to 3 s behind the estimate before ENV DEGRADED;
* degraded -> ok once the frame has been ok for `recover_hold_s` (1 s);
* failed at once, and out of failed at once: a failed frame carries no bands (no trim, or no
  envelope yet), so the status must say so in the same frame, and bands that exist are shown;
* degraded at once when a reason is one that no timing glitch produces (`StatusHold.immediate`:
  the identification adapting to a detected change, or not converged, or an envelope solved for
  another stabilizer / thrust limit / alpha_max than the estimate's, or the air-data monitor's
  suspect airspeed or held sensors, core.estimator.air_data): the envelope may be
  optimistic from that frame on, and the crew must not see `ok` over it;
* ok at once after a degraded frame whose every reason clears at once (`StatusHold.clear_at_once`:
  the identification not converged yet, as in the first seconds of a flight): convergence is the
  identifier's own decision at its 0.5 s updates (the window spans MIN_WINDOW_S and the MAP
  iterations converge), reached once per window, not a timing that could flicker.

While a condition is pending the shown status stays and its reasons are those of the shown status:
an ok frame has no reasons; a degraded frame that is recovering says so and since when.
"""

from __future__ import annotations

from dataclasses import dataclass

from core.estimator.air_data import AIRSPEED_SUSPECT, SENSORS_HELD
from core.estimator.frame import Status
from core.estimator.pipeline import IDENTIFICATION_ADAPTING, IDENTIFICATION_NOT_CONVERGED, RECONFIGURING


@dataclass(frozen=True)
class StatusHold:
    degrade_hold_s: float = 2.0  # a degraded condition must hold this long before ok -> degraded
    recover_hold_s: float = 1.0  # ok must hold this long before degraded -> ok
    # degraded reasons shown at once (prefixes): the estimate itself is in doubt, not its timing
    immediate: tuple[str, ...] = (
        IDENTIFICATION_ADAPTING,
        IDENTIFICATION_NOT_CONVERGED,
        RECONFIGURING,
        AIRSPEED_SUSPECT,
        SENSORS_HELD,
    )
    # degraded reasons after which an ok frame is shown at once (prefixes; module docstring)
    clear_at_once: tuple[str, ...] = (IDENTIFICATION_NOT_CONVERGED,)


class StatusFilter:
    """Per-frame (status, reasons) in, shown (status, reasons) out; one per frame stream."""

    def __init__(self, hold: StatusHold = StatusHold()):
        self.hold = hold
        self.shown: Status | None = None
        self.changes = 0
        self._raw: Status | None = None
        self._raw_since = 0.0
        self._held_reasons: list[str] = []
        self._degraded_reasons: list[str] = []  # the last degraded frame's own reasons

    def reset(self) -> None:
        """A new scenario: the next frame's status is shown as it is."""
        self.shown, self._raw, self._degraded_reasons = None, None, []

    def __call__(self, status: Status, reasons: list[str], now: float) -> tuple[Status, list[str]]:
        if status != self._raw:
            self._raw, self._raw_since = status, now
        held = now - self._raw_since
        clears_at_once = bool(self._degraded_reasons) and all(
            r.startswith(self.hold.clear_at_once) for r in self._degraded_reasons
        )
        if status == "degraded":
            self._degraded_reasons = list(reasons)
        if self.shown is None or status == "failed" or self.shown == "failed":
            new = status
        elif (
            status == "degraded"
            and self.shown == "ok"
            and (held >= self.hold.degrade_hold_s or any(r.startswith(self.hold.immediate) for r in reasons))
        ):
            new = status
        elif status == "ok" and self.shown == "degraded" and (held >= self.hold.recover_hold_s or clears_at_once):
            new = status
        else:
            new = self.shown
        if new != self.shown and self.shown is not None:
            self.changes += 1
        self.shown = new
        if new == status:
            if status == "degraded":
                self._held_reasons = [
                    f"{r} (held {held:.1f} s)" if held >= self.hold.degrade_hold_s else r for r in reasons
                ]
            return new, (self._held_reasons if status == "degraded" else list(reasons))
        if new == "ok":
            return new, []
        # degraded shown, the frame already ok: recovering
        return new, self._held_reasons + [f"clear for {held:.1f} s; ok after {self.hold.recover_hold_s:g} s"]
