"""Scenario files (`scenarios/*.toml`, format in docs/INTERFACES.md) and the aircraft condition
they impose over time.

Validation is pydantic v2 with `extra="forbid"` everywhere: an unknown kind or field, or a value
out of range, is an error naming the file, the field and what is allowed. The same event models
validate `POST /api/inject` bodies.
"""

from __future__ import annotations

import math
import os
import tomllib
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, TypeAdapter, ValidationError, model_validator

from core.condition import AircraftCondition


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class _Event(_Strict):
    at_s: float = Field(0.0, ge=0.0, le=86400.0, description="scenario time the event starts [s]")


class AeroScaleEvent(_Event):
    """Icing-like change of the truth's lift and drag (seed 000 Sec. 4.1.1)."""

    kind: Literal["aero_scale"] = Field(description="icing and other lift/drag changes (seed 000 Sec. 4.1)")
    lift: float = Field(1.0, ge=0.3, le=1.5, description="factor on all lift coefficients")
    drag: float = Field(1.0, ge=0.5, le=3.0, description="factor on all drag coefficients")
    ramp_s: float = Field(0.0, ge=0.0, le=600.0, description="linear ramp from the previous factors [s]")


class AlphaMaxEvent(_Event):
    """Stall angle of attack of the truth (Sec. 4.1.1: 14.5 -> 8 deg with ice)."""

    kind: Literal["alpha_max"] = Field(description="stall angle of attack (seed 000 Sec. 4.1.2)")
    alpha_max_deg: float = Field(ge=2.0, le=20.0, description="stall angle of attack [deg]")


class AlphaMinEvent(_Event):
    """Lower angle-of-attack bound of the envelope computations. Table 1 has 0 deg, which ends level
    flight at 83 m/s; the paper's stabilizer study (Sec. 4.2, 135 m/s level maximum, L14) needs about
    -6.2 deg. A configuration limit, not physics: the truth simulator flies through it."""

    kind: Literal["alpha_min"] = Field(description="lower angle-of-attack bound of the envelope (seed 000 Sec. 4.2)")
    alpha_min_deg: float = Field(ge=-10.0, le=5.0, description="lower angle-of-attack bound [deg]")


class StabilizerEvent(_Event):
    """Stabilizer incidence i_h (Sec. 4.2; -6 / -8 deg: nose-down misalignment)."""

    kind: Literal["stabilizer"] = Field(
        description="stabilizer incidence, e.g. a trim misalignment (seed 000 Sec. 4.2)"
    )
    i_h_deg: float = Field(ge=-15.0, le=15.0, description="stabilizer incidence [deg], negative nose down")
    ramp_s: float = Field(0.0, ge=0.0, le=600.0, description="linear ramp from the previous incidence [s]")


class ThrustLimitEvent(_Event):
    kind: Literal["thrust_limit"] = Field(description="available thrust (engine failure or limit)")
    max_fraction: float = Field(gt=0.0, le=1.0, description="available fraction of T_max")


class PilotEvent(_Event):
    """Commands for the simulator's outer loop; omitted fields keep their previous value."""

    kind: Literal["pilot"] = Field(description="a new pilot/autopilot command")
    tas_mps: float | None = Field(None, ge=40.0, le=200.0, description="selected true airspeed [m/s]")
    gamma_deg: float | None = Field(None, ge=-15.0, le=15.0, description="selected flight-path angle [deg] (FPA)")
    phi_deg: float | None = Field(None, ge=-67.0, le=67.0, description="selected bank angle [deg]")
    altitude_m: float | None = Field(
        None, ge=0.0, le=12000.0, description="selected altitude: capture and hold it (ALT)"
    )
    excitation: bool | None = Field(None, description="identification excitation on/off")

    @model_validator(mode="after")
    def _one_vertical_mode(self):
        if self.gamma_deg is not None and self.altitude_m is not None:
            raise ValueError("gamma_deg (fly a flight path) and altitude_m (hold an altitude) exclude each other")
        return self


class TurbulenceEvent(_Event):
    kind: Literal["turbulence"] = Field(description="Dryden turbulence")
    intensity_mps: float = Field(ge=0.0, le=10.0, description="rms gust velocity (0 = calm)")
    scale_length_m: float = Field(533.0, ge=10.0, le=2000.0, description="Dryden scale length")


SENSOR_CHANNELS = ("airspeed", "alpha", "beta", "accel", "gyro", "attitude", "gps", "baro")


class SensorEvent(_Event):
    kind: Literal["sensor"] = Field(description="a sensor fault: noise, bias or dropout on one channel")
    channel: Literal[*SENSOR_CHANNELS] = Field(description="the sensor channel the fault acts on")
    noise_scale: float | None = Field(None, ge=0.0, le=100.0, description="factor on the default noise")
    bias: float | None = Field(None, ge=-100.0, le=100.0, description="additive bias in the channel's SI unit")
    dropout_s: float | None = Field(None, ge=0.0, le=600.0, description="no samples for this long")


class TailLossEvent(_Event):
    """Citation II vertical-tail tip loss (seed 001)."""

    kind: Literal["tail_loss"] = Field(description="vertical-tail tip loss of the Citation II (seed 001)")
    percent: float = Field(ge=0.0, le=100.0, description="vertical-tail tip loss [% of the fin span]")


