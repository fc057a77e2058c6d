"""State + estimate + envelope -> the `limits` frame: the one path the display server
(server/runtime.py) and `sfe limits` (server/commands/limits.py) both take.

Status of a frame: `failed` when no equilibrium exists anywhere on the envelope grid at the current
bank, or no envelope is there to show (all bands empty, phi_max null: the PFD shows no bands);
`degraded` when the envelope lags the estimate by more than `max_envelope_age_s`, identification
has not converged, the shown envelope was solved for another aircraft configuration (stabilizer,
thrust limit, alpha_max) than the estimate's, or the exact solve failed and the interpolated envelope
is shown; else `ok`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from core.atmosphere import FPM_PER_MPS, FT_PER_M, speed_of_sound, tas_to_ias_kt
from core.estimator.envelope_manager import EnvelopeView
from core.estimator.estimate import Estimate
from core.estimator.frame import (
    Bank,
    Coefficients,
    CoefficientValues,
    LimitsFrame,
    Modes,
    ScenarioSummary,
    State,
    Status,
    Tape,
    rounded,
)
from core.estimator.pfd_limits import PfdBands, TapeScales, pfd_bands, trim_exists
from core.rcam.parameters import FORCE_COEFFICIENTS
from core.rcam.vgamma import VGammaModel
from core.scenario import RECENT_EVENTS

if TYPE_CHECKING:  # the estimator reads the truth's modes, it does not import the simulator
    from core.rcam.truth.autopilot import AutopilotModes


@dataclass(frozen=True)
class FrameSettings:
    max_envelope_age_s: float = 1.0  # older than this: status degraded
    scales: TapeScales = TapeScales()


@dataclass(frozen=True)
class FlightState:
    """The state the limits are for, SI units and radians; None where not known."""

    tas_mps: float
    altitude_m: float
    gamma_rad: float
    phi_rad: float
    beta_rad: float
    theta_rad: float | None
    alpha_rad: float | None
    vs_mps: float
    psi_rad: float | None = None
    ground_contact: bool = False
    modes: AutopilotModes | None = None  # None where no autopilot flies (sfe limits)
    held: tuple[str, ...] = ()  # sensor channels holding their last value (air_data.py)
    # the air-data computer's estimate of the airspeed sensor's bias, included in tas_mps (air_data.py)
    airspeed_bias_mps: float = 0.0
    r_radps: float | None = None  # body yaw rate

    @property
    def true_airspeed_mps(self) -> float:
        """The airspeed the limits are for: the reading less its estimated bias."""
        return self.tas_mps - self.airspeed_bias_mps

    @classmethod
    def from_truth(cls, truth) -> FlightState:
        """From core.rcam.truth.simulator.TruthState (or core.citation.simulator.CitationTruthState)."""
        return cls(
            tas_mps=truth.tas_mps,
            altitude_m=truth.altitude_m,
            gamma_rad=truth.gamma_rad,
            phi_rad=truth.phi_rad,
            beta_rad=truth.beta_rad,
            theta_rad=truth.theta_rad,
            alpha_rad=truth.alpha_rad,
            vs_mps=truth.vs_mps,
            psi_rad=truth.psi_rad,
            ground_contact=truth.ground_contact,
            modes=truth.modes,
            r_radps=truth.r_radps,
        )


def _degrees(x: float | None) -> float | None:
    return None if x is None else math.degrees(x)


def heading_deg(psi_rad: float | None) -> float | None:
    """The yaw angle as a compass heading in [0, 360) to 0.01 deg (psi integrates without wrapping;
    wrapped again after rounding, so that 359.999 reads 0, not 360)."""
    return None if psi_rad is None else round(math.degrees(psi_rad) % 360.0, 2) % 360.0


def state_part(s: FlightState) -> State:
    return State(
        tas_mps=rounded(s.tas_mps),
        ias_kt=rounded(float(tas_to_ias_kt(s.tas_mps, s.altitude_m))),
        altitude_ft=rounded(s.altitude_m * FT_PER_M, 2),
        vs_fpm=rounded(s.vs_mps * FPM_PER_MPS, 2),
        gamma_deg=rounded(math.degrees(s.gamma_rad)),
        phi_deg=rounded(math.degrees(s.phi_rad)),
        theta_deg=rounded(_degrees(s.theta_rad)),
        beta_deg=rounded(math.degrees(s.beta_rad)),
        alpha_deg=rounded(_degrees(s.alpha_rad)),
        heading_deg=heading_deg(s.psi_rad),
        mach=rounded(s.tas_mps / float(speed_of_sound(s.altitude_m))),
        ground_contact=s.ground_contact,
        yaw_rate_dps=rounded(_degrees(s.r_radps)),
        sensors_held=list(s.held),
    )


def modes_part(m: AutopilotModes | None) -> Modes:
    if m is None:
        return Modes()
    return Modes(
        speed=m.speed,
        vertical=m.vertical,
        lateral=m.lateral,
        selected_altitude_ft=None if m.selected_altitude_m is None else rounded(m.selected_altitude_m * FT_PER_M, 1),
    )


def coefficients_part(estimate: Estimate) -> Coefficients:
    sig = np.zeros(5) if estimate.sigma is None else np.sqrt(np.clip(np.diag(estimate.sigma), 0.0, None))

    def values(v) -> dict[str, float | None]:
        return {n: rounded(x, 6) for n, x in zip(FORCE_COEFFICIENTS, v, strict=True)}

    return Coefficients(**values(estimate.c), sigma=CoefficientValues(**values(sig)))


IDENTIFICATION_ADAPTING = "identification adapting"
IDENTIFICATION_NOT_CONVERGED = "identification not converged"
RECONFIGURING = "envelope re-solving for a new configuration"


def frame_status(
    trim_exists_now: bool,
    have_envelope: bool,
    age_s: float,
    max_age_s: float,
    converged: bool,
    exact_failed: bool,
    adapting: bool = False,
    other_configuration: bool = False,
    sensor_alerts: Sequence[str] = (),
) -> tuple[Status, list[str]]:
    """(status, reasons) of the semantics in the module docstring."""
    failed = []
    if not trim_exists_now:
        failed.append("no equilibrium exists at the current bank angle: trim envelope empty")
    if not have_envelope:
        failed.append("no manoeuvring envelope computed yet")
    if failed:
        return "failed", failed
    degraded = []
    if other_configuration:
        # the stabilizer, thrust limit or alpha_max changed: the shown limits are another aircraft's
        # from this frame on, not a little behind the estimate, so the age limit does not apply
        degraded.append(RECONFIGURING)
    elif age_s > max_age_s:
        degraded.append(f"envelope lags the estimate by {age_s:.1f} s (limit {max_age_s:g} s)")
    if adapting:
        # core.identification.change: the aircraft changed; the window restarted at the change and
        # the posterior is wide (the robust envelope is conservative) until the estimate settles
        degraded.append(IDENTIFICATION_ADAPTING)
    if not converged:
        degraded.append(IDENTIFICATION_NOT_CONVERGED)
    if exact_failed:
        degraded.append("exact solve failed; interpolated envelope shown")
    degraded.extend(sensor_alerts)  # the air-data monitor's (core.estimator.air_data): suspect data
    return ("degraded" if degraded else "ok"), degraded


def _tapes(bands: PfdBands, show: bool) -> tuple[Tape, Tape]:
    if not show:
        return Tape(amber=[], red=[]), Tape(amber=[], red=[])
    return (
        Tape(amber=bands.speed_amber_kt, red=bands.speed_red_kt),
        Tape(amber=bands.vs_amber_fpm, red=bands.vs_red_fpm),
    )


def limits_frame(
    *,
    t_s: float,
    state: FlightState,
    estimate: Estimate,
    model: VGammaModel,
    envelope: EnvelopeView,
    bank_amber_rad: float,
    scenario_name: str,
    events_applied: Sequence,
    events_count: int | None = None,
    settings: FrameSettings = FrameSettings(),
    truth_state: FlightState | None = None,
    sensor_alerts: Sequence[str] = (),
) -> LimitsFrame:
    """The frame for one state. `events_applied`: the events so far, or at least the newest
    RECENT_EVENTS of them with `events_count` the number of all (default: len(events_applied)).
    `model` is the estimate's reduced model at the state's altitude
    (core.estimator.estimate.estimate_model); `envelope.envelope` must have been computed at the
    state's bank angle. With status `failed` every band list is empty and phi_max is null.
    `truth_state`: the simulator's truth where `state` is the sensed one (identified mode), for
    evaluation only; `sensor_alerts`: degraded reasons of the air-data monitor."""
    status, reasons = frame_status(
        trim_exists(model, envelope.V, envelope.gamma, state.phi_rad, state.beta_rad),
        envelope.envelope is not None,
        envelope.age_s or 0.0,
        settings.max_envelope_age_s,
        estimate.converged,
        envelope.exact_failed,
        estimate.adapting,
        envelope.other_configuration,
        sensor_alerts,
    )
    if envelope.problem is not None:
        reasons = reasons + [envelope.problem]
    # the envelope at the aircraft's airspeed, the speed tape's bands at the readings its limits show
    bands = pfd_bands(
        model,
        envelope.envelope,
        state.true_airspeed_mps,
        state.gamma_rad,
        state.phi_rad,
        state.beta_rad,
        state.altitude_m,
        bank_amber_rad,
        settings.scales,
        reading_offset_mps=state.airspeed_bias_mps,
    )
    show = status != "failed"
    speed, vs = _tapes(bands, show)
    return LimitsFrame(
        t_s=rounded(t_s, 3),
        status=status,
        status_reasons=reasons,
        source=estimate.source,
        envelope_source=envelope.source,
        envelope_age_s=rounded(envelope.age_s, 3),
        horizon_s=envelope.horizon_s,
        state=state_part(state),
        truth_state=None if truth_state is None else state_part(truth_state),
        modes=modes_part(state.modes),
        speed_tape=speed,
        vs_tape=vs,
        bank=Bank(
            amber_deg=round(math.degrees(bands.bank_amber_rad), 3),
            phi_max_deg=rounded(math.degrees(bands.phi_max_rad), 3) if show else None,
        ),
        coefficients=coefficients_part(estimate),
        scenario=ScenarioSummary(
            name=scenario_name,
            events_count=len(events_applied) if events_count is None else events_count,
            events_applied=list(events_applied)[-RECENT_EVENTS:],
        ),
    )
