"""FastAPI app of `sfe serve` (contract: docs/INTERFACES.md, "REST and WebSocket").

`create_app(config)` builds the app; its lifespan starts the runtime loop (server/runtime.py) and
stops it on shutdown (uvicorn turns SIGINT/SIGTERM into that shutdown). The static PFD from web/
is served at `/`. Every request passes server/security.py's Gate first (Host, then on control
POSTs Origin, JSON content type and the bearer token); request bodies are capped at
`max_body_bytes` (413 beyond); invalid bodies get a 422 that names each field and its allowed range
(server/api_models.py). Every error has the one `sfe/error/v1` body, FastAPI's own 422 and
HTTPException answers included, and the OpenAPI document (`/openapi.json`, `/docs`) lists every
status each route can answer with that body. A wrong method on an API path is 405 with `Allow`.
"""

from __future__ import annotations

import asyncio
import logging
import os
from collections.abc import Callable
from contextlib import asynccontextmanager
from dataclasses import dataclass, field
from importlib.metadata import version
from pathlib import Path
from typing import Annotated

from fastapi import Body, FastAPI, Request, WebSocket
from fastapi.exceptions import RequestValidationError
from fastapi.openapi.utils import get_openapi
from fastapi.responses import JSONResponse
from fastapi.routing import APIRoute
from fastapi.staticfiles import StaticFiles
from starlette.exceptions import HTTPException as StarletteHTTPException

from core.estimator.frame import LimitsFrame
from core.jsbsim.spec import CITATION, truth_aircraft
from core.scenario import ScenarioError, list_scenarios, load_scenario, scenario_dir
from server.api_models import (
    INJECT_UNION,
    Health,
    Injected,
    InjectRequest,
    ResetDone,
    ResetRequest,
    ScenarioRequest,
    Scenarios,
    ScenarioStarted,
    error_body,
    validation_errors,
)
from server.broadcast import Hub
from server.openapi_docs import INJECT_EXAMPLES, SCENARIO_EXAMPLES, responses
from server.runtime import EventNotApplicable, InjectionLimit, Runtime, RuntimeConfig
from server.security import Gate, SameOrigin, send_error

log = logging.getLogger("sfe.app")

VERSION = version("sfe")  # pyproject.toml is the one place the version is written


def flyable(scenario, flown: str) -> bool:
    """Whether a server whose truth flies `flown` (core.jsbsim.spec.truth_aircraft) flies a scenario:
    its own aircraft's, and rcam scenarios on the RCAM and JSBSim truths (a JSBSim aircraft takes the
    RCAM's events); the Citation's server flies Citation scenarios only (other events, another frame)."""
    return scenario.aircraft == flown or (scenario.aircraft == "rcam" and flown != CITATION)


def runtime_class(config: RuntimeConfig) -> type[Runtime]:
    """The loop of the configured truth: the Citation's own (server/citation_runtime.py) or `Runtime`."""
    if config.truth == CITATION:
        from server.citation_runtime import CitationRuntime

        return CitationRuntime
    return Runtime


def _where_they_fly(aircraft: str) -> str:
    if aircraft == CITATION:
        return "fly on `sfe serve --aircraft citation`"
    if aircraft == "rcam":
        return "fly on the RCAM and JSBSim servers"
    return f"fly on `sfe serve --truth jsbsim:{aircraft}`"


def web_dir() -> Path:
    """The shipped `web/` folder beside `core/` (as core.scenario.scenario_dir), or $SFE_WEB."""
    import core

    return Path(os.environ.get("SFE_WEB") or Path(core.__file__).resolve().parents[1] / "web")


@dataclass(frozen=True)
class ServerConfig:
    runtime: RuntimeConfig = field(default_factory=RuntimeConfig)
    token: str | None = None  # None: control endpoints open (loopback only)
    bind_host: str = "127.0.0.1"  # --host: a name the Host and Origin headers may carry
    allowed_origins: tuple[str, ...] = ()  # --allow-origin: extra Origins on the WebSocket
    max_body_bytes: int = 64 * 1024
    send_timeout_s: float = 2.0
    max_clients: int = 256
    max_clients_per_address: int = 32
    viewer_url: Callable[[], str | None] = lambda: None  # the 3-D viewer's page once it runs (sfe serve)


class BodyLimit:
    """ASGI middleware: 413 for request bodies over `limit` bytes, declared or streamed."""

    def __init__(self, app, limit: int):
        self.app, self.limit = app, limit

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        declared = dict(scope.get("headers", [])).get(b"content-length")
        if declared is not None and declared.isdigit() and int(declared) > self.limit:
            return await self._reject(send)
        chunks, size, more = [], 0, True
        while more:
            msg = await receive()
            if msg["type"] == "http.disconnect":
                return
            chunks.append(msg.get("body", b""))
            size += len(chunks[-1])
            if size > self.limit:
                return await self._reject(send)
            more = msg.get("more_body", False)
        body = b"".join(chunks)
        replayed = False

        async def replay():
            nonlocal replayed
            if replayed:
                return await receive()
            replayed = True
            return {"type": "http.request", "body": body, "more_body": False}

        return await self.app(scope, replay, send)

    async def _reject(self, send):
        await send_error(
            send,
            413,
            [{"field": "(body)", "message": "request body too large", "allowed": f"at most {self.limit} bytes"}],
            "request body too large",
        )


