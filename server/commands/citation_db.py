"""Citation II envelope database from the command line: `sfe db build|query --aircraft citation`.

`server/commands/db.py` owns `sfe db`; this module adds the Citation options to its `build` parser,
a `query` verb, and routes `--aircraft citation` here, in one call at the end of `db.register`:
`citation_db.install(b, verbs)`.
Options the db parsers already define (e.g. --horizon-s) are reused, not redefined. Stand-alone:
`python -m server.commands.citation_db build|query ...` (the same options).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from collections.abc import Callable

import numpy as np

from core.citation.cases import MAX_HORIZON_S, CitationCase, paper_cases, solve_citation_case
from core.citation.database import DEFAULT_STORE, open_database
from core.envdb.build import build
from core.envdb.interpolate import Method
from core.envdb.store import EnvelopeStore
from core.runtime_env import configure_process
from server.commands.common import bounded, bounded_int, print_json

AddOption = Callable[..., None]  # argparse's add_argument signature: flags, then keywords
MOTIONS = ("longitudinal", "lateral")


def _losses(text: str) -> tuple[float, ...]:
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a comma-separated list of percentages") from None
    if not values or any(not 0.0 <= v <= 100.0 for v in values):
        raise argparse.ArgumentTypeError(f"{text!r}: every tail loss must lie in [0, 100] %")
    return values


def _band_cells(text: str) -> int:
    """0 (every cell) or a narrow-band half-width the solver accepts (SolverSettings.band_cells)."""
    from core.hj.solver import SolverSettings

    try:
        cells = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number of cells") from None
    try:
        SolverSettings(band_cells=cells)
    except ValueError as e:
        raise argparse.ArgumentTypeError(str(e)) from None
    return cells


def _common_arguments(add: AddOption) -> None:
    add("--aircraft", choices=("rcam", "citation"), default="rcam", help="which aircraft's database")
    add(
        "--store",
        default=DEFAULT_STORE,
        metavar="PATH",
        help=f"Zarr envelope store (default: $SFE_CITATION_DB or {DEFAULT_STORE})",
    )
    add("--json", action="store_true", help="print a JSON object")


def add_build_arguments(add: AddOption) -> None:
    _common_arguments(add)
    add("--motion", choices=MOTIONS + ("both",), default="both", help="which reduced motion (default both)")
    add(
        "--scheduler",
        default="local",
        metavar="ADDRESS",
        help="'local' (a dask LocalCluster, default), 'serial' (this process) or a dask scheduler address",
    )
    add("--workers", type=bounded_int(1, 64), default=2, help="LocalCluster worker processes (default 2)")
    add(
        "--nodes",
        type=bounded_int(11, 400),
        default=None,
        metavar="N",
        help="nodes per axis instead of Table 3 (100^3) / Table 6 (200^2)",
    )
    add(
        "--tail-losses",
        type=_losses,
        default=None,
        metavar="L1,L2,..",
        help="tail losses in %% (default 0,25,50,75,100 longitudinal; 0,25,50,75 lateral)",
    )
    add(
        "--horizon-s",
        type=bounded(0.25, 5.0, "s"),
        default=MAX_HORIZON_S,
        help="longest horizon; snapshots every 0.25 s (default 1.5)",
    )
    add("--scheme", choices=("weno5", "eno2"), default="weno5", help="upwind scheme (default weno5)")
    add("--order", type=bounded_int(1, 3), default=3, help="TVD Runge-Kutta order (default 3)")
    add(
        "--band-cells",
        type=_band_cells,
        default=CitationCase.band_cells,
        metavar="N",
        help=f"narrow-band half-width in cells, 0: every cell (default {CitationCase.band_cells})",
    )
    add("--no-progress", action="store_true", help="no progress bar")


def add_query_arguments(add: AddOption) -> None:
    _common_arguments(add)
    add("--motion", choices=MOTIONS, default="longitudinal", help="which reduced motion")
    add("--mach", type=bounded(0.1, 0.7, ""), default=0.4, help="Mach number")
    add("--altitude-m", type=bounded(0.0, 12000.0, "m"), default=0.0, help="ISA altitude")
    add("--tail-loss", type=bounded(0.0, 100.0, "%"), default=0.0, help="vertical-tail span lost, %%")
    add("--horizon-s", type=bounded(0.0, 5.0, "s"), default=1.0, help="horizon (default 1)")
    add(
        "--mode",
        choices=("local", "fit"),
        default="local",
        help="interpolate the nearest nodes (local) or least-squares fit all nodes (fit, Tables 7-8)",
    )
    add("--damage-degree", type=bounded_int(1, 2), default=2, help="polynomial degree in tail loss (default 2)")
    add(
        "--source",
        choices=("distance", "value"),
        default="distance",
        help="interpolate the stored signed distances of the sets (default) or the raw value functions",
    )


def run_build(args) -> int:
    motions = MOTIONS if args.motion == "both" else (args.motion,)
    cases = []
    for motion in motions:
        shape = None if args.nodes is None else (args.nodes,) * (3 if motion == "longitudinal" else 2)
        cases += paper_cases(
            motion,
            losses=args.tail_losses,
            shape=shape,
            horizon_s=args.horizon_s,
            scheme=args.scheme,
            order=args.order,
            band_cells=args.band_cells,
        )
    store = EnvelopeStore(args.store)
    report = build(
        store,
        cases,
        solve_citation_case,
        scheduler=args.scheduler,
        n_workers=args.workers,
        progress=not args.no_progress,
    )
    payload = {
        "schema": "sfe/db-build/v1",
        "aircraft": "citation",
        "store": str(store.path),
        "computed": report.computed,
        "skipped": report.skipped,
        "failed": report.failed,
        "wall_s": round(report.wall_s, 3),
        "scheduler": report.scheduler,
    }
    if args.json:
        print_json(payload)
    else:
        print(
            f"citation database {store.path}: {len(report.computed)} cases computed, "
            f"{len(report.skipped)} already stored, {len(report.failed)} failed, {report.wall_s:.1f} s "
            f"({report.scheduler})"
        )
        for cid, why in report.failed.items():
            print(f"  failed {cid}: {why}")
    return 0


def run_query(args) -> int:
    if not os.path.exists(args.store):
        raise ValueError(
            f"--store {args.store}: no such envelope store (build it with `sfe db build --aircraft citation`)"
        )
    db = open_database(args.motion, args.store)
    method = Method(damage_degree=args.damage_degree, mode=args.mode)
    q = dict(
        mach=args.mach,
        altitude_m=args.altitude_m,
        tail_loss_percent=args.tail_loss,
        horizon_s=args.horizon_s,
        method=method,
    )
    out = {
        "schema": "sfe/db-query/v1",
        "aircraft": "citation",
        "motion": args.motion,
        "mach": args.mach,
        "altitude_m": args.altitude_m,
        "tail_loss_percent": args.tail_loss,
        "horizon_s": args.horizon_s,
        "mode": args.mode,
        "damage_degree": args.damage_degree,
        "source": args.source,
        "cases": [
            {"mach": m, "altitude_m": h, "tail_loss_percent": d, "weight": round(w, 6)}
            for (m, h, d), w in db.weights(args.mach, args.altitude_m, args.tail_loss, method).items()
        ],
        "grid": {"axes": list(db.axes), "units": list(db.units), "shape": list(db.grid.shape)},
    }
    for direction in ("forward", "backward"):
        t0 = time.perf_counter()
        v = db.value(direction, **q, source=args.source)
        out[f"{direction}_query_s"] = round(time.perf_counter() - t0, 6)
        out[f"{direction}_percent_inside"] = round(float(100.0 * np.count_nonzero(v <= 0) / v.size), 4)
        out[f"{direction}_percent_inside_metric"] = round(db.percent_inside(direction, **q), 4)
    if args.json:
        print_json(out)
    else:
        print(
            f"{args.motion} set at Mach {args.mach:g}, {args.altitude_m:g} m, {args.tail_loss:g} % tail loss, "
            f"T = {args.horizon_s:g} s ({args.mode}, damage degree {args.damage_degree}):"
        )
        for d in ("forward", "backward"):
            print(
                f"  {d:8s} {out[f'{d}_percent_inside']:7.3f} % of the grid (interpolated value function), "
                f"{out[f'{d}_percent_inside_metric']:7.3f} % (interpolated size metric), "
                f"query {1e3 * out[f'{d}_query_s']:.1f} ms"
            )
    return 0


def _dispatch(previous, citation, defaults: dict):
    """Route by --aircraft; options shared with the RCAM command get each aircraft's own default."""

    def run(args):
        aircraft = getattr(args, "aircraft", "rcam")
        for dest, per_aircraft in defaults.items():
            if getattr(args, dest) is None:
                setattr(args, dest, per_aircraft[aircraft])
        if aircraft == "citation":
            return citation(args)
        if previous is None:
            raise ValueError(f"--aircraft {aircraft}: this database command exists only for --aircraft citation")
        return previous(args)

    return run


