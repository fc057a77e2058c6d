"""FastAPI app of `sfe serve` (contract: docs/INTERFACES.md, "REST and WebSocket").

`create_app(config)` builds the app; its lifespan starts the runtime loop (server/runtime.py) and
stops it on shutdown (uvicorn turns SIGINT/SIGTERM into that shutdown). The static PFD from web/
is served at `/`. Control endpoints need the bearer token when one is configured (server/security.py).
Request bodies are capped at `max_body_bytes` (413 beyond); invalid bodies get a 422 that names
each field and its allowed range (server/api_models.py).
"""
from __future__ import annotations

import asyncio
import json
import logging
import os
from collections.abc import Callable
from contextlib import asynccontextmanager
from dataclasses import dataclass, field
from importlib.metadata import version
from pathlib import Path

from fastapi import Depends, FastAPI, Request, WebSocket
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from fastapi.staticfiles import StaticFiles

from core.scenario import AIRCRAFT_EVENTS, ScenarioError, list_scenarios, load_scenario, scenario_dir
from server.api_models import EVENT_UNION, InjectRequest, ScenarioRequest, error_body, validation_errors
from server.broadcast import Hub
from server.runtime import InjectionLimit, Runtime, RuntimeConfig
from server.security import TokenGuard

log = logging.getLogger("sfe.app")

VERSION = version("sfe")      # pyproject.toml is the one place the version is written


def web_dir() -> Path:
    """The shipped `web/` folder beside `core/` (as core.scenario.scenario_dir), or $SFE_WEB."""
    import core
    return Path(os.environ.get("SFE_WEB") or Path(core.__file__).resolve().parents[1] / "web")


@dataclass(frozen=True)
class ServerConfig:
    runtime: RuntimeConfig = field(default_factory=RuntimeConfig)
    token: str | None = None                  # None: control endpoints open (loopback only)
    allowed_origins: tuple[str, ...] = ()
    max_body_bytes: int = 64 * 1024
    send_timeout_s: float = 2.0
    max_clients: int = 256
    viewer_url: Callable[[], str | None] = lambda: None   # the 3-D viewer's page once it runs (sfe serve)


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
        payload = json.dumps(error_body([{"field": "(body)", "message": "request body too large",
                                          "allowed": f"at most {self.limit} bytes"}])).encode()
        await send({"type": "http.response.start", "status": 413,
                    "headers": [(b"content-type", b"application/json"),
                                (b"content-length", str(len(payload)).encode())]})
        await send({"type": "http.response.body", "body": payload})


def _unprocessable(field_name: str, message: str, allowed: str | None) -> JSONResponse:
    return JSONResponse(status_code=422, content=error_body([{"field": field_name, "message": message,
                                                              "allowed": allowed}]))


