"""`sfe db build` / `sfe db info`: the precomputed value-function database (core/rcam/database.py)."""

from __future__ import annotations

import json
import time

from core.rcam.database import ValueDatabase, default_path
from server.commands import citation_db
from server.commands.common import bounded, print_json


def register(sub) -> None:
    p = sub.add_parser("db", help="value-function database over aircraft conditions (build, info)")
    verbs = p.add_subparsers(dest="db_command", required=True)
    b = verbs.add_parser("build", help="solve every lattice condition and save the database (progress bar)")
    b.add_argument(
        "--out", default=None, metavar="FILE.npz", help=f"output file (default: $SFE_DB or {default_path()})"
    )
    b.add_argument("--horizon-s", type=bounded(0.1, 60.0, "s"), default=5.0, help="time horizon (default 5)")
    b.add_argument(
        "--target", choices=("rectangle", "trim"), default="rectangle", help="target set (default rectangle)"
    )
    b.set_defaults(func=run_build)
    i = verbs.add_parser("info", help="lattice, grid and solver settings of a database")
    i.add_argument(
        "path", nargs="?", default=None, metavar="FILE.npz", help="database file (default: the default path)"
    )
    i.add_argument("--json", action="store_true", help="print the sfe/db/v1 JSON object")
    i.set_defaults(func=run_info)
    citation_db.install(b, verbs)


def run_build(args) -> int:
    path = args.out or default_path()
    t0 = time.perf_counter()
    db = ValueDatabase.build(horizon_s=args.horizon_s, target=args.target, progress=True)
    db.save(path)
    print(f"database with {db.info()['conditions']} conditions written to {path} in {time.perf_counter() - t0:.1f} s")
    return 0


def run_info(args) -> int:
    path = args.path or default_path()
    try:
        info = ValueDatabase.load(path).info()
    except FileNotFoundError:
        raise ValueError(f"path: no database at {path} (run `sfe db build`)") from None
    if args.json:
        print_json({"schema": "sfe/db/v1", "path": str(path), **info})
    else:
        print(f"{path}: {info['format']}, {info['conditions']} conditions, horizon {info['horizon_s']:g} s")
        for name, nodes in info["lattice"].items():
            print(f"  {name:14s} {len(nodes)} nodes: {', '.join(f'{x:.4g}' for x in nodes)}")
        print(f"  grid V {info['grid']['V_mps']}, gamma {info['grid']['gamma_rad']}")
        print(f"  solver {json.dumps(info['settings'])}, target {info['target']}, built in {info.get('build_s')} s")
    return 0
