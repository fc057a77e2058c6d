"""What the OpenAPI document says beyond the models: the status codes each route answers with
the one error body (server/api_models.py's ErrorBody), and an example request per event kind."""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel

from server.api_models import ErrorBody

ERROR_CASES: dict[int, tuple[str, str, str, str | None]] = {
    # status: (description, field, message, allowed) of an example body
    400: (
        "Host header is not one of the server's names (DNS-rebinding guard)",
        "Host",
        "Host 'evil.example:8000' is not one of this server's names",
        "127.0.0.1:8000, localhost:8000",
    ),
    401: (
        "token required (the server is reachable from another host, or --token was given) and missing or wrong",
        "Authorization",
        "control endpoint: token missing or wrong",
        "Bearer <token>",
    ),
    403: (
        "Origin header of another site (a control request from a page that is not this server's)",
        "Origin",
        "control endpoint: Origin 'http://evil.example' is not this server's",
        "absent, or this server's own origin",
    ),
    409: (
        "the server run's injection limit is reached (counted from the last scenario start or reset)",
        "(body)",
        "injection limit reached",
        "at most 10000 injections per run of a scenario",
    ),
    413: ("request body over the size limit", "(body)", "request body too large", "at most 65536 bytes"),
    415: (
        "Content-Type is not application/json",
        "Content-Type",
        "control endpoint: Content-Type 'text/plain'",
        "application/json",
    ),
    422: (
        "the body does not fit the schema (strict types: no string or boolean is read as a number) or "
        "names a scenario that does not exist; each entry names the field and what it allows",
        "lift",
        "Input should be less than or equal to 1.5",
        "0.3 <= lift <= 1.5",
    ),
    503: (
        "no frame computed yet (the first seconds after start); retry shortly",
        "(body)",
        "no limits computed yet; retry shortly",
        None,
    ),
}


def responses(ok: type[BaseModel], *codes: int) -> dict[int | str, dict[str, Any]]:
    """`responses=` of a route: 200 with `ok`, and each status of `codes` with ErrorBody and an example."""
    out: dict[int | str, dict[str, Any]] = {200: {"model": ok, "description": ok.__doc__ or "success"}}
    for code in codes:
        description, field, message, allowed = ERROR_CASES[code]
        detail = [] if code == 503 else [{"field": field, "message": message, "allowed": allowed}]
        example = {"schema": "sfe/error/v1", "error": message if code != 422 else "invalid request", "detail": detail}
        out[code] = {
            "model": ErrorBody,
            "description": description,
            "content": {"application/json": {"example": example}},
        }
    return out


def _example(summary: str, value: dict) -> dict:
    return {"summary": summary, "value": value}


INJECT_EXAMPLES = {
    "aero_scale": _example(
        "icing (Sec. 4.1.1): lift -20 %, drag +20 %, over 10 s",
        {"kind": "aero_scale", "lift": 0.8, "drag": 1.2, "ramp_s": 10.0},
    ),
    "alpha_max": _example("stall angle with ice, 14.5 -> 8 deg", {"kind": "alpha_max", "alpha_max_deg": 8.0}),
    "alpha_min": _example(
        "envelope alpha lower bound for the stabilizer study (Sec. 4.2)", {"kind": "alpha_min", "alpha_min_deg": -6.2}
    ),
    "stabilizer": _example("stabilizer misalignment -6 deg (Sec. 4.2)", {"kind": "stabilizer", "i_h_deg": -6.0}),
    "thrust_limit": _example("half the maximum thrust", {"kind": "thrust_limit", "max_fraction": 0.5}),
    "pilot": _example("a 30 deg bank at 80 m/s", {"kind": "pilot", "tas_mps": 80.0, "phi_deg": 30.0}),
    "turbulence": _example("moderate turbulence", {"kind": "turbulence", "intensity_mps": 2.0}),
    "sensor": _example("airspeed sensor bias +3 m/s", {"kind": "sensor", "channel": "airspeed", "bias": 3.0}),
    "tail_loss": _example(
        "half the Citation's fin span lost (seed 001; `sfe serve --aircraft citation` only)",
        {"kind": "tail_loss", "percent": 50.0},
    ),
}

SCENARIO_EXAMPLES = {
    "by_name": _example("a file in scenarios/ (GET /api/scenarios)", {"name": "icing"}),
    "inline": _example(
        "an inline scenario",
        {
            "scenario": {
                "name": "inline_icing",
                "description": "icing after 20 s",
                "duration_s": 120.0,
                "initial": {"tas_mps": 80.0, "gamma_deg": 0.0, "altitude_m": 1000.0},
                "events": [{"kind": "aero_scale", "at_s": 20.0, "lift": 0.8, "drag": 1.2}],
            }
        },
    ),
}
