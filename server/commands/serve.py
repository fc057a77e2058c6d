"""`sfe serve`: the display server (FastAPI under uvicorn) with the estimator loop and the PFD at `/`."""

from __future__ import annotations

import logging
import socket
import threading
from pathlib import Path

from core.scenario import load_scenario
from server.commands.common import add_truth_arguments, bounded, bounded_int, check_scenario_aircraft
from server.log_setup import configure_logging

log = logging.getLogger("sfe.serve")


class BackgroundViewer:
    """The 3-D envelope viewer (`sfe view`) started beside the server in a daemon thread, so the
    PFD is up without waiting for it (about 2 s); viser takes the next free port if `port` is
    taken. A viewer that cannot start is logged and left out: the PFD does not depend on it."""

    def __init__(self, port: int):
        self.viewer = None
        self._thread = threading.Thread(target=self._start, args=(port,), name="sfe-viewer", daemon=True)
        self._thread.start()

    def _start(self, port: int) -> None:
        from server.commands.view import start_viewer

        try:
            self.viewer = start_viewer(port)
            log.info("3-D envelope viewer at %s", self.url())
        except Exception as exc:  # noqa: BLE001 - any failure only means no viewer
            log.warning("3-D envelope viewer not started: %s", exc)

    def url(self) -> str | None:
        return None if self.viewer is None else f"http://127.0.0.1:{self.viewer.port}/"

    def stop(self) -> None:
        # A viewer still starting is left to its daemon thread: the server's exit must not wait for it.
        self._thread.join(timeout=1.0)
        if self.viewer is not None:
            self.viewer.server.stop()


def register(sub) -> None:
    p = sub.add_parser("serve", help="run the display server: estimator loop, REST, WebSocket, PFD at /")
    p.add_argument("--host", default="127.0.0.1", help="bind address (default 127.0.0.1; anything else needs a token)")
    p.add_argument(
        "--port", type=bounded_int(0, 65535), default=8000, help="TCP port (default 8000; 0 picks a free one)"
    )
    p.add_argument(
        "--scenario",
        default=None,
        metavar="NAME|FILE",
        help="starting scenario (default: nominal; with --truth jsbsim:NAME, NAME_nominal where it is shipped)",
    )
    add_truth_arguments(p)
    p.add_argument(
        "--speed",
        type=bounded(0.1, 50.0, "x"),
        default=1.0,
        help="simulated seconds per wall second (default 1: real time)",
    )
    p.add_argument(
        "--token",
        default=None,
        help="bearer token for control endpoints (default: $SFE_TOKEN; generated and printed when bound off loopback)",
    )
    p.add_argument(
        "--mode",
        choices=("identified", "oracle"),
        default="identified",
        help="coefficients from on-line identification or from the truth (oracle; labelled in every frame)",
    )
    p.add_argument("--no-exact", action="store_true", help="show database envelopes only (no exact re-solve)")
    p.add_argument(
        "--no-db-build",
        action="store_true",
        help="do not build a missing or stale value database in the background (exact solves only)",
    )
    p.add_argument(
        "--allow-origin",
        action="append",
        default=[],
        metavar="URL",
        help="extra Origin allowed on the WebSocket (repeatable; same-origin is always allowed)",
    )
    p.add_argument(
        "--viewer-port",
        type=bounded_int(1024, 65535),
        default=8081,
        help="port of the 3-D envelope viewer started beside the server, linked from the PFD (default 8081)",
    )
    p.add_argument("--no-viewer", action="store_true", help="do not start the 3-D envelope viewer")
    p.add_argument("--log-level", default="info", choices=("debug", "info", "warning", "error"))
    p.add_argument(
        "--log-format",
        default="text",
        choices=("text", "json"),
        help="log lines for people (default) or one JSON object per line",
    )
    p.add_argument("--access-log", action="store_true", help="log every HTTP request (default off)")
    p.set_defaults(func=run)


def free_port(host: str) -> int:
    """A port the OS reports free on `host` (for --port 0), so the first line can name it."""
    with socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET) as sock:
        sock.bind((host, 0))
        return sock.getsockname()[1]


