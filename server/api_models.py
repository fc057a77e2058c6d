"""Request models of the REST API (pydantic v2, `extra="forbid"`) and the 422 error body.

`POST /api/inject` takes one scenario event; its models are core.scenario's (the `Event`
discriminated union), not copies. Every 422 names the field and what it allows:

    {"schema": "sfe/error/v1", "error": "invalid request",
     "detail": [{"field": "lift", "message": "Input should be ...", "allowed": "0.3 <= lift <= 1.5"}]}
"""
from __future__ import annotations

import types
import typing
from typing import Annotated, Any, Literal, Union

import annotated_types as at
from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from core.scenario import Event, Scenario

ERROR_SCHEMA = "sfe/error/v1"


MAX_SCENARIO_EVENTS = 2000   # per inline scenario: the server's state stays bounded (issue 17)


class ScenarioRequest(BaseModel):
    """`{"name": "icing"}` (a file in scenarios/) or `{"scenario": {<inline scenario>}}`."""
    model_config = ConfigDict(extra="forbid")
    name: str | None = Field(None, min_length=1, max_length=64, pattern=r"^[A-Za-z0-9_.-]+$")
    scenario: Scenario | None = None

    @field_validator("scenario")
    @classmethod
    def _events_capped(cls, scenario: Scenario | None) -> Scenario | None:
        if scenario is not None and len(scenario.events) > MAX_SCENARIO_EVENTS:
            raise ValueError(f"a scenario has at most {MAX_SCENARIO_EVENTS} events, this one "
                             f"{len(scenario.events)}")
        return scenario

    @model_validator(mode="after")
    def _exactly_one(self):
        if (self.name is None) == (self.scenario is None):
            raise ValueError("give exactly one of 'name' (a scenario in scenarios/) or 'scenario' (inline)")
        return self


InjectRequest = Event

# ----------------------------------------------------------------------------------------------
# Error bodies


EVENT_UNION = typing.get_args(Event)[0]   # the Union inside Annotated[..., discriminator]
EVENT_MODELS = {typing.get_args(m.model_fields["kind"].annotation)[0]: m for m in typing.get_args(EVENT_UNION)}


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
            tp = args[0] if len(args) == 1 else Union[tuple(args)]
        else:
            return tp


def _model_at(root, loc: tuple):
    """The model (or union) a pydantic error location below the body points into, or None."""
    model = root
    for part in loc:
        if isinstance(part, int):
            continue
        if model is EVENT_UNION:          # the part is the event kind that was tried
            model = EVENT_MODELS.get(part)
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
    """'0.3 <= lift <= 1.5', the allowed Literal values, or None where nothing more is known."""
    info = _field_info(root, loc)
    if info is None:
        return None
    lo = hi = None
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
    if lo is not None or hi is not None:
        return (f"{lo:g} {lo_op} " if lo is not None else "") + name + (f" {hi_op} {hi:g}" if hi is not None else "")
    lit = _unwrap(info.annotation)
    if typing.get_origin(lit) is Literal:
        return "one of: " + ", ".join(map(str, typing.get_args(lit)))
    return None


def error_body(errors: list[dict[str, Any]], error: str = "invalid request") -> dict:
    return {"schema": ERROR_SCHEMA, "error": error, "detail": errors}


def validation_errors(raw_errors, root) -> list[dict]:
    """pydantic / FastAPI errors -> [{"field", "message", "allowed"}] ("body" prefix dropped)."""
    out = []
    for e in raw_errors:
        loc = tuple(e.get("loc", ()))
        if loc and loc[0] == "body":
            loc = loc[1:]
        if e.get("type") == "json_invalid":
            out.append({"field": "(body)", "message": f"malformed JSON: {e.get('ctx', {}).get('error', e['msg'])}",
                        "allowed": "a JSON object"})
            continue
        if e.get("type") == "extra_forbidden":
            parent = _model_at(root, loc[:-1])
            fields = sorted(parent.model_fields) if isinstance(parent, type) and issubclass(parent, BaseModel) else []
            name = ".".join(map(str, _field_path(loc)))
            out.append({"field": name, "message": "unknown field", "allowed": "fields: " + ", ".join(fields)})
            continue
        kinds = "kind: one of " + ", ".join(sorted(EVENT_MODELS))
        if e.get("type") in ("union_tag_invalid", "union_tag_not_found"):
            field_loc = loc + ("kind",)
            out.append({"field": ".".join(map(str, field_loc)), "message": e["msg"], "allowed": kinds})
            continue
        field_loc = _field_path(loc)
        name = ".".join(map(str, field_loc)) or "(body)"
        out.append({"field": name, "message": e["msg"],
                    "allowed": allowed_text(root, loc, str(field_loc[-1]) if field_loc else "body")})
    return out
