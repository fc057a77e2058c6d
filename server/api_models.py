"""Request and response models of the REST API (pydantic v2) and the one error body.

Requests are strict (`strict=True`, `extra="forbid"`): no string or bool is read as a number
(`"lift": "0.9"`, `"lift": true`, `"ramp_s": true` are 422). The event models are core.scenario's,
subclassed here (never copied) for what the server adds to them: strictness, the RCAM's event kinds
only, `at_s` fixed to 0 for an injection (JSON Schema `const`), and field descriptions for the
OpenAPI document. Response models document the bodies in OpenAPI; the routes return plain dicts.

Every error, whatever its status (400, 401, 403, 404, 405, 413, 415, 422, 503), has one body:

    {"schema": "sfe/error/v1", "error": "invalid request",
     "detail": [{"field": "lift", "message": "Input should be ...", "allowed": "0.3 <= lift <= 1.5"}]}
"""

from __future__ import annotations

import types
import typing
from typing import Annotated, Any, Literal, Union

import annotated_types as at
from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator
from pydantic.fields import FieldInfo

from core.scenario import AIRCRAFT_EVENTS, InitialState, Scenario
from core.scenario import EVENT_MODELS as CORE_EVENT_MODELS

ERROR_SCHEMA = "sfe/error/v1"
STRICT = ConfigDict(extra="forbid", strict=True)

# Descriptions of the core models' fields that carry none there, for the OpenAPI document.
FIELD_DOCS: dict[tuple[str, str], str] = {
    ("*", "kind"): "the event kind: selects the fields that follow",
    ("AlphaMaxEvent", "alpha_max_deg"): "stall angle of attack of the truth [deg]",
    ("AlphaMinEvent", "alpha_min_deg"): "lower angle-of-attack bound of the envelope computations [deg]",
    ("StabilizerEvent", "i_h_deg"): "stabilizer incidence i_h (negative: nose-down misalignment) [deg]",
    ("StabilizerEvent", "ramp_s"): "linear ramp from the previous incidence [s]",
    ("PilotEvent", "tas_mps"): "commanded true airspeed [m/s] (omitted: unchanged)",
    ("PilotEvent", "gamma_deg"): "commanded flight-path angle [deg] (omitted: unchanged)",
    ("PilotEvent", "phi_deg"): "commanded bank angle [deg] (omitted: unchanged)",
    ("SensorEvent", "channel"): "the sensor channel the fault acts on",
    ("InitialState", "tas_mps"): "true airspeed at t = 0 [m/s]",
    ("InitialState", "gamma_deg"): "flight-path angle at t = 0 [deg]",
    ("InitialState", "altitude_m"): "altitude at t = 0 [m]",
    ("InitialState", "phi_deg"): "bank angle at t = 0 [deg]",
    ("Scenario", "name"): "scenario name shown in every frame",
    ("Scenario", "description"): "one line for the scenario list",
    ("Scenario", "duration_s"): "simulated length of the scenario [s]",
    ("Scenario", "initial"): "the trimmed flight the scenario starts from",
    ("Scenario", "events"): "events applied at their `at_s` (scenario time)",
}
AT_S_DOC = "scenario time the event starts [s]"
INJECT_AT_S_DOC = (
    "must be 0 (or omitted): an injected event applies now; events at a later time "
    "belong in a scenario (POST /api/scenario)"
)


def _documented(model: type[BaseModel], name: str, **overrides: tuple[Any, Any]) -> type[BaseModel]:
    """A strict subclass of `model` named `name`, with FIELD_DOCS descriptions merged into the
    inherited fields and `overrides` (field -> (annotation, FieldInfo)) replacing fields."""
    annotations: dict[str, Any] = {}
    namespace: dict[str, Any] = {
        "model_config": STRICT,
        "__module__": __name__,
        "__qualname__": name,
        "__doc__": model.__doc__,
    }
    for field_name, info in model.model_fields.items():
        doc = FIELD_DOCS.get((model.__name__, field_name)) or FIELD_DOCS.get(("*", field_name))
        if field_name in overrides:
            annotations[field_name], namespace[field_name] = overrides[field_name]
        elif doc is not None and info.description is None:
            annotations[field_name] = info.annotation
            namespace[field_name] = FieldInfo.merge_field_infos(info, description=doc)
    namespace["__annotations__"] = annotations
    return typing.cast(type[BaseModel], type(name, (model,), namespace))


