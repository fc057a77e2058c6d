"""Status hysteresis (core/estimator/status.py): the shown status changes only after its condition
has held for the stated time; failed passes at once both ways; the reasons say which."""

from __future__ import annotations

import pytest

from core.estimator.status import StatusFilter, StatusHold

LAG = "envelope lags the estimate by 1.4 s (limit 1 s)"


def run(filter_: StatusFilter, timeline, dt=0.04):
    """Feed (status, reasons, duration_s) spans at 25 Hz; returns [(t, shown, reasons)]."""
    out, t = [], 0.0
    for status, reasons, duration in timeline:
        for _ in range(round(duration / dt)):
            out.append((t, *filter_(status, reasons, t)))
            t += dt
    return out


def test_short_lags_do_not_flicker():
    """Lags of 1.6 s every 3 s (the flicker seen before the filter): ok throughout, no change."""
    f = StatusFilter()
    frames = run(f, [("ok", [], 1.4), ("degraded", [LAG], 1.6)] * 20)
    assert {s for _, s, _ in frames} == {"ok"}
    assert all(r == [] for _, _, r in frames)
    assert f.changes == 0


def test_degraded_after_the_hold_and_ok_after_recovery():
    f = StatusFilter(StatusHold(degrade_hold_s=2.0, recover_hold_s=1.0))
    frames = run(f, [("ok", [], 1.0), ("degraded", [LAG], 3.0), ("ok", [], 2.0)])
    first_degraded = next(t for t, s, _ in frames if s == "degraded")
    back_ok = next(t for t, s, _ in frames if t > first_degraded and s == "ok")
    assert first_degraded == pytest.approx(1.0 + 2.0, abs=0.041)
    assert back_ok == pytest.approx(4.0 + 1.0, abs=0.041)
    held = [r for t, s, r in frames if s == "degraded" and t < 4.0]
    assert held[0] == [f"{LAG} (held 2.0 s)"]
    recovering = [r for t, s, r in frames if s == "degraded" and t >= 4.0]
    assert recovering[0] == [f"{LAG} (held 3.0 s)", "clear for 0.0 s; ok after 1 s"]
    assert recovering[-1] == [f"{LAG} (held 3.0 s)", "clear for 1.0 s; ok after 1 s"]  # 0.96 s
    assert f.changes == 2


def test_failed_at_once_both_ways_and_reset():
    f = StatusFilter()
    frames = run(f, [("ok", [], 1.0), ("failed", ["no manoeuvring envelope computed yet"], 0.04), ("ok", [], 1.0)])
    assert [s for _, s, _ in frames[24:27]] == ["ok", "failed", "ok"]
    assert frames[25][2] == ["no manoeuvring envelope computed yet"]
    f.reset()
    assert f("degraded", [LAG], 100.0) == ("degraded", [LAG])  # a new scenario: shown as it is


@pytest.mark.parametrize("reason", ["identification adapting", "envelope re-solving for a new configuration"])
def test_identification_adapting_is_shown_in_its_first_frame(reason):
    """A detected change (core.identification.change), or an envelope solved for the old stabilizer or
    thrust limit, makes the envelope possibly optimistic from that frame on: degraded at once, not
    after the 2 s hold that timing glitches get; back to ok only after the ok frame has held 1 s."""
    f = StatusFilter()
    frames = run(f, [("ok", [], 2.0), ("degraded", [reason], 3.0), ("ok", [], 2.0)])
    first_flag = next(t for t, s, r in frames if r and r[0].startswith(reason))
    assert first_flag == pytest.approx(2.0, abs=1e-9)
    shown = [(t, s) for t, s, _ in frames]
    assert all(s == "degraded" for t, s in shown if 2.0 - 1e-9 <= t < 5.0 + 1.0 - 0.04)
    assert all(s == "ok" for t, s in shown if t >= 6.0 + 1e-9)
    assert f.changes == 2


def test_ok_at_once_when_the_identification_converges():
    """The first seconds of a flight: no envelope (failed), then degraded while the identification
    has not converged; its first converged frame is ok at once (no recovery hold: convergence is the
    identifier's own rule, it does not flicker). With a timing reason in the last degraded frame the
    1 s recovery hold applies as usual."""
    converging = ["identification not converged"]
    f = StatusFilter()
    frames = run(f, [("failed", ["no manoeuvring envelope computed yet"], 1.0), ("degraded", converging, 5.0)])
    frames += [(6.0, *f("ok", [], 6.0))]
    assert [s for _, s, _ in frames[:25]] == ["failed"] * 25
    assert {s for _, s, _ in frames[25:-1]} == {"degraded"}
    assert frames[-1][1:] == ("ok", [])
    g = StatusFilter()
    shown = run(g, [("degraded", converging, 1.0), ("degraded", [LAG, *converging], 0.04), ("ok", [], 2.0)])
    back_ok = next(t for t, s, _ in shown if s == "ok")
    assert back_ok == pytest.approx(1.04 + 1.0, abs=0.041)