def _install_one(parser: argparse.ArgumentParser, add_arguments: Callable[[AddOption], None], citation) -> None:
    """Add the Citation options to `parser`, except those whose flags it already has (the db
    command's own, e.g. --horizon-s); of those, each aircraft keeps its own default."""
    shared: dict[str, object] = {}  # dest -> the Citation default of an option the parser has

    def add(*flags, **kw) -> None:
        mine = argparse.ArgumentParser(add_help=False).add_argument(*flags, **kw)
        try:
            parser.add_argument(*flags, **kw)
        except argparse.ArgumentError:  # a flag in use: argparse's default conflict_handler="error"
            shared[mine.dest] = mine.default

    add_arguments(add)
    defaults = {}
    for dest, citation_default in shared.items():
        rcam_default = parser.get_default(dest)
        if rcam_default != citation_default and dest != "aircraft":
            defaults[dest] = {"rcam": rcam_default, "citation": citation_default}
            parser.set_defaults(**{dest: None})
    parser.set_defaults(func=_dispatch(parser.get_default("func"), citation, defaults))


def install(build_parser: argparse.ArgumentParser, verbs) -> None:
    """Hook for `sfe db` (call it at the end of db.register): add the Citation options to its
    `build` parser and route `--aircraft citation` here; add a `query` verb (Citation only) to the
    `verbs` sub-parsers action if it has none. Options both define (e.g. --horizon-s) keep one flag
    with each aircraft's own default."""
    _install_one(build_parser, add_build_arguments, run_build)
    query_parser = verbs.choices.get("query")
    created = query_parser is None
    if created:
        query_parser = verbs.add_parser("query", help="interpolate the Citation envelope database")
    _install_one(query_parser, add_query_arguments, run_query)
    if created:
        query_parser.set_defaults(aircraft="citation")


def standalone_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m server.commands.citation_db")
    sub = parser.add_subparsers(dest="action", required=True)
    build_parser = sub.add_parser("build", help="build the Citation envelope database")
    install(build_parser, sub)
    for name in ("build", "query"):
        sub.choices[name].set_defaults(aircraft="citation")
    return parser


def main(argv=None) -> int:
    args = standalone_parser().parse_args(argv)
    configure_process()  # before the Dask workers start (they inherit the environment)
    try:
        return int(args.func(args) or 0)
    except ValueError as err:
        print(f"citation db {args.action}: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