Event = Annotated[
    AeroScaleEvent
    | AlphaMaxEvent
    | AlphaMinEvent
    | StabilizerEvent
    | ThrustLimitEvent
    | PilotEvent
    | TurbulenceEvent
    | SensorEvent
    | TailLossEvent,
    Field(discriminator="kind"),
]
EVENT_ADAPTER = TypeAdapter(Event)
AIRCRAFT_EVENTS = {
    "rcam": {"aero_scale", "alpha_max", "alpha_min", "stabilizer", "thrust_limit", "pilot", "turbulence", "sensor"},
    "citation": {"tail_loss", "pilot", "turbulence", "sensor", "thrust_limit"},
    # JSBSim's 737 (sfe serve --truth jsbsim:737): the RCAM's kinds but the stabilizer (core/jsbsim/truth.py)
    "737": {"aero_scale", "alpha_max", "alpha_min", "thrust_limit", "pilot", "turbulence", "sensor"},
}


class InitialState(_Strict):
    tas_mps: float = Field(75.0, ge=40.0, le=200.0)
    gamma_deg: float = Field(0.0, ge=-15.0, le=15.0)
    altitude_m: float = Field(1000.0, ge=0.0, le=12000.0)
    phi_deg: float = Field(0.0, ge=-60.0, le=60.0)


class Scenario(_Strict):
    name: str = Field(min_length=1, max_length=64, pattern=r"^[A-Za-z0-9_.-]+$")
    description: str = ""
    aircraft: Literal["rcam", "citation", "737"] = "rcam"
    duration_s: float = Field(120.0, gt=0.0, le=86400.0)
    terrain_elevation_m: float = Field(
        0.0, ge=-500.0, le=9000.0, description="flat terrain under the flight; reaching it ends the run"
    )
    initial: InitialState = InitialState()
    events: list[Event] = []

    @model_validator(mode="after")
    def _starts_above_terrain(self):
        if self.initial.altitude_m <= self.terrain_elevation_m:
            raise ValueError(
                f"initial.altitude_m = {self.initial.altitude_m:g} m must lie above "
                f"terrain_elevation_m = {self.terrain_elevation_m:g} m"
            )
        return self

    @model_validator(mode="after")
    def _events_fit_aircraft(self):
        allowed = AIRCRAFT_EVENTS[self.aircraft]
        for i, ev in enumerate(self.events):
            if ev.kind not in allowed:
                raise ValueError(
                    f"events[{i}].kind: {ev.kind!r} does not apply to aircraft "
                    f"{self.aircraft!r} (allowed: {', '.join(sorted(allowed))})"
                )
        return self

    def sorted_events(self) -> list:
        return sorted(self.events, key=lambda e: e.at_s)


class ScenarioError(ValueError):
    """A scenario that cannot be used; the message names the file, field and allowed values."""


EVENT_MODELS = {
    m.model_fields["kind"].annotation.__args__[0]: m
    for m in (
        AeroScaleEvent,
        AlphaMaxEvent,
        AlphaMinEvent,
        StabilizerEvent,
        ThrustLimitEvent,
        PilotEvent,
        TurbulenceEvent,
        SensorEvent,
        TailLossEvent,
    )
}


def field_range(model: type[BaseModel], name: str) -> str | None:
    """'[lo, hi]' style text for a numeric field's bounds, from its pydantic constraints."""
    info = model.model_fields.get(name)
    if info is None:
        return None
    bounds = {k: getattr(m, k) for m in info.metadata for k in ("ge", "gt", "le", "lt") if hasattr(m, k)}
    if not bounds:
        return None
    lo = f"[{bounds['ge']:g}" if "ge" in bounds else f"({bounds['gt']:g}" if "gt" in bounds else "(-inf"
    hi = f"{bounds['le']:g}]" if "le" in bounds else f"{bounds['lt']:g})" if "lt" in bounds else "inf)"
    return f"{lo}, {hi}"


def _model_at(loc: tuple) -> type[BaseModel]:
    parent = str(loc[-2]) if len(loc) >= 2 else ""
    return EVENT_MODELS.get(parent) or (InitialState if parent == "initial" else Scenario)


def format_validation_error(err: ValidationError, source: str) -> str:
    """One line per problem: source, dotted field path, what is wrong and what is allowed."""
    lines = []
    for e in err.errors():
        loc = tuple(p for p in e["loc"] if not str(p).endswith("Event"))
        ctx = e.get("ctx") or {}
        allowed = ""
        if e["type"] in ("union_tag_invalid", "union_tag_not_found"):
            allowed = f" (allowed kinds: {', '.join(sorted(EVENT_MODELS))})"
        elif "expected" in ctx and ctx["expected"] not in e["msg"]:
            allowed = f" (allowed: {ctx['expected']})"
        elif loc and (rng := field_range(_model_at(loc), str(loc[-1]))):
            allowed = f" (allowed range: {rng})"
        lines.append(f"{source}: {'.'.join(map(str, loc)) or '(top level)'}: {e['msg']}{allowed}")
    return "\n".join(lines)


