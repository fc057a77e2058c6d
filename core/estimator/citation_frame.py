"""State + damage + the Citation's sets -> the `limits` frame of the damaged Citation II (seed 001).

The frame carries the instruments whose limits the Citation's envelope has
(core.estimator.frame.REDUCED_SET_INSTRUMENTS): the pitch-limit indicator, the slip/skid index's
sideslip limits and the yaw-rate indicator from the safe alpha-theta-q and beta-r sets
(core/citation/online.py `reduced_limits`), and the speed tape's amber bands where level flight has
no trim (Sec. V.A). The reduced sets are solved at a fixed airspeed, so the speed tape has no red
band and the VS tape and bank scale no limits.

Status: `failed` while no set of either motion is there to show, or where the solve found no trim
set (the paper's empty envelope); `degraded` while a shown set is another configuration's (a
re-solve for the new damage or condition is under way), while the sets lag the state's condition
by more than the age limit, or where the state's slice of a set holds no safe point (the aircraft
is outside the safe envelope on that axis); else `ok`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from core.atmosphere import tas_to_ias_kt
from core.citation.damage_estimate import DamageEstimate
from core.citation.live_envelopes import CitationView
from core.citation.model import CitationModel
from core.citation.online import reduced_limits
from core.estimator.frame import (
    REDUCED_SET_INSTRUMENTS,
    Bank,
    Coefficients,
    CoefficientValues,
    Damage,
    LimitsFrame,
    PitchLimits,
    ScenarioSummary,
    SideslipLimits,
    Status,
    Tape,
    YawRateLimits,
    rounded,
)
from core.estimator.pipeline import RECONFIGURING, FlightState, FrameSettings, modes_part, state_part
from core.scenario import RECENT_EVENTS

BANK_AMBER_DEG = 35.0  # the static bank caution of a transport PFD (seed 000 Sec. 3)


def _deg(x: float | None) -> float | None:
    return None if x is None else rounded(math.degrees(x), 2)


def _status(view: CitationView | None, max_age_s: float, outside: list[str]) -> tuple[Status, list[str]]:
    if view is None or not view.complete:
        reasons = ["no manoeuvring envelope computed yet"]
        if view is not None and view.problem is not None:
            reasons = [view.problem]
        return "failed", reasons
    degraded = []
    if view.other_configuration:
        degraded.append(RECONFIGURING)
    elif view.age_s is not None and view.age_s > max_age_s:
        degraded.append(f"envelope lags the flight condition by {view.age_s:.1f} s (limit {max_age_s:g} s)")
    if view.problem is not None:
        degraded.append(view.problem)
    degraded.extend(outside)
    return ("degraded" if degraded else "ok"), degraded


def _speed_tape(view: CitationView | None, altitude_m: float) -> Tape:
    if view is None or view.speeds is None:
        return Tape(amber=[], red=[])
    bands = []
    for lo, hi in view.speeds.no_equilibrium_bands_mps():
        lo_kt = 0.0 if not math.isfinite(lo) else float(tas_to_ias_kt(lo, altitude_m))
        hi_kt = 400.0 if not math.isfinite(hi) else float(tas_to_ias_kt(hi, altitude_m))
        bands.append([round(lo_kt, 2), round(hi_kt, 2)])
    return Tape(amber=bands, red=[])


def citation_frame(
    *,
    t_s: float,
    state: FlightState,
    q_radps: float,
    model: CitationModel,
    view: CitationView | None,
    scenario_name: str,
    events_applied: Sequence,
    events_count: int | None = None,
    settings: FrameSettings = FrameSettings(),
    horizon_s: float = 1.0,
    estimated_damage: DamageEstimate | None = None,
) -> LimitsFrame:
    """The frame for one state of the damaged Citation (module docstring); `model` is the truth's
    model at the current condition (the damage known, as seed 001 assumes); `estimated_damage` the
    loss estimated from the data (core/citation/damage_estimate.py), None while there is none."""
    limits = None
    outside: list[str] = []
    if view is not None and view.complete and state.alpha_rad is not None and state.theta_rad is not None:
        limits = reduced_limits(
            view.longitudinal,
            view.lateral,
            state.alpha_rad,
            state.theta_rad,
            q_radps,
            state.beta_rad,
            state.r_radps or 0.0,
        )
        for name, interval in (("pitch", limits.theta), ("sideslip", limits.beta), ("yaw rate", limits.r)):
            if interval is None:
                outside.append(f"outside the safe envelope: no safe {name} at the current state")
    status, reasons = _status(view, settings.max_envelope_age_s, outside)
    show = status != "failed" and limits is not None
    d = model.derivatives
    zero = {n: 0.0 for n in ("CD0", "CDa", "CDa2", "CL0", "CLa")}
    return LimitsFrame(
        t_s=rounded(t_s, 3),
        status=status,
        status_reasons=reasons,
        source="oracle",
        envelope_source=None if view is None else view.source,  # type: ignore[arg-type]
        envelope_age_s=None if view is None else rounded(view.age_s, 3),
        horizon_s=horizon_s,
        state=state_part(state),
        modes=modes_part(state.modes),
        aircraft="citation",
        instruments=list(REDUCED_SET_INSTRUMENTS),
        speed_tape=_speed_tape(view, state.altitude_m) if status != "failed" else Tape(amber=[], red=[]),
        vs_tape=Tape(amber=[], red=[]),
        bank=Bank(amber_deg=BANK_AMBER_DEG, phi_max_deg=None),
        pitch_limits=None
        if not show or limits is None or limits.theta is None
        else PitchLimits(theta_min_deg=_deg(limits.theta[0]), theta_max_deg=_deg(limits.theta[1])),
        sideslip_limits=None
        if not show or limits is None or limits.beta is None
        else SideslipLimits(beta_min_deg=_deg(limits.beta[0]), beta_max_deg=_deg(limits.beta[1])),
        yaw_rate_limits=None
        if not show or limits is None or limits.r is None
        else YawRateLimits(r_min_dps=_deg(limits.r[0]), r_max_dps=_deg(limits.r[1])),
        damage=Damage(
            tail_loss_percent=round(model.tail_loss_percent, 2),
            source="known",
            estimated_percent=None if estimated_damage is None else rounded(estimated_damage.loss_percent, 1),
            estimated_sigma_percent=None if estimated_damage is None else rounded(estimated_damage.sd_percent, 1),
            estimated_interval_percent=None
            if estimated_damage is None
            else [round(float(x), 1) for x in estimated_damage.interval95_percent],
        ),
        coefficients=Coefficients(
            CD0=rounded(d.CD0, 6),
            CDa=rounded(d.CDa, 6),
            CDa2=rounded(d.CDa2, 6),
            CL0=rounded(d.CL0, 6),
            CLa=rounded(d.CLa, 6),
            sigma=CoefficientValues(**zero),
        ),
        scenario=ScenarioSummary(
            name=scenario_name,
            events_count=len(events_applied) if events_count is None else events_count,
            events_applied=list(events_applied)[-RECENT_EVENTS:],
        ),
    )