def create_app(config: ServerConfig = ServerConfig()) -> FastAPI:
    guard = TokenGuard(config.token)

    @asynccontextmanager
    async def lifespan(app: FastAPI):
        loop = asyncio.get_running_loop()
        hub = Hub(send_timeout_s=config.send_timeout_s, allowed_origins=config.allowed_origins,
                  max_clients=config.max_clients)

        def publish(frame: dict, text: str) -> None:
            try:
                loop.call_soon_threadsafe(hub.publish, frame, text)
            except RuntimeError:       # event loop already closed during shutdown
                pass

        runtime = await asyncio.to_thread(Runtime, config.runtime, publish)
        runtime.start()
        app.state.hub, app.state.runtime = hub, runtime
        log.info("runtime started: scenario %s, mode %s, speed %g", runtime.scenario.name, runtime.mode,
                 config.runtime.speed)
        try:
            yield
        finally:
            await asyncio.to_thread(runtime.stop)
            log.info("runtime stopped")

    app = FastAPI(title="sfe", version=VERSION, lifespan=lifespan)
    app.add_middleware(BodyLimit, limit=config.max_body_bytes)

    @app.exception_handler(RequestValidationError)
    async def _invalid(request: Request, exc: RequestValidationError):
        root = EVENT_UNION if request.url.path == "/api/inject" else ScenarioRequest
        return JSONResponse(status_code=422, content=error_body(validation_errors(exc.errors(), root)))

    @app.get("/api/health")
    async def health(request: Request):
        hub, runtime = request.app.state.hub, request.app.state.runtime
        loop = runtime.health()
        return {"schema": "sfe/health/v1", "status": loop.pop("status"), "version": VERSION,
                "token_required": guard.required, "viewer_url": config.viewer_url(), **loop, **hub.stats()}

    @app.get("/api/limits")
    async def limits(request: Request):
        latest = request.app.state.runtime.limits_answer()
        if latest is None:
            return JSONResponse(status_code=503, content=error_body([], "no limits computed yet; retry shortly"))
        return latest

    @app.get("/api/scenarios")
    async def scenarios():
        items = await asyncio.to_thread(list_scenarios)
        return {"schema": "sfe/scenarios/v1",
                "scenarios": [{"name": s.name, "description": s.description, "aircraft": s.aircraft,
                               "duration_s": s.duration_s} for s in items]}

    @app.post("/api/scenario", dependencies=[Depends(guard)])
    async def start_scenario(body: ScenarioRequest, request: Request):
        if body.name is not None:
            try:
                scenario = load_scenario(body.name) if (scenario_dir() / f"{body.name}.toml").exists() else None
            except ScenarioError as err:
                return _unprocessable("name", str(err), None)
            if scenario is None:
                names = ", ".join(p.stem for p in sorted(scenario_dir().glob("*.toml")))
                return _unprocessable("name", f"unknown scenario {body.name!r}", f"one of: {names}")
        else:
            scenario = body.scenario
        if scenario.aircraft != "rcam":
            return _unprocessable("scenario.aircraft", f"the server flies the RCAM; {scenario.aircraft!r} "
                                  "scenarios run offline only", "rcam")
        runtime = request.app.state.runtime
        await asyncio.to_thread(runtime.start_scenario, scenario)
        log.info("scenario %s started", scenario.name)
        return {"schema": "sfe/scenario/v1", "started": scenario.name, "duration_s": scenario.duration_s}

    @app.post("/api/inject", dependencies=[Depends(guard)])
    async def inject(event: InjectRequest, request: Request):
        runtime = request.app.state.runtime
        if event.at_s != 0.0:
            return _unprocessable("at_s", "an injected event applies now; scheduled events belong in a scenario",
                                  "0 (or omit at_s)")
        allowed = AIRCRAFT_EVENTS[runtime.scenario.aircraft]
        if event.kind not in allowed:
            return _unprocessable("kind", f"{event.kind!r} does not apply to aircraft {runtime.scenario.aircraft!r}",
                                  "one of: " + ", ".join(sorted(allowed)))
        try:
            await asyncio.to_thread(runtime.inject, event)
        except InjectionLimit as err:
            return JSONResponse(status_code=409, content=error_body(
                [{"field": "(body)", "message": str(err),
                  "allowed": f"at most {runtime.config.max_injections} injections per run of a scenario"}],
                "injection limit reached"))
        log.info("event injected: %s", event.model_dump())
        return {"schema": "sfe/inject/v1", "applied": event.model_dump(), "t_s": round(runtime.sim.t_s, 3)}

    @app.post("/api/reset", dependencies=[Depends(guard)])
    async def reset(request: Request):
        await asyncio.to_thread(request.app.state.runtime.reset)
        log.info("reset to the nominal aircraft")
        return {"schema": "sfe/reset/v1", "started": "nominal"}

    @app.websocket("/ws/pfd")
    async def pfd_stream(ws: WebSocket):
        await ws.app.state.hub.serve(ws)

    app.mount("/", StaticFiles(directory=web_dir(), html=True, check_dir=False), name="web")
    return app
