"""The `limits` frame (docs/INTERFACES.md, "The `limits` object") as a pydantic model.

One model describes both consumers: the frames the server publishes (`GET /api/limits`,
`WS /ws/pfd`) carry `seq` and `wall_time_s` in front; `sfe limits --json` carries
`envelope_solve_s` at the end instead; `GET /api/limits` adds `frame_age_s`. `LimitsFrame.to_wire()` is the JSON object, with the absent
one of these left out (not written as null). Every field has a description and a unit (`"-"` where
the field is no quantity); NaN and inf are rejected, non-finite numbers are written as null.

`python -m core.estimator.frame` prints the JSON Schema; the checked-in copy is
docs/limits.schema.json (a test keeps the two equal).
"""

from __future__ import annotations

import json
import math
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field

from core.rcam.truth.autopilot import LateralMode, SpeedMode, VerticalMode
from core.scenario import RECENT_EVENTS, Event

LIMITS_SCHEMA = "sfe/limits/v1"

Status = Literal["ok", "degraded", "failed"]
CoefficientSource = Literal["oracle", "identified"]
EnvelopeSource = Literal["database", "exact", "coarse"]
# the limit overlays a frame can carry: the RCAM's V-gamma envelope gives the first three, the
# Citation's reduced alpha-theta-q and beta-r sets (seed 001) the speed tape's trim limits and the last three
Instrument = Literal["speed_tape", "vs_tape", "bank", "pitch", "sideslip", "yaw_rate"]
VGAMMA_INSTRUMENTS: tuple[Instrument, ...] = ("speed_tape", "vs_tape", "bank")
REDUCED_SET_INSTRUMENTS: tuple[Instrument, ...] = ("speed_tape", "pitch", "sideslip", "yaw_rate")


def rounded(x: float | None, digits: int = 4) -> float | None:
    """x rounded for the wire; None (JSON null) where it is missing or not finite."""
    return None if x is None or not math.isfinite(x) else round(float(x), digits)


def quantity(description: str, unit: str, **kwargs: Any) -> Any:
    """A field with its description and its unit (a `unit` keyword in the JSON Schema)."""
    return Field(description=description, json_schema_extra={"unit": unit}, **kwargs)