def citation_truth(args) -> None:
    """`--aircraft citation` flies the Citation's own truth (and `--truth citation` its own aircraft):
    the two are one choice for the Citation; anything else with it is an error."""
    from core.jsbsim.spec import CITATION

    if args.aircraft == CITATION and args.truth not in ("rcam", CITATION):
        raise ValueError(f"--aircraft citation flies the Citation's own truth, not --truth {args.truth}")
    if args.truth == CITATION and args.aircraft not in (None, CITATION):
        raise ValueError(f"--truth citation flies the Citation's own aircraft, not --aircraft {args.aircraft}")
    if CITATION in (args.aircraft, args.truth):
        # the damage known, the coefficients the truth's (server/citation_runtime.py)
        args.aircraft = args.truth = CITATION
        args.mode = "oracle"


def startup_lines(host: str, port: int, args, scenario_name: str) -> list[str]:
    """What `sfe serve` prints first: where the PFD is, then what runs where."""
    from core.citation.online import product_store_path
    from core.jsbsim.spec import truth_aircraft
    from core.rcam import database as value_db

    db = Path(product_store_path() if args.truth == "citation" else value_db.default_path())
    aircraft = args.aircraft or truth_aircraft(args.truth)
    if aircraft == "citation":
        db_state = f"{db} (the Citation's sets; " + (
            "not built: --no-db-build)" if args.no_db_build else "cases it lacks built in the background)"
        )
    elif aircraft != "rcam":
        db_state = f"none for aircraft {aircraft} (the database is the RCAM's: exact solves only)"
    elif db.exists():
        db_state = f"{db}"
    elif args.no_db_build:
        db_state = f"none at {db} (not built: --no-db-build)"
    else:
        db_state = f"none at {db}: built in the background once the exact solves run"
    viewer = "off" if args.no_viewer else f"starting on port {args.viewer_port} (or the next free one)"
    shown = "localhost" if host in ("127.0.0.1", "::1") else host
    return [
        f"sfe serve: PFD at http://{shown}:{port}/",
        f"  truth {args.truth}, aircraft {aircraft}, mode {args.mode}, scenario {scenario_name}, speed {args.speed:g}x; exact solves "
        f"{'off' if args.no_exact else 'on'}; 3-D viewer {viewer}; value database {db_state}",
    ]


def run(args) -> int:
    import uvicorn

    from core.jsbsim.spec import nominal_scenario, truth_aircraft
    from server.app import ServerConfig, create_app
    from server.http_timeouts import HeadTimeoutProtocol
    from server.runtime import RuntimeConfig
    from server.security import resolve_token

    citation_truth(args)
    scenario = load_scenario(args.scenario or nominal_scenario(args.truth))
    check_scenario_aircraft(scenario, truth_aircraft(args.truth))
    configure_logging(args.log_level, args.log_format)
    port = args.port or free_port(args.host)
    print("\n".join(startup_lines(args.host, port, args, scenario.name)), flush=True)
    token, generated = resolve_token(args.host, args.token)
    if generated:
        print(f"sfe serve: control token (send 'Authorization: Bearer <token>'): {token}", flush=True)
    viewer = None if args.no_viewer else BackgroundViewer(args.viewer_port)
    config = ServerConfig(
        runtime=RuntimeConfig(
            scenario=scenario,
            mode=args.mode,
            speed=args.speed,
            exact_solve=not args.no_exact,
            build_database=not args.no_db_build,
            truth=args.truth,
            aircraft=args.aircraft,
        ),
        token=token,
        bind_host=args.host,
        allowed_origins=tuple(args.allow_origin),
        viewer_url=(lambda: None) if viewer is None else viewer.url,
    )
    try:
        # Admission (server/broadcast.py): a stream client that leaves a ping unanswered 5 s is
        # dropped; an idle keep-alive connection closes after 5 s, one that has not completed its
        # request head after 5 s (server/http_timeouts.py); beyond 1024 open connections (4x the
        # stream's 256 clients) uvicorn answers 503 instead of queueing.
        uvicorn.run(
            create_app(config),
            host=args.host,
            port=port,
            http=HeadTimeoutProtocol,
            log_config=None,
            log_level=args.log_level,
            access_log=args.access_log,
            timeout_graceful_shutdown=5,
            timeout_keep_alive=5,
            limit_concurrency=1024,
            ws_ping_interval=5.0,
            ws_ping_timeout=5.0,
        )
    finally:
        if viewer is not None:
            viewer.stop()
    return 0