def _discriminated(models: typing.Iterable[type[BaseModel]]):
    return Annotated[Union[tuple(models)], Field(discriminator="kind")]  # noqa: UP007 - a runtime tuple of classes


RCAM_KINDS = tuple(sorted(AIRCRAFT_EVENTS["rcam"]))
SCENARIO_EVENT_MODELS = {k: _documented(CORE_EVENT_MODELS[k], CORE_EVENT_MODELS[k].__name__) for k in RCAM_KINDS}
INJECT_AT_S = (float, Field(0.0, ge=0.0, le=0.0, description=INJECT_AT_S_DOC, json_schema_extra={"const": 0}))
# what POST /api/inject parses: the RCAM's kinds and the Citation's; a kind the flown aircraft does not
# take is refused by the runtime (422 naming the aircraft's kinds)
INJECT_KINDS = tuple(sorted(AIRCRAFT_EVENTS["rcam"] | AIRCRAFT_EVENTS["citation"]))
EVENT_MODELS = {
    k: _documented(CORE_EVENT_MODELS[k], "Inject" + CORE_EVENT_MODELS[k].__name__, at_s=INJECT_AT_S)
    for k in INJECT_KINDS
}
ScenarioEvent = _discriminated(SCENARIO_EVENT_MODELS.values())
InjectRequest = _discriminated(EVENT_MODELS.values())
INJECT_UNION = typing.get_args(InjectRequest)[0]  # the Union inside Annotated[..., discriminator]

ServerInitialState = _documented(InitialState, "InitialState")
RcamScenario = _documented(
    Scenario,
    "RcamScenario",
    aircraft=(
        Literal["rcam"],
        Field(
            "rcam",
            description="inline scenarios are the RCAM's; Citation scenarios start by name on `sfe serve --aircraft citation`",
        ),
    ),
    initial=(
        ServerInitialState,
        Field(default_factory=ServerInitialState, description=FIELD_DOCS[("Scenario", "initial")]),
    ),
    events=(
        list[ScenarioEvent],  # type: ignore[valid-type]
        Field(default_factory=list, description=FIELD_DOCS[("Scenario", "events")]),
    ),
)


MAX_SCENARIO_EVENTS = 2000  # per inline scenario: the server's state stays bounded (issue 17)


class ScenarioRequest(BaseModel):
    """Exactly one of `name` (a file in scenarios/, see GET /api/scenarios) or `scenario` (inline)."""

    model_config = ConfigDict(
        extra="forbid", strict=True, json_schema_extra={"oneOf": [{"required": ["name"]}, {"required": ["scenario"]}]}
    )
    # Absent, never null (JSON Schema: a string / an object), hence no `| None` in the annotations.
    name: str = Field(
        None,
        min_length=1,
        max_length=64,
        pattern=r"^[A-Za-z0-9_.-]+$",
        description="a scenario in scenarios/ (exactly one of name or scenario)",
    )  # type: ignore[assignment]
    scenario: RcamScenario = Field(None, description="an inline scenario (exactly one of name or scenario)")  # type: ignore[valid-type]

    @field_validator("scenario")
    @classmethod
    def _events_capped(cls, scenario: Scenario | None) -> Scenario | None:
        if scenario is not None and len(scenario.events) > MAX_SCENARIO_EVENTS:
            raise ValueError(f"a scenario has at most {MAX_SCENARIO_EVENTS} events, this one {len(scenario.events)}")
        return scenario

    @model_validator(mode="after")
    def _exactly_one(self):
        if (self.name is None) == (self.scenario is None):
            raise ValueError("give exactly one of 'name' (a scenario in scenarios/) or 'scenario' (inline)")
        return self


class ResetRequest(BaseModel):
    """No parameters: an empty object or no body at all."""

    model_config = STRICT


# ----------------------------------------------------------------------------------------------
# Response bodies (documentation of what the routes return)


def _schema_tag():
    return Field(alias="schema", description="name and version of this body's schema")