class _Part(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class State(_Part):
    """The aircraft state the limits are for. A value that is not finite (or not known, as the
    angle of attack where no trim exists in `sfe limits`) is null."""

    tas_mps: float | None = quantity("true airspeed", "m/s")
    ias_kt: float | None = quantity("indicated airspeed (ISA at the current altitude)", "kt")
    altitude_ft: float | None = quantity("altitude", "ft")
    vs_fpm: float | None = quantity("vertical speed", "ft/min")
    gamma_deg: float | None = quantity("flight-path angle", "deg")
    phi_deg: float | None = quantity("bank angle", "deg")
    theta_deg: float | None = quantity("pitch angle", "deg")
    beta_deg: float | None = quantity("sideslip angle", "deg")
    alpha_deg: float | None = quantity("angle of attack", "deg")
    heading_deg: float | None = quantity(
        "true heading (the yaw angle psi), in [0, 360); null where no heading is known (sfe limits)",
        "deg",
        default=None,
    )
    mach: float | None = quantity(
        "Mach number: true airspeed over the ISA speed of sound at the altitude", "1", default=None
    )
    ground_contact: bool = quantity(
        "the flight has ended on the terrain (the simulator stops there: no ground dynamics are modelled)",
        "-",
        default=False,
    )
    yaw_rate_dps: float | None = quantity("body yaw rate r; null where not known (sfe limits)", "deg/s", default=None)
    sensors_held: list[str] = quantity(
        "sensor channels in a dropout: their values are the last ones sensed "
        "(core/estimator/air_data.py); always empty for the truth",
        "-",
        default=[],
    )


class Modes(_Part):
    """The autopilot's modes for the flight-mode annunciator (core.rcam.truth.autopilot.AutopilotModes);
    every field null where no autopilot flies (sfe limits)."""

    speed: SpeedMode | None = quantity(
        "SPD: thrust holds the selected speed; SPD PROT: the alpha protection raised the speed target",
        "-",
        default=None,
    )
    vertical: VerticalMode | None = quantity(
        "ALT: selected altitude held by pitch; FPA: selected flight-path angle", "-", default=None
    )
    lateral: LateralMode | None = quantity(
        "ROLL: the commanded bank angle is held (no heading hold is modelled)", "-", default=None
    )
    selected_altitude_ft: float | None = quantity("selected altitude (ALT); null in FPA", "ft", default=None)


Band = Annotated[list[float], Field(min_length=2, max_length=2)]


class Tape(_Part):
    """Ranges to avoid on one tape, each [lo, hi] on the tape's scale; an empty list is no limit."""

    amber: list[Band] = quantity(
        "no equilibrium exists (the trim inputs of eq. 19 / eq. 32 leave their bounds)", "tape scale"
    )
    red: list[Band] = quantity(
        "outside the safe manoeuvring envelope (forward and backward reachable "
        "sets over the horizon, Sec. 2.3) or outside the computed grid",
        "tape scale",
    )


class Bank(_Part):
    amber_deg: float = quantity("fixed amber mark of the bank scale (the cap of eq. 29)", "deg")
    phi_max_deg: float | None = quantity(
        "red beyond: maximum bank angle of eq. 28, uncapped; null with status failed", "deg"
    )


class PitchLimits(_Part):
    """Pitch attitudes of the alpha-theta-q safe set (forward and backward reachable sets of the trim
    set over the horizon, seed 001 Sec. V.B) at the current angle of attack and pitch rate: the
    interval of that slice nearest the current pitch. A null bound: none within the computed grid."""

    theta_min_deg: float | None = quantity("lowest safe pitch attitude", "deg")
    theta_max_deg: float | None = quantity("highest safe pitch attitude", "deg")


class SideslipLimits(_Part):
    """Sideslip of the beta-r safe set (seed 001 Sec. VI.B) at the current yaw rate, the interval
    nearest the current sideslip. A null bound: none within the computed grid."""

    beta_min_deg: float | None = quantity("most negative safe sideslip", "deg")
    beta_max_deg: float | None = quantity("most positive safe sideslip", "deg")


class YawRateLimits(_Part):
    """Yaw rate of the beta-r safe set at the current sideslip, the interval nearest the current
    yaw rate. A null bound: none within the computed grid."""

    r_min_dps: float | None = quantity("most negative safe yaw rate", "deg/s")
    r_max_dps: float | None = quantity("most positive safe yaw rate", "deg/s")


class Damage(_Part):
    """The structural damage the envelope is for (seed 001: vertical-tail tip loss)."""

    tail_loss_percent: float = quantity("fraction of the fin span lost", "%", ge=0.0, le=100.0)
    source: Literal["known"] = quantity(
        "known: given to the estimator, as seed 001 assumes (Sec. I: damage detection and its "
        "assessment are outside the paper); the envelope is the one at this loss",
        "-",
    )
    estimated_percent: float | None = quantity(
        "the loss estimated from the flight data (the directional derivatives Cn_beta and Cn_r "
        "identified and mapped to a tip loss, core/citation/damage_estimate.py): posterior mean; null "
        "until the data carry enough lateral excitation",
        "%",
        default=None,
    )
    estimated_sigma_percent: float | None = quantity("standard deviation of estimated_percent", "%", default=None)
    estimated_interval_percent: Band | None = quantity(
        "95 % interval of the estimated loss (from its posterior over 0-100 %)", "%", default=None
    )


class CoefficientValues(_Part):
    """The reduced model's force coefficients c (eq. 9): CD = CD0 + CDa alpha + CDa2 alpha^2,
    CL = CL0 + CLa alpha (alpha in rad), in the order of core.rcam.parameters.FORCE_COEFFICIENTS."""

    CD0: float | None = quantity("drag coefficient at zero angle of attack", "1")
    CDa: float | None = quantity("linear drag term", "1/rad")
    CDa2: float | None = quantity("quadratic drag term", "1/rad^2")
    CL0: float | None = quantity("lift coefficient at zero angle of attack", "1")
    CLa: float | None = quantity("lift-curve slope", "1/rad")


class Coefficients(CoefficientValues):
    sigma: CoefficientValues = quantity(
        "standard deviations of the coefficients (square root of the covariance diagonal); 0 in oracle mode",
        "as the coefficient",
    )


class ScenarioSummary(_Part):
    """The events as a bounded summary (their count and the newest few), so that a frame's size does
    not grow with the number of events."""

    name: str = quantity("scenario name", "-")
    events_count: int = quantity("number of events applied so far (server) or in the scenario (sfe limits)", "-", ge=0)
    events_applied: list[Event] = quantity(
        f"the newest of those events, at most {RECENT_EVENTS}, oldest first, each as in a scenario file",
        "-",
        max_length=RECENT_EVENTS,
    )


class LimitsFrame(_Part):
    """One PFD frame: the bands of the speed tape, the vertical-speed tape and the bank scale for
    the current state and estimate (seed 000 Sec. 3, core.estimator.pfd_limits)."""

    # `schema` has a default (no caller passes it) but is always written: required on the wire.
    model_config = ConfigDict(json_schema_extra=lambda schema: schema["required"].insert(0, "schema"))

    seq: int | None = quantity(
        "frame number of the server's stream (server only; a client sees what it skipped)", "-", default=None
    )
    wall_time_s: float | None = quantity("Unix time the server published the frame (server only)", "s", default=None)
    schema_id: Literal["sfe/limits/v1"] = quantity(
        "schema and version of this object", "-", alias="schema", default=LIMITS_SCHEMA
    )
    t_s: float | None = quantity("simulated time of the state (0 in sfe limits)", "s")
    status: Status = quantity(
        "failed: no equilibrium at the current bank or no envelope yet (every band list empty, "
        "phi_max_deg null); degraded: envelope older than the limit, identification adapting or not "
        "converged, an envelope for another configuration, the exact solve failed, or suspect or held "
        "air data (identified mode); else ok. The server changes it only after a condition has held "
        "for its hold time (core/estimator/status.py)",
        "-",
    )
    status_reasons: list[str] = quantity(
        "why the status is not ok (empty when ok); on the server, the "
        "conditions that held, or how long they have been clear while "
        "a degraded status recovers",
        "-",
    )
    source: CoefficientSource = quantity("where the coefficients come from", "-")
    envelope_source: EnvelopeSource | None = quantity(
        "where the shown envelope comes from: the value database (interpolated), an exact solve, or "
        "the coarse uncompiled solve shown while a fresh server compiles its kernels; null before the first",
        "-",
    )
    envelope_age_s: float | None = quantity(
        "time since the shown envelope last matched the current estimate; null without an envelope", "s"
    )
    horizon_s: float = quantity("reachability horizon of the envelope", "s")
    state: State = quantity(
        "the aircraft state the bands are placed against: in identified mode as sensed "
        "(the sensors' samples, with their faults, low-pass filtered as by an air-data "
        "computer, core/estimator/air_data.py), in oracle mode the simulator's truth",
        "-",
    )
    truth_state: State | None = quantity(
        "the simulator's true state, for evaluation, where `state` is the "
        "sensed one (identified mode on the server); null otherwise. The "
        "PFD does not show it",
        "-",
        default=None,
    )
    modes: Modes = quantity("the autopilot's modes (flight-mode annunciator)", "-", default=Modes())
    aircraft: str = quantity("the aircraft the limits are for (its aircraft file's name)", "-", default="rcam")
    instruments: list[Instrument] = quantity(
        "the limit overlays this frame carries (the PFD shows the others' scales without limits): "
        "the V-gamma envelope's speed_tape, vs_tape and bank (RCAM, JSBSim aircraft); the Citation's "
        "speed_tape (trim limits), pitch, sideslip and yaw_rate",
        "-",
        default=list(VGAMMA_INSTRUMENTS),
    )
    speed_tape: Tape = quantity("speed-tape bands", "kt (IAS)")
    vs_tape: Tape = quantity("vertical-speed-tape bands", "ft/min")
    bank: Bank = quantity("bank-scale limits", "deg")
    pitch_limits: PitchLimits | None = quantity(
        "pitch-limit indicator (instrument `pitch`); null where the aircraft has no such set or with status failed",
        "-",
        default=None,
    )
    sideslip_limits: SideslipLimits | None = quantity(
        "sideslip limits on the slip/skid index (instrument `sideslip`); null as pitch_limits", "-", default=None
    )
    yaw_rate_limits: YawRateLimits | None = quantity(
        "yaw-rate indicator's limits (instrument `yaw_rate`); null as pitch_limits", "-", default=None
    )
    damage: Damage | None = quantity("structural damage the envelope is for; null: none modelled", "-", default=None)
    coefficients: Coefficients = quantity("the estimate's force coefficients", "-")
    scenario: ScenarioSummary = quantity("the scenario flown (server) or evaluated (sfe limits)", "-")
    envelope_solve_s: float | None = quantity(
        "wall time of the exact forward + backward solve (sfe limits only)", "s", default=None
    )
    frame_age_s: float | None = quantity(
        "time since the server's frame loop last published a frame, as of this answer (GET /api/limits only)",
        "s",
        default=None,
    )

    def to_wire(self) -> dict:
        """The JSON object: field names as on the wire, the absent server-only or command-only
        fields left out."""
        absent = {
            name for name in ("seq", "wall_time_s", "envelope_solve_s", "frame_age_s") if getattr(self, name) is None
        }
        return self.model_dump(by_alias=True, exclude=absent)


def json_schema() -> dict:
    """JSON Schema (2020-12) of the `limits` object."""
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "$id": LIMITS_SCHEMA,
        **LimitsFrame.model_json_schema(by_alias=True),
    }


def schema_text() -> str:
    """docs/limits.schema.json as it must read."""
    return json.dumps(json_schema(), indent=2, ensure_ascii=False) + "\n"


if __name__ == "__main__":
    print(schema_text(), end="")