def validate_scenario(data: dict, source: str = "<inline>") -> Scenario:
    try:
        return Scenario.model_validate(data)
    except ValidationError as err:
        raise ScenarioError(format_validation_error(err, source)) from None


def validate_event(data: dict, source: str = "<event>"):
    try:
        return EVENT_ADAPTER.validate_python(data)
    except ValidationError as err:
        raise ScenarioError(format_validation_error(err, source)) from None


def scenario_dir() -> Path:
    """The shipped `scenarios/` folder: beside `core/` both in a source tree and in site-packages
    (pyproject ships it as a data package), overridable with $SFE_SCENARIOS."""
    return Path(os.environ.get("SFE_SCENARIOS") or Path(__file__).resolve().parents[1] / "scenarios")


def list_scenarios() -> list[Scenario]:
    return [load_scenario(p) for p in sorted(scenario_dir().glob("*.toml"))]


def load_scenario(name_or_path: str | Path) -> Scenario:
    """A scenario by name (a file in `scenarios/`) or by path to a TOML file."""
    path = Path(name_or_path)
    if path.suffix != ".toml" and not path.exists():
        path = scenario_dir() / f"{name_or_path}.toml"
        if not path.exists():
            names = ", ".join(p.stem for p in sorted(scenario_dir().glob("*.toml")))
            raise ScenarioError(f"unknown scenario {str(name_or_path)!r} (allowed: {names}, or a path to a .toml file)")
    try:
        data = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise ScenarioError(f"{path}: no such file") from None
    except tomllib.TOMLDecodeError as err:
        raise ScenarioError(f"{path}: not valid TOML: {err}") from None
    return validate_scenario(data, str(path))


RECENT_EVENTS = 8  # the newest events a frame lists; older ones are only counted (bounded frames)


def _targets(ev) -> dict[str, tuple[float, float]]:
    """{AircraftCondition field: (value the event sets, ramp_s)} of an airframe event; empty for
    pilot, turbulence and sensor events, which act on the simulator, not the airframe."""
    match ev.kind:
        case "aero_scale":
            return {"lift_scale": (ev.lift, ev.ramp_s), "drag_scale": (ev.drag, ev.ramp_s)}
        case "alpha_max":
            return {"alpha_max_rad": (math.radians(ev.alpha_max_deg), 0.0)}
        case "alpha_min":
            return {"alpha_min_rad": (math.radians(ev.alpha_min_deg), 0.0)}
        case "stabilizer":
            return {"i_h_rad": (math.radians(ev.i_h_deg), ev.ramp_s)}
        case "thrust_limit":
            return {"thrust_max_fraction": (ev.max_fraction, 0.0)}
        case "tail_loss":
            return {"tail_loss_percent": (ev.percent, 0.0)}
    return {}


@dataclass(frozen=True)
class _Ramp:
    start: float
    end: float
    t0_s: float
    ramp_s: float

    def at(self, t: float) -> float:
        return self.start + (self.end - self.start) * (t - self.t0_s) / self.ramp_s


class ConditionTrack:
    """The truth's airframe condition as events act on it, at a cost that does not grow with the
    number of events so far (a replay of every past event at every step would).

    An event sets its fields at once, or, with `ramp_s`, linearly from the value the field has when
    the event starts to the event's value (seed 000 Sec. 4.1.1's icing ramp). A newer event on a
    field takes over from wherever an older ramp on it has got to. `at(t)` returns the same object
    while no ramp runs, so callers can cache what they derive from it."""

    def __init__(self, base: AircraftCondition = AircraftCondition()):
        self._settled = base  # every field at its latest event's value
        self._ramps: dict[str, _Ramp] = {}  # fields still moving towards it

    def apply(self, ev, t0_s: float) -> None:
        """Event `ev` starting at time t0_s (not before the previous event's start)."""
        targets = _targets(ev)
        if not targets:
            return
        now = self.at(t0_s)
        for name, (value, ramp_s) in targets.items():
            if ramp_s > 0.0:
                self._ramps[name] = _Ramp(getattr(now, name), value, t0_s, ramp_s)
            else:
                self._ramps.pop(name, None)
        self._settled = replace(self._settled, **{name: value for name, (value, _) in targets.items()})

    def at(self, t: float) -> AircraftCondition:
        """The condition at time t (not before the last event's start)."""
        for name in [n for n, r in self._ramps.items() if t >= r.t0_s + r.ramp_s]:
            del self._ramps[name]
        if not self._ramps:
            return self._settled
        return replace(self._settled, **{name: r.at(t) for name, r in self._ramps.items()})


def condition_at(
    scenario: Scenario, t: float | None = None, base: AircraftCondition | None = None
) -> AircraftCondition:
    """The truth's aircraft condition at scenario time t (None: after the last event), from `base`
    (default: the unimpaired aircraft)."""
    t = math.inf if t is None else t
    track = ConditionTrack(AircraftCondition() if base is None else base)
    for ev in scenario.sorted_events():
        if ev.at_s > t:
            break
        track.apply(ev, ev.at_s)
    return track.at(t)