def _unprocessable(field_name: str, message: str, allowed: str | None) -> JSONResponse:
    return JSONResponse(
        status_code=422, content=error_body([{"field": field_name, "message": message, "allowed": allowed}])
    )


def _api_methods(app: FastAPI, path: str) -> list[str]:
    """The methods the API routes answer on `path` (empty: no API route has that path)."""
    return sorted(
        {
            m
            for r in app.routes
            if isinstance(r, APIRoute) and r.include_in_schema and r.path_regex.match(path)
            for m in r.methods or ()
        }
    )


def _openapi(app: FastAPI) -> dict:
    """The generated document with the bearer scheme on the control routes when a token is set."""
    if app.openapi_schema is None:
        doc = get_openapi(title=app.title, version=app.version, description=app.description, routes=app.routes)
        if app.state.token_required:
            doc.setdefault("components", {})["securitySchemes"] = {"bearer": {"type": "http", "scheme": "bearer"}}
            for ops in doc["paths"].values():
                if "post" in ops:
                    ops["post"]["security"] = [{"bearer": []}]
        app.openapi_schema = doc
    return app.openapi_schema


DESCRIPTION = """On-line safe flight envelope estimator: the `limits` stream for the PFD at `/`.

Read-only: `GET /api/health`, `GET /api/limits`, `GET /api/scenarios`, `WS /ws/pfd` (one `limits`
object per frame, at least 20 per second; read-only, closed with 1008 or 1013 and a reason when
refused). Control: `POST /api/scenario`, `/api/inject`, `/api/reset`, JSON bodies only
(`Content-Type: application/json`), same-origin only, and `Authorization: Bearer <token>` when the
server is reachable from another host. Every error body is `sfe/error/v1`."""


