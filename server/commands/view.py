"""`sfe view [--port P] [--db PATH]`: the 3-D envelope viewer (viser) on loopback.

Shows the RCAM V-gamma-phi trim volume of the nominal scenario and the Citation alpha-theta-q sets:
interpolated from the Citation envelope store with sliders when it exists, else one paper case solved
at start-up on a coarse grid in a background process (core/viewer.py)."""

from __future__ import annotations

import os
import time

from core.citation.database import DEFAULT_STORE, open_database
from core.rcam.parameters import load_rcam
from core.rcam.vgamma import vgamma_model
from server.commands.common import bounded, bounded_int

HOST = "127.0.0.1"


def register(sub) -> None:
    p = sub.add_parser("view", help="3-D envelope viewer (viser) on 127.0.0.1")
    p.add_argument("--port", type=bounded_int(1024, 65535), default=8081, help="viewer port (default 8081)")
    p.add_argument(
        "--db",
        default=DEFAULT_STORE,
        metavar="PATH",
        help=f"Citation envelope store (default: $SFE_CITATION_DB or {DEFAULT_STORE}); without one, a coarse "
        "paper case solved at start-up",
    )
    p.add_argument(
        "--duration-s",
        type=bounded(0.0, 1e7, "s"),
        default=None,
        help="stop after this many seconds (default: run until interrupted)",
    )
    p.set_defaults(func=run)


def start_viewer(port: int = 8081, db_path: str | None = DEFAULT_STORE):
    """Start the viewer and return it (also what `sfe serve` can call to run it beside the PFD)."""
    from core.viewer import EnvelopeViewer, start_case_solve

    model = vgamma_model(load_rcam())
    if db_path and os.path.exists(db_path):
        return EnvelopeViewer(open_database("longitudinal", db_path), model, host=HOST, port=port)
    pending = start_case_solve()
    try:
        return EnvelopeViewer(None, model, host=HOST, port=port, case=pending)
    except BaseException:
        pending.end()
        raise


def run(args) -> int:
    viewer = start_viewer(args.port, args.db)
    print(f"sfe view: http://{HOST}:{viewer.port}/ (Ctrl-C to stop)", flush=True)
    try:
        deadline = None if args.duration_s is None else time.monotonic() + args.duration_s
        while deadline is None or time.monotonic() < deadline:
            time.sleep(0.2)
    except KeyboardInterrupt:
        pass
    finally:
        viewer.stop()
    return 0