class ErrorDetail(BaseModel):
    field: str = Field(description="dotted path of the offending field, a header name, or '(body)'")
    message: str = Field(description="what is wrong")
    allowed: str | None = Field(description="what would be accepted, where it is known")


class ErrorBody(BaseModel):
    """The one error body of every status >= 400."""

    schema_: Literal["sfe/error/v1"] = _schema_tag()
    error: str = Field(description="the kind of error, one line")
    detail: list[ErrorDetail] = Field(description="one entry per problem (may be empty)")


class Health(BaseModel):
    """Loop and stream health. More fields may be added (additive, same schema version)."""

    model_config = ConfigDict(extra="allow")
    schema_: Literal["sfe/health/v1"] = _schema_tag()
    status: Literal["ok", "degraded", "failed"] = Field(
        description="ok: the latest frame is ok and the loop keeps 20 Hz; degraded otherwise; failed while "
        "the frame loop has published nothing for over 1 s (the watchdog)"
    )
    version: str = Field(description="server version")
    limits_status: Literal["ok", "degraded", "failed"] | None = Field(description="status of the latest frame")
    token_required: bool = Field(description="whether control endpoints need 'Authorization: Bearer <token>'")
    viewer_url: str | None = Field(description="the 3-D envelope viewer's page, null while it starts or when off")
    frame_rate_hz: float = Field(description="frames published per second, over the last 2 s")
    frame_age_s: float | None = Field(
        description="seconds since the frame loop last published; null before the first frame"
    )
    faults: dict[str, str] = Field(
        description="components the supervisor caught failing and has not seen recover, "
        "with the reason (exact-solve worker, database build, identification, ...)"
    )
    clients: int = Field(description="connected WebSocket clients")
    dropped: int = Field(description="clients dropped for not reading (send or ping timeout)")
    rejected: int = Field(description="WebSocket handshakes refused (origin, host or connection limits)")
    skipped: int = Field(
        description="frames not sent to a client because its queue of unsent frames was full "
        "(the oldest is dropped), summed over clients; a client that reads slower than "
        "the frame rate skips frames"
    )


class ScenarioSummary(BaseModel):
    name: str = Field(description="the name POST /api/scenario takes")
    description: str = Field(description="one line on what the scenario flies")
    aircraft: Literal["rcam", "citation", "737"] = Field(
        description="the server flies rcam scenarios, 737 ones with --truth jsbsim:737, citation ones with "
        "--aircraft citation (and then only those)"
    )
    duration_s: float = Field(description="simulated length [s]")
    flyable: bool = Field(
        description="this server flies it (POST /api/scenario starts it): rcam scenarios and those of the "
        "aircraft its truth flies (a Citation server: Citation scenarios only); the others fly on another server"
    )


class Scenarios(BaseModel):
    schema_: Literal["sfe/scenarios/v1"] = _schema_tag()
    scenarios: list[ScenarioSummary] = Field(description="the files in scenarios/, by name")


class ScenarioStarted(BaseModel):
    schema_: Literal["sfe/scenario/v1"] = _schema_tag()
    started: str = Field(description="name of the scenario now flying (sim time restarted at 0)")
    duration_s: float = Field(description="simulated length [s]")


class Injected(BaseModel):
    schema_: Literal["sfe/inject/v1"] = _schema_tag()
    applied: dict[str, Any] = Field(description="the event as applied, defaults filled in")
    t_s: float = Field(description="scenario time it was applied at [s]")


class ResetDone(BaseModel):
    schema_: Literal["sfe/reset/v1"] = _schema_tag()
    started: Literal["nominal", "737_nominal"] = Field(
        description="the scenario now flying: nominal, or 737_nominal with --truth jsbsim:737"
    )


# ----------------------------------------------------------------------------------------------
# Error bodies


def error_body(errors: list[dict[str, Any]], error: str = "invalid request") -> dict:
    return {"schema": ERROR_SCHEMA, "error": error, "detail": errors}


def _field_path(loc: tuple) -> tuple:
    """The location without the union-member tags pydantic inserts (they say which event kind was
    tried, not which field)."""
    return tuple(p for p in loc if not (isinstance(p, str) and p in EVENT_MODELS))