def create_app(config: ServerConfig = ServerConfig()) -> FastAPI:
    policy = SameOrigin(bind_host=config.bind_host, extra_origins=config.allowed_origins)

    @asynccontextmanager
    async def lifespan(app: FastAPI):
        loop = asyncio.get_running_loop()
        hub = Hub(
            send_timeout_s=config.send_timeout_s,
            policy=policy,
            max_clients=config.max_clients,
            max_per_address=config.max_clients_per_address,
        )

        def publish(frame: dict, text: str) -> None:
            try:
                loop.call_soon_threadsafe(hub.publish, frame, text)
            except RuntimeError:  # event loop already closed during shutdown
                pass

        runtime = await asyncio.to_thread(runtime_class(config.runtime), config.runtime, publish)
        runtime.start()
        app.state.hub, app.state.runtime = hub, runtime
        log.info(
            "runtime started: scenario %s, mode %s, speed %g", runtime.scenario.name, runtime.mode, config.runtime.speed
        )
        try:
            yield
        finally:
            await asyncio.to_thread(runtime.stop)
            log.info("runtime stopped")

    app = FastAPI(title="sfe", version=VERSION, description=DESCRIPTION, lifespan=lifespan)
    app.state.token_required = config.token is not None
    app.openapi = lambda: _openapi(app)  # type: ignore[method-assign]
    app.add_middleware(BodyLimit, limit=config.max_body_bytes)
    app.add_middleware(Gate, policy=policy, token=config.token)  # outermost: before any body is read

    @app.exception_handler(RequestValidationError)
    async def _invalid(request: Request, exc: RequestValidationError):
        root = INJECT_UNION if request.url.path == "/api/inject" else ScenarioRequest
        return JSONResponse(status_code=422, content=error_body(validation_errors(exc.errors(), root)))

    @app.exception_handler(StarletteHTTPException)
    async def _http_error(request: Request, exc: StarletteHTTPException):
        return JSONResponse(
            status_code=exc.status_code, headers=exc.headers, content=error_body([], error=str(exc.detail))
        )

    @app.get("/api/health", response_model=None, responses=responses(Health, 400))
    async def health(request: Request):
        """Loop and stream health: `ok` while the latest frame is ok and frames keep 20 Hz."""
        hub, runtime = request.app.state.hub, request.app.state.runtime
        loop = runtime.health()
        return {
            "schema": "sfe/health/v1",
            "status": loop.pop("status"),
            "version": VERSION,
            "token_required": config.token is not None,
            "viewer_url": config.viewer_url(),
            **loop,
            **hub.stats(),
        }

    @app.get("/api/limits", response_model=None, responses=responses(LimitsFrame, 400, 503))
    async def limits(request: Request):
        """The latest `limits` object (the same as the stream's latest frame); 503 before the first."""
        latest = request.app.state.runtime.limits_answer()
        if latest is None:
            return JSONResponse(status_code=503, content=error_body([], "no limits computed yet; retry shortly"))
        return latest

    @app.get("/api/scenarios", response_model=None, responses=responses(Scenarios, 400))
    async def scenarios(request: Request):
        """Names and descriptions of the scenario files in scenarios/ (names for POST /api/scenario),
        and whether this server flies each."""
        items = await asyncio.to_thread(list_scenarios)
        flown = truth_aircraft(request.app.state.runtime.config.truth)
        return {
            "schema": "sfe/scenarios/v1",
            "scenarios": [
                {
                    "name": s.name,
                    "description": s.description,
                    "aircraft": s.aircraft,
                    "duration_s": s.duration_s,
                    "flyable": flyable(s, flown),
                }
                for s in items
            ],
        }

    control = (400, 401, 403, 413, 415, 422)

    @app.post("/api/scenario", response_model=None, responses=responses(ScenarioStarted, *control))
    async def start_scenario(
        body: Annotated[ScenarioRequest, Body(openapi_examples=SCENARIO_EXAMPLES)], request: Request
    ):
        """Starts a scenario by name or inline; sim time restarts at 0, stream connections stay."""
        if body.name is not None:
            try:
                scenario = load_scenario(body.name) if (scenario_dir() / f"{body.name}.toml").exists() else None
            except ScenarioError as err:
                return _unprocessable("name", str(err), None)
            if scenario is None:
                names = ", ".join(p.stem for p in sorted(scenario_dir().glob("*.toml")))
                return _unprocessable("name", f"unknown scenario {body.name!r}", f"one of: {names}")
            flown = truth_aircraft(request.app.state.runtime.config.truth)
            if not flyable(scenario, flown):
                return _unprocessable(
                    "name",
                    f"the server flies {flown!r}; {scenario.aircraft!r} scenarios {_where_they_fly(scenario.aircraft)}",
                    "an rcam scenario"
                    if flown == "rcam"
                    else f"a {flown} scenario"
                    if flown == CITATION
                    else f"an rcam or {flown} scenario",
                )
        else:
            scenario = body.scenario
            flown = truth_aircraft(request.app.state.runtime.config.truth)
            if flown == CITATION:
                return _unprocessable(
                    "scenario",
                    "the server flies 'citation'; inline scenarios are rcam scenarios",
                    "a citation scenario by name",
                )
        runtime = request.app.state.runtime
        try:
            await asyncio.to_thread(runtime.start_scenario, scenario)
        except ValueError as err:  # a JSBSim truth that cannot trim the scenario's initial state
            return _unprocessable("name" if body.name is not None else "scenario", str(err), None)
        log.info("scenario %s started", scenario.name)
        return {"schema": "sfe/scenario/v1", "started": scenario.name, "duration_s": scenario.duration_s}

    @app.post("/api/inject", response_model=None, responses=responses(Injected, *control, 409))
    async def inject(event: Annotated[InjectRequest, Body(openapi_examples=INJECT_EXAMPLES)], request: Request):
        """Applies one event to the flying aircraft now (an RCAM event kind; `at_s` must be 0)."""
        runtime = request.app.state.runtime
        try:
            await asyncio.to_thread(runtime.inject, event)
        except EventNotApplicable as err:  # another aircraft's event kind
            return _unprocessable("kind", str(err), err.allowed)
        except ValueError as err:  # an event kind the truth does not model (JSBSim: stabilizer)
            return _unprocessable("kind", str(err), None)
        except InjectionLimit as err:
            return JSONResponse(
                status_code=409,
                content=error_body(
                    [
                        {
                            "field": "(body)",
                            "message": str(err),
                            "allowed": f"at most {runtime.config.max_injections} injections per run of a scenario",
                        }
                    ],
                    "injection limit reached",
                ),
            )
        log.info("event injected: %s", event.model_dump())
        return {"schema": "sfe/inject/v1", "applied": event.model_dump(), "t_s": round(runtime.sim.t_s, 3)}

    @app.post("/api/reset", response_model=None, responses=responses(ResetDone, *control))
    async def reset(request: Request, body: Annotated[ResetRequest | None, Body()] = None):
        """Back to the nominal scenario and aircraft (no parameters: no body, or `{}`)."""
        await asyncio.to_thread(request.app.state.runtime.reset)
        log.info("reset to the nominal aircraft")
        return {"schema": "sfe/reset/v1", "started": request.app.state.runtime.scenario.name}

    @app.websocket("/ws/pfd")
    async def pfd_stream(ws: WebSocket):
        await ws.app.state.hub.serve(ws)

    @app.api_route(
        "/api/{rest:path}",
        methods=["GET", "HEAD", "POST", "PUT", "PATCH", "DELETE", "OPTIONS"],
        include_in_schema=False,
    )
    async def not_an_api_route(request: Request):
        """405 with `Allow` for a wrong method on an API path, 404 for a path the API does not have."""
        allowed = _api_methods(request.app, request.url.path)
        if allowed:
            return JSONResponse(
                status_code=405,
                headers={"Allow": ", ".join(allowed)},
                content=error_body(
                    [], f"method {request.method} not allowed on {request.url.path}; allowed: {', '.join(allowed)}"
                ),
            )
        return JSONResponse(status_code=404, content=error_body([], f"no API path {request.url.path}"))

    app.mount("/", StaticFiles(directory=web_dir(), html=True, check_dir=False), name="web")
    return app
