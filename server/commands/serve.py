"""`sfe serve`: the display server (FastAPI under uvicorn) with the estimator loop and the PFD at `/`."""
from __future__ import annotations

import json
import logging
import sys

from core.scenario import load_scenario

from .common import bounded


class JsonLogFormatter(logging.Formatter):
    """One JSON object per log line (structured logging)."""

    def format(self, record: logging.LogRecord) -> str:
        entry = {"ts": round(record.created, 3), "level": record.levelname, "logger": record.name,
                 "msg": record.getMessage()}
        if record.exc_info:
            entry["exc"] = self.formatException(record.exc_info)
        return json.dumps(entry)


def configure_logging(level: str) -> None:
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(JsonLogFormatter())
    root = logging.getLogger()
    root.handlers[:] = [handler]
    root.setLevel(level.upper())


def register(sub) -> None:
    p = sub.add_parser("serve", help="run the display server: estimator loop, REST, WebSocket, PFD at /")
    p.add_argument("--host", default="127.0.0.1", help="bind address (default 127.0.0.1; anything else needs a token)")
    p.add_argument("--port", type=int, default=8000, help="TCP port (default 8000; 0 picks a free one)")
    p.add_argument("--scenario", default="nominal", metavar="NAME|FILE", help="starting scenario (default nominal)")
    p.add_argument("--speed", type=bounded(0.1, 50.0, "x"), default=1.0,
                   help="simulated seconds per wall second (default 1: real time)")
    p.add_argument("--token", default=None, help="bearer token for control endpoints (default: $SFE_TOKEN; "
                   "generated and printed when bound off loopback)")
    p.add_argument("--mode", choices=("identified", "oracle"), default="identified",
                   help="coefficients from on-line identification or from the truth (oracle; labelled in every frame)")
    p.add_argument("--no-exact", action="store_true", help="show database envelopes only (no exact re-solve)")
    p.add_argument("--no-db-build", action="store_true",
                   help="do not build a missing or stale value database in the background (exact solves only)")
    p.add_argument("--allow-origin", action="append", default=[], metavar="URL",
                   help="extra Origin allowed on the WebSocket (repeatable; same-origin is always allowed)")
    p.add_argument("--log-level", default="info", choices=("debug", "info", "warning", "error"))
    p.set_defaults(func=run)


def run(args) -> int:
    import uvicorn

    from server.app import ServerConfig, create_app
    from server.runtime import RuntimeConfig
    from server.security import resolve_token

    if not 0 <= args.port <= 65535:
        raise ValueError(f"--port {args.port} is outside the allowed range [0, 65535]")
    scenario = load_scenario(args.scenario)
    if scenario.aircraft != "rcam":
        raise ValueError(f"--scenario {scenario.name!r} is for aircraft {scenario.aircraft!r}; the server flies 'rcam'")
    configure_logging(args.log_level)
    token, generated = resolve_token(args.host, args.token)
    if generated:
        print(f"sfe serve: control token (send 'Authorization: Bearer <token>'): {token}", flush=True)
    config = ServerConfig(runtime=RuntimeConfig(scenario=scenario, mode=args.mode, speed=args.speed,
                                                exact_solve=not args.no_exact,
                                                build_database=not args.no_db_build),
                          token=token, allowed_origins=tuple(args.allow_origin))
    uvicorn.run(create_app(config), host=args.host, port=args.port, log_config=None,
                log_level=args.log_level, timeout_graceful_shutdown=5)
    return 0