def _unwrap(tp):
    """The model class, union or Literal inside Optional[...] / list[...] / Annotated[...]."""
    while True:
        origin = typing.get_origin(tp)
        if origin is Annotated:
            tp = typing.get_args(tp)[0]
        elif origin is list:
            tp = typing.get_args(tp)[0]
        elif origin in (Union, types.UnionType) and type(None) in typing.get_args(tp):
            args = [a for a in typing.get_args(tp) if a is not type(None)]
            tp = args[0] if len(args) == 1 else Union[tuple(args)]  # noqa: UP007 - a runtime tuple
        else:
            return tp


def _model_at(root, loc: tuple):
    """The model (or union) a pydantic error location below the body points into, or None."""
    model = root
    for part in loc:
        if isinstance(part, int):
            continue
        if typing.get_origin(model) in (Union, types.UnionType):  # the part is the event kind that was tried
            model = next(
                (m for m in typing.get_args(model) if typing.get_args(m.model_fields["kind"].annotation) == (part,)),
                None,
            )
        elif isinstance(model, type) and issubclass(model, BaseModel) and part in model.model_fields:
            model = _unwrap(model.model_fields[part].annotation)
        else:
            return None
    return model


def _field_info(root, loc: tuple):
    parent = _model_at(root, loc[:-1]) if loc else None
    if isinstance(parent, type) and issubclass(parent, BaseModel):
        return parent.model_fields.get(loc[-1])
    return None


def allowed_text(root, loc: tuple, name: str) -> str | None:
    """'0.3 <= lift <= 1.5', '0 (or omit at_s)', the allowed Literal values, or None where nothing
    more is known."""
    info = _field_info(root, loc)
    if info is None:
        return None
    lo: Any = None
    hi: Any = None
    lo_op = hi_op = "<="
    for m in info.metadata:
        if isinstance(m, at.Ge):
            lo = m.ge
        elif isinstance(m, at.Gt):
            lo, lo_op = m.gt, "<"
        elif isinstance(m, at.Le):
            hi = m.le
        elif isinstance(m, at.Lt):
            hi, hi_op = m.lt, "<"
        elif isinstance(m, at.MaxLen):
            return f"at most {m.max_length} characters"
    if lo is not None and lo == hi:
        return f"{lo:g}" + ("" if info.is_required() else f" (or omit {name})")
    if lo is not None or hi is not None:
        return (f"{lo:g} {lo_op} " if lo is not None else "") + name + (f" {hi_op} {hi:g}" if hi is not None else "")
    lit = _unwrap(info.annotation)
    if typing.get_origin(lit) is Literal:
        return "one of: " + ", ".join(map(str, typing.get_args(lit)))
    return None


def validation_errors(raw_errors, root) -> list[dict]:
    """pydantic / FastAPI errors -> [{"field", "message", "allowed"}] ("body" prefix dropped)."""
    out: list[dict[str, Any]] = []
    for e in raw_errors:
        loc = tuple(e.get("loc", ()))
        if loc and loc[0] == "body":
            loc = loc[1:]
        if e.get("type") == "json_invalid":
            out.append(
                {
                    "field": "(body)",
                    "message": f"malformed JSON: {e.get('ctx', {}).get('error', e['msg'])}",
                    "allowed": "a JSON object",
                }
            )
            continue
        if e.get("type") == "extra_forbidden":
            parent = _model_at(root, loc[:-1])
            fields = sorted(parent.model_fields) if isinstance(parent, type) and issubclass(parent, BaseModel) else []
            name = ".".join(map(str, _field_path(loc)))
            out.append({"field": name, "message": "unknown field", "allowed": "fields: " + ", ".join(fields)})
            continue
        if e.get("type") in ("union_tag_invalid", "union_tag_not_found"):
            field_loc = loc + ("kind",)
            out.append(
                {
                    "field": ".".join(map(str, field_loc)),
                    "message": e["msg"],
                    "allowed": "one of: " + ", ".join(INJECT_KINDS if loc[:1] != ("scenario",) else RCAM_KINDS),
                }
            )
            continue
        field_loc = _field_path(loc)
        name = ".".join(map(str, field_loc)) or "(body)"
        out.append(
            {
                "field": name,
                "message": e["msg"],
                "allowed": allowed_text(root, loc, str(field_loc[-1]) if field_loc else "body"),
            }
        )
    return out
